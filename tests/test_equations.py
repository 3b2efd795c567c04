"""The table of the seed's equations (docs/equations.md) cannot rot: every equation (1)-(37) has a
row, every function it names imports and cites its equation, every test it names exists. And the
equations that no other test checks directly, checked here on an optimised step."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "equations.md"
EQUATIONS = range(1, 38)
COLUMNS = ("Eq.", "In the seed", "Production route", "Oracle", "Tests")


def _rows() -> dict[int, dict[str, str]]:
    """The table's rows by equation number: {column: cell text}."""
    lines = [
        line for line in TABLE.read_text(encoding="utf-8").splitlines() if line.startswith("|")
    ]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert tuple(header) == COLUMNS, header
    rows = {}
    for line in lines[2:]:
        # a backticked cell may hold "|" (abs(...) is written without it): split on " | "
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        assert len(cells) == len(COLUMNS), line
        number = int(re.fullmatch(r"\((\d+)\)", cells[0]).group(1))
        assert number not in rows, f"eq. ({number}) has two rows"
        rows[number] = dict(zip(COLUMNS, cells))
    return rows


def _names(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def _resolve(dotted: str):
    """The object of a dotted name: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def cited(text: str) -> set[int]:
    """The equation numbers a docstring cites: "eq. (21)", "eq. 6", "eqs. (4)-(5)", "eqs. 14-29",
    "eqs. (33), (34)"."""
    numbers: set[int] = set()
    pattern = r"\beqs?\.\s*((?:\(?\d+\)?(?:\s*(?:-|–|,|and)\s*)?)+)"
    for run in re.findall(pattern, text or "", flags=re.IGNORECASE):
        for a, b in re.findall(r"\(?(\d+)\)?\s*[-–]\s*\(?(\d+)\)?", run):
            numbers.update(range(int(a), int(b) + 1))
        numbers.update(int(n) for n in re.findall(r"\d+", run))
    return numbers


def test_the_citation_parser():
    assert cited("eq. (21) and eq. 6") == {21, 6}
    assert cited("Eq. (32): f - min_f_q1") == {32}
    assert cited("eqs. (4)-(5); eqs. 14-16") == {4, 5, 14, 15, 16}
    assert cited("eqs. (33), (34)") == {33, 34}
    assert cited("the seed's equation") == set() and cited(None) == set()


def test_every_equation_has_a_row():
    rows = _rows()
    assert sorted(rows) == list(EQUATIONS)


def _function_cells():
    for number, row in _rows().items():
        for column in ("Production route", "Oracle"):
            yield number, column, row[column]


def test_every_function_exists_and_cites_its_equation():
    problems = []
    for number, column, cell in _function_cells():
        names = _names(cell)
        if not names:
            assert re.match(r"none \(.+\)", cell), f"eq. ({number}) {column}: {cell!r}"
            continue
        if cell.startswith("none"):  # a reason that names things: nothing to check
            continue
        for name in names:
            obj = _resolve(name)
            if isinstance(obj, property):
                obj = obj.fget
            if number not in cited(getattr(obj, "__doc__", "")):
                problems.append(f"eq. ({number}): {name} does not cite it")
    assert not problems, "\n".join(problems)


def test_every_test_exists():
    missing = []
    for number, row in _rows().items():
        names = _names(row["Tests"])
        assert names, f"eq. ({number}) names no test"
        for name in names:
            path, _, function = name.partition("::")
            file = ROOT / path
            tree = ast.parse(file.read_text(encoding="utf-8")) if file.is_file() else None
            defined = {
                node.name
                for node in ast.walk(tree or ast.Module(body=[], type_ignores=[]))
                if isinstance(node, ast.FunctionDef)
            }
            if not function.startswith("test_") or function not in defined:
                missing.append(f"eq. ({number}): {name}")
    assert not missing, "\n".join(missing)


def test_the_table_is_linked_from_the_docs_and_the_readme():
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    toctree = index[index.index("```{toctree}") :]
    assert "\nequations\n" in toctree[: toctree.index("```", 3)]
    assert "docs/equations.md" in (ROOT / "README.md").read_text(encoding="utf-8")


# ------------------------------------------------------------------ equations checked here
@pytest.fixture(scope="module", params=["revolute", "fourbar"])
def step(request):
    """An optimised gait of each robot at 1 m/s on a fine output grid, and its robot."""
    import bipedknee as bk

    biped = bk.load_biped(request.param)
    return biped, bk.optimize_gait(biped, 1.0, output_nodes=401)


def test_eq17_gravity_alone_changes_the_angular_momentum(step):
    """d sigma/dt = -m g (x_G - x_S) along the step, sigma from Pinocchio's momentum of each sample
    and differentiated in time by a spline, the CoM from the model (stance foot S at x = 0)."""
    from scipy.interpolate import CubicSpline

    biped, gait = step
    s = gait.samples
    sigma = np.array([biped.angular_momentum(q, dq) for q, dq in zip(s.q, s.dq)])
    x_g = np.array([biped.center_of_mass(q)[0][0] for q in s.q])
    rate = CubicSpline(s.t, sigma)(s.t, 1)
    expected = -biped.mass * biped.gravity * x_g
    inner = slice(5, -5)  # the spline's end conditions
    scale = np.abs(expected).max()
    np.testing.assert_allclose(rate[inner], expected[inner], atol=2e-4 * scale)


def test_eqs_19_to_24_along_an_optimised_step(step):
    """sigma^2 - sigma+^2 equals -2 m g int (x_G - x_S) f dq1 (eqs. 19-21) with f = sigma / dq1
    (eq. 14), sigma from Pinocchio; and the samples' dq1 is -sqrt(Phi + sigma+^2) / f (eqs.
    22-24), Phi from that quadrature (a spline's antiderivative over q1)."""
    from scipy.interpolate import CubicSpline

    biped, gait = step
    s = gait.samples
    q1, dq1 = s.q[:, 4], s.dq[:, 4]
    sigma = np.array([biped.angular_momentum(q, dq) for q, dq in zip(s.q, s.dq)])
    f = sigma / dq1  # eq. (14)
    assert np.all(f > 0) and np.all(dq1 < 0) and np.all(np.diff(q1) < 0)
    x_g = np.array([biped.center_of_mass(q)[0][0] for q in s.q])
    integrand = -2.0 * biped.mass * biped.gravity * x_g * f  # eq. (19)
    order = np.argsort(q1)
    antiderivative = CubicSpline(q1[order], integrand[order]).antiderivative()
    phi = antiderivative(q1) - antiderivative(q1[0])  # eqs. (20)-(21): 0 at the start
    scale = sigma[0] ** 2
    np.testing.assert_allclose(sigma**2 - sigma[0] ** 2, phi, atol=1e-5 * scale)
    np.testing.assert_allclose(dq1, -np.sqrt(phi + sigma[0] ** 2) / f, rtol=1e-5)  # eq. (24)


def test_eq16_df_dq1_is_the_velocity_quadratic_row(step):
    """df/dq1 = A_q1 Theta'' + C_q1 Theta' (eq. 16): the q1 row of the velocity-quadratic forces
    per unit dq1^2 of the Newton path profile equals the derivative of f (eq. 15) along the
    gait's virtual constraints, by central differences in q1."""
    from bipedknee.gait.profile import path_profile

    biped, gait = step
    vc = gait.virtual_constraints
    reduction = biped.reduction("single_support", "left")
    frame = biped.frame_id(biped.description.legs[biped.stance_legs("left")[1]].foot)
    q1 = np.linspace(vc.q1_end, vc.q1_start, 9)[1:-1]

    def profile(at):
        return path_profile(reduction, *vc.full(at), frame)

    h = 1e-5
    f_plus, f_minus = profile(q1 + h).q1_force[:, 4], profile(q1 - h).q1_force[:, 4]
    df = (f_plus - f_minus) / (2 * h)
    np.testing.assert_allclose(profile(q1).q2_force[:, 4], df, rtol=1e-6, atol=1e-6)
