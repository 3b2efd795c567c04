"""LLVM settings of the kernels' compilation, applied to these kernels only.

Numba optimises every function it compiles at ``NUMBA_OPT`` (3 by default) with LLVM's loop
vectorizer on. The kernels loop over a few nodes and joints at a time: at optimisation level 1
without the loop vectorizer they ran as fast (``benchmarks/bench_gait.py``, docs/performance.md)
and their first compilation took less CPU time (``benchmarks/bench_first_run.py``). Without
``fastmath`` neither setting changes a floating-point result: LLVM may not reassociate, contract
or reorder floating-point operations, so the gaits are the same bit for bit (held by
tests/gait/test_kernel_llvm.py on both robots, against kernels compiled with Numba's own
settings in another process).

The settings apply while one of the kernels compiles (:func:`apply_to`): Numba's configuration is
changed and restored under Numba's global compiler lock, which every compilation in the process
holds, so a user's own Numba functions compiling in another thread never see them. Numba's
helper implementations first compiled inside a kernel (``np.empty`` and the like) are optimised
again, at the user's level, in the module of any user function that links them later.

``BIPEDKNEE_KERNEL_LLVM`` overrides :data:`DEFAULT`: ``numba`` (Numba's own settings, as set by
its ``NUMBA_*`` variables) or a comma-separated subset of ``opt=1,loop_vectorize=0,
slp_vectorize=0``. The settings are part of the kernels' cache key
(:func:`~._jit.source_key`): Numba's cache index does not record them.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields

from numba.core import config, registry
from numba.core.compiler_lock import global_compiler_lock

from ...exceptions import InvalidInput

#: Environment variable of the settings (see the module doc).
ENVIRONMENT = "BIPEDKNEE_KERNEL_LLVM"


@dataclass(frozen=True)
class LLVMSettings:
    """LLVM settings of a kernel's compilation (Numba's ``NUMBA_OPT``, ``NUMBA_LOOP_VECTORIZE`` and
    ``NUMBA_SLP_VECTORIZE``).

    Attributes:
        opt: LLVM optimisation level of the IR passes, 1-3. Level 0 is refused: it leaves constant
            arrays of the kernels as dynamic globals, which Numba cannot cache (measured: the
            kernels would compile again in every process).
        loop_vectorize: LLVM's loop vectorizer.
        slp_vectorize: LLVM's superword-level (straight-line) vectorizer.
    """

    opt: int = 1
    loop_vectorize: bool = False
    slp_vectorize: bool = False

    def __post_init__(self):
        if isinstance(self.opt, bool) or self.opt not in (1, 2, 3):
            raise InvalidInput(
                "opt", self.opt, "an LLVM optimisation level 1, 2 or 3 (0 cannot be cached)"
            )
        for name in ("loop_vectorize", "slp_vectorize"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidInput(name, getattr(self, name), "a bool")

    @property
    def key(self) -> str:
        """Text of the settings for the cache key (a ``BIPEDKNEE_KERNEL_LLVM`` value of them)."""
        loop, slp = int(self.loop_vectorize), int(self.slp_vectorize)
        return f"opt={self.opt},loop_vectorize={loop},slp_vectorize={slp}"


#: The kernels' settings unless ``BIPEDKNEE_KERNEL_LLVM`` says otherwise: the measured cheapest
#: compilation with no loss of speed (docs/performance.md, "The first run").
DEFAULT = LLVMSettings()

#: ``BIPEDKNEE_KERNEL_LLVM`` value of Numba's own settings (nothing changed).
NUMBA = "numba"


def parse(text: str | None) -> LLVMSettings | None:
    """Settings of a ``BIPEDKNEE_KERNEL_LLVM`` value: :data:`DEFAULT` for None or an empty text,
    None for ``numba`` (Numba's own settings), else the fields given (``opt=2,loop_vectorize=1``;
    the others as in :data:`DEFAULT`).

    Raises:
        InvalidInput: An unknown field or a value that is not an integer, or one out of range.
    """
    if text is None or not text.strip():
        return DEFAULT
    if text.strip().lower() == NUMBA:
        return None
    names = {f.name for f in fields(LLVMSettings)}
    values: dict[str, int | bool] = {}
    for item in text.split(","):
        name, _, value = item.partition("=")
        name = name.strip()
        if name not in names or not value.strip().lstrip("-").isdigit():
            raise InvalidInput(
                ENVIRONMENT, text, f"'{NUMBA}' or name=integer pairs of {sorted(names)}"
            )
        number = int(value)
        values[name] = number if name == "opt" else bool(number)
    return LLVMSettings(**values)


@functools.lru_cache(maxsize=1)
def settings() -> LLVMSettings | None:
    """The settings of this process's kernels (read once from ``BIPEDKNEE_KERNEL_LLVM``; None:
    Numba's own)."""
    return parse(os.environ.get(ENVIRONMENT))


def cache_key() -> str:
    """Text of this process's settings for the cache key (with Numba's own: its configuration's
    values, which its ``NUMBA_*`` variables set)."""
    chosen = settings()
    if chosen is None:
        return f"{NUMBA} opt={config.OPT!r},{config.LOOP_VECTORIZE},{config.SLP_VECTORIZE}"
    return chosen.key


@contextmanager
def applied(chosen: LLVMSettings | None) -> Iterator[None]:
    """Numba's configuration set to ``chosen`` (nothing for None) for the block, under Numba's
    global compiler lock, and restored after it."""
    if chosen is None:
        yield
        return
    with global_compiler_lock:
        # Numba creates its target machine (machine-code optimisation, process-wide) with the
        # configuration of its first compilation: create it first, with the user's.
        registry.cpu_target.target_context  # noqa: B018 - a lazy property, created here
        config.reload_config()  # a changed NUMBA_* variable is read now, not mid-compilation
        saved = (config.OPT, config.LOOP_VECTORIZE, config.SLP_VECTORIZE)
        config.OPT = config._OptLevel(chosen.opt)
        config.LOOP_VECTORIZE = int(chosen.loop_vectorize)
        config.SLP_VECTORIZE = int(chosen.slp_vectorize)
        try:
            yield
        finally:
            config.OPT, config.LOOP_VECTORIZE, config.SLP_VECTORIZE = saved


def apply_to(dispatcher) -> None:
    """Have every compilation of ``dispatcher`` (a call with new argument types, an explicit
    ``compile``, or a kernel that calls it) run with this process's :func:`settings`."""
    compile_ = dispatcher.compile

    @functools.wraps(compile_)
    def compile(sig):
        with applied(settings()):
            return compile_(sig)

    dispatcher.compile = compile  # Numba calls self.compile for each of these
