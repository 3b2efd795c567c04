"""The help tables of the command line, generated from the library so that they cannot drift.

* :func:`option_table`: every :class:`~bipedknee.gait.options.GaitOptions` field with its default
  (the dataclass's), its unit and its meaning (the first sentence of the field's entry in the
  class docstring, units in brackets);
* :func:`robot_argument_table`: every xacro argument of the built-in robots with its default (the
  xacro file's ``<xacro:arg>``) and its meaning (the comment that follows it on its line).
"""

from __future__ import annotations

import dataclasses
import re
import textwrap

from ..exceptions import BipedKneeError
from .parsing import HELP_WIDTH, format_default, option_fields


def _docstring_attributes(cls: type) -> dict[str, str]:
    """The ``Attributes:`` section of a Google-style class docstring, by name (one line each)."""
    doc = textwrap.dedent("\n".join((cls.__doc__ or "").splitlines()[1:]))
    section = re.search(r"^Attributes:\n((?:[ \t]+.*\n?|\n)*)", doc, re.M)
    out: dict[str, str] = {}
    if not section:
        return out
    names: list[str] = []
    for line in textwrap.dedent(section.group(1)).splitlines():
        entry = re.match(r"^([A-Za-z_][\w, ]*):\s*(.*)$", line)
        if entry and not line.startswith(" "):
            names = [n.strip() for n in entry.group(1).split(",")]
            for n in names:
                out[n] = entry.group(2).strip()
        elif line.strip():
            for n in names:
                out[n] += " " + line.strip()
    return out


def _first_sentence(text: str) -> str:
    """The first sentence of a description (up to the first '.', ';' or ':' outside brackets)."""
    depth = 0
    for i, char in enumerate(text):
        depth += char in "([{"
        depth -= char in ")]}"
        if depth == 0 and char in ".;:" and (i + 1 == len(text) or text[i + 1] == " "):
            if char == "." and re.search(r"\b(eq|eqs|e\.g|i\.e)$", text[:i]):
                continue
            return text[:i]
    return text


def option_table() -> str:
    """The ``GaitOptions`` fields as a text table: name, default, unit and meaning.

    Generated from the dataclass (names, defaults, types) and its docstring (units in brackets
    and meaning), so it cannot drift from the code.
    """
    from ..gait.options import GaitOptions

    docs = _docstring_attributes(GaitOptions)
    entries = []
    for name, field in option_fields().items():
        if dataclasses.is_dataclass(field.default):  # one row per field of the nested dataclass
            inner = _docstring_attributes(type(field.default))
            for sub in dataclasses.fields(field.default):
                value = getattr(field.default, sub.name)
                entries.append((f"{name}.{sub.name}", value, inner.get(sub.name, "")))
        else:
            entries.append((name, field.default, docs.get(name, "")))
    rows = []
    for name, default, text in entries:
        text = text.replace("``", "")
        unit = re.search(r"\[([^\]]+)\]", text)
        meaning = re.sub(r"\s*\[[^\]]+\]", "", _first_sentence(text)).strip()
        rows.append((name, format_default(default), unit.group(1) if unit else "-", meaning))
    widths = [max(len(r[i]) for r in rows + [("name", "default", "unit", "")]) for i in range(3)]
    head = f"  {'name':<{widths[0]}}  {'default':<{widths[1]}}  {'unit':<{widths[2]}}  meaning"
    indent = 2 + sum(widths) + 6
    lines = [head]
    for name, default, unit, meaning in rows:
        first = f"  {name:<{widths[0]}}  {default:<{widths[1]}}  {unit:<{widths[2]}}  "
        wrapped = textwrap.wrap(meaning, width=max(30, HELP_WIDTH - indent)) or [""]
        lines.append(first + wrapped[0])
        lines += [" " * indent + more for more in wrapped[1:]]
    return "\n".join(lines)


def options_epilog() -> str:
    """The epilog of a command that takes ``--option``: the gait options' table."""
    return (
        "gait options (--option NAME=VALUE, repeatable; 'none' for an optional value):\n"
        + option_table()
        + "\n\nEach option's reason is in the docstring of bipedknee.GaitOptions."
    )


def robot_argument_table() -> str:
    """The xacro arguments of the built-in robots as a text table: name, default, meaning.

    Names and defaults come from the xacro files (``description.xacro_arguments``), the meaning
    from the comment that follows each ``<xacro:arg>`` on its line.
    """
    from ..model.description import resolve_source, robot_names, xacro_arguments

    lines = []
    for robot in robot_names():
        path = resolve_source(robot)[1]
        comments = {}
        for match in re.finditer(
            r'<xacro:arg\s+name="([^"]+)"[^>]*/>[ \t]*<!--[ \t]*([^\n]*?)[ \t;]*(?:-->|\n)',
            path.read_text(),
        ):
            comments[match.group(1)] = match.group(2)
        arguments = xacro_arguments(path)
        width = max(map(len, arguments))
        values = {name: default.replace("${pi}", "pi") for name, default in arguments.items()}
        dwidth = max(map(len, values.values()))
        lines.append(f"  {robot}:")
        for name in arguments:
            lines.append(f"    {name:<{width}}  {values[name]:<{dwidth}}  {comments.get(name, '')}")
    return "\n".join(line.rstrip() for line in lines)


def robot_epilog(flag: str = "--arg") -> str:
    """The epilog of a command that takes xacro arguments: the built-in robots' table."""
    try:
        table = robot_argument_table()
    except (OSError, BipedKneeError):  # pragma: no cover - a broken install: no table
        return ""
    return (
        f"robot arguments ({flag} NAME=VALUE, repeatable; a description file has its own):\n"
        + table
    )
