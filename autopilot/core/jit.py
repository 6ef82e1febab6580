"""numba's ``njit`` where numba is installed, else the plain Python function.

Every equation of the model, the controller, the allocation and the metrics is written once, as
a plain function over float64 arrays and Python floats (``dynamics.py``, ``antsmc.py``,
``allocation.py``, ``control.py``, ...), and decorated with :func:`njit`. With numba the
function is compiled to machine code on its first call and cached on disk (``cache=True``: the
``__pycache__`` beside the source, or ``NUMBA_CACHE_DIR`` for a read-only install); without
numba, or with ``NUMBA_DISABLE_JIT=1``, the very same function runs as Python. No fast-math:
IEEE arithmetic in the order written, the same libm calls, so the two give the same bits
(tests/test_numerics.py). ``error_model="numpy"``: a division by zero gives inf or NaN as in
numpy instead of raising, in both modes. See docs/numerics.md.

The on-disk cache: numba invalidates a cached function when its own file changes, not when a
function it calls (in another file) does. So the cache lives in a directory named after a
fingerprint of every file with compiled functions (``SOURCES``): a changed equation anywhere
gets a fresh cache. The directory is ``$NUMBA_CACHE_DIR/uuv-<fingerprint>`` when that
variable is set (a read-only install: ``/var/cache/uuv-autopilot``), else
``autopilot/__pycache__/numba-<fingerprint>`` beside the sources when writable, else
``~/.cache/uuv-autopilot/numba-<fingerprint>``.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

numba: Any
try:
    import numba

    AVAILABLE = True
except ImportError:  # plain Python: slower, the same results
    numba = None
    AVAILABLE = False

COMPILED = AVAILABLE and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")
"""Whether the decorated functions run as machine code in this process."""

_ROOT = Path(__file__).resolve().parents[2]
SOURCES = (*sorted((_ROOT / "autopilot" / "core").glob("*.py")),
           *(_ROOT / "sitl" / f for f in ("kernel.py", "metrics.py", "physical_limit.py")))


def fingerprint() -> str:
    """sha1 of the sources with compiled functions (and of numba's version)."""
    h = hashlib.sha1(b"" if numba is None else numba.__version__.encode())
    for path in SOURCES:
        if path.exists():
            h.update(path.name.encode() + path.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where the compiled functions are cached (see the module's docstring)."""
    name = fingerprint()
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        return Path(given) / f"uuv-{name}"
    beside = _ROOT / "autopilot" / "__pycache__"
    if os.access(beside if beside.exists() else beside.parent, os.W_OK):
        return beside / f"numba-{name}"
    return Path.home() / ".cache" / "uuv-autopilot" / f"numba-{name}"


if numba is not None and COMPILED:
    numba.config.CACHE_DIR = str(cache_dir())


def njit(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, cached, no fast-math) where available."""
    if numba is None:
        return fn
    # _nrt=True said explicitly: a function compiled on demand from a loop without reference
    # counting (njit_loop) would otherwise inherit that loop's setting, and fail to allocate
    compiled: F = numba.njit(cache=True, error_model="numpy", _nrt=True)(fn)
    return compiled


def njit_inline(fn: F) -> F:
    """``njit`` for a small leaf function, inlined into its compiled callers: a call between
    compiled functions costs more than such a function's arithmetic (and a reference count
    per array argument)."""
    if numba is None:
        return fn
    compiled: F = numba.njit(cache=True, error_model="numpy", inline="always",
                                 _nrt=True)(fn)
    return compiled


def njit_loop(fn: F) -> F:
    """``njit`` without numba's reference counting, for a compiled loop over the step
    functions (``sitl.kernel``) that allocates nothing: its caller owns every array it sees for
    the whole call, so no count is needed. With counting, numba increfs and decrefs every array
    argument of every function it inlines, once per step (atomic operations: about a quarter of
    a run), and its pruner cannot remove them across the branches of the control step. An array
    made inside such a function fails to compile; the functions it calls that do allocate (the
    saturation-aware mixers, RK4) are compiled apart, with counting, and called."""
    if numba is None:
        return fn
    compiled: F = numba.njit(cache=True, error_model="numpy", _nrt=False)(fn)
    return compiled

