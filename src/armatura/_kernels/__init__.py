"""Compiled kernels behind the numpy implementations, and the switch between the two engines.

The public functions (``math.quat``, ``skeleton.fk``, ``skin``, ``anim.interp``) keep their pure
numpy code. When numba is installed (the ``fast`` extra) and the input is large enough to pay
for a call, they hand the arithmetic to a compiled kernel of this package instead; the results
agree with numpy's to rounding (1e-12 in float64, tested). Nothing here imports numba: a
family of kernels (``rotations``, ``fk``, ``skinning``, ``tracks``) is imported, and numba with
it, on its first use, so ``import armatura`` and the command line stay light.

- ``ARMATURA_KERNELS=numpy`` (or :func:`use` ``("numpy")``) forces the numpy path;
  ``numba`` requires the compiled one (an error when numba is missing); ``auto`` (the
  default) takes numba when it can be imported.
- ``ARMATURA_THREADS=N`` (or :func:`threads` ``(N)``) caps the threads of the parallel
  kernels; results are the same whatever the count (no reductions across threads).
- Parallel kernels run only from the main thread; other threads get the one-thread kernels
  (some of numba's threading layers cannot take launches from two threads at once).
"""

from __future__ import annotations

import importlib
import math
import os
import threading
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from armatura.errors import ValidationError

__all__ = [
    "ALIGN",
    "FAMILIES",
    "MINIMUM",
    "PARALLEL",
    "aligned",
    "available",
    "compiled_module",
    "elementwise",
    "engine",
    "flat",
    "flat_aligned",
    "idle_core",
    "load",
    "parallel",
    "prefault",
    "run",
    "streaming",
    "threads",
    "use",
]

#: the kernel families, one module each
FAMILIES = ("rotations", "fk", "skinning", "tracks")
ENGINES = ("auto", "numba", "numpy")
#: the least work (elements, joint-frames, vertex-frames, values) a family's kernel is called
#: for: below it the numpy path runs and numba is not even imported (a live per-frame call
#: never pays for loading it)
MINIMUM = {"rotations": 2048, "fk": 4096, "skinning": 16384, "tracks": 16384}
#: the least work a parallel kernel is started for: about 2 ms on one thread. Below it one
#: thread is as fast, and on a busy machine (more runnable threads than cores) a parallel
#: launch waits for a core to free up, which costs milliseconds
PARALLEL = {"rotations": 500_000, "fk": 200_000, "skinning": 400_000, "tracks": 4_000_000}

#: outputs of at least this many bytes are written with streaming stores (the skinning
#: kernels): larger than a core's L2 and much of a shared L3, so that the lines would leave
#: the caches before anyone read them again; a smaller output (a game loop's frame) stays in
#: cache for its reader
STREAM_BYTES = 8 << 20

#: a fresh output of at least this many bytes has its pages mapped by the calling thread
#: before a parallel kernel writes it (:func:`prefault`)
PREFAULT_BYTES = 1 << 20
_PAGE = 4096
#: the alignment (bytes) of the tables the kernels read with vector loads (:func:`aligned`): a
#: cache line, and one AVX-512 register
ALIGN = 64

_MISSING: Any = object()


class _State:
    """The one piece of process state: which engine is wanted, what has been loaded."""

    def __init__(self) -> None:
        self.mode = os.environ.get("ARMATURA_KERNELS", "auto").strip().lower() or "auto"
        raw = os.environ.get("ARMATURA_THREADS", "").strip()
        self.threads: int | None = int(raw) if raw.isdigit() and int(raw) > 0 else None
        self.numba: ModuleType | Any | None = _MISSING  # the numba module, None if absent
        self.error = ""
        self.families: dict[str, ModuleType] = {}  # compiled modules by name
        self.lock = threading.Lock()


_state = _State()


def _check_mode(mode: str) -> str:
    if mode not in ENGINES:
        raise ValidationError(
            f"kernels: expected one of {', '.join(ENGINES)} (ARMATURA_KERNELS or "
            f"armatura.kernels.use), got {mode!r}"
        )
    return mode


def _load_numba() -> ModuleType | None:
    """numba, imported once (None when it cannot be imported)."""
    if _state.numba is _MISSING:
        with _state.lock:
            if _state.numba is _MISSING:
                try:
                    from armatura._kernels import _numba
                except ImportError as exc:  # numba missing, or broken against this numpy
                    _state.error = f"{type(exc).__name__}: {exc}"
                    _state.numba = None
                else:
                    _numba.configure(_state.threads)
                    _state.numba = _numba
    return _state.numba


def available() -> bool:
    """Whether the compiled kernels can run here (numba imports; this imports it)."""
    return _load_numba() is not None


def use(mode: str) -> None:
    """Choose the engine: ``"numba"`` (an error when numba cannot be imported), ``"numpy"``
    or ``"auto"`` (numba when available). Same as setting ``ARMATURA_KERNELS``."""
    mode = _check_mode(str(mode).strip().lower())
    if mode == "numba" and not available():
        raise ValidationError(
            f"kernels: numba is not available ({_state.error}); pip install 'armatura[fast]'"
        )
    _state.mode = mode


def engine() -> str:
    """The engine in force: ``"numba"`` or ``"numpy"``."""
    mode = _check_mode(_state.mode)
    if mode == "numpy":
        return "numpy"
    if available():
        return "numba"
    if mode == "numba":
        raise ValidationError(
            f"kernels: ARMATURA_KERNELS=numba but numba is not available ({_state.error}); "
            "pip install 'armatura[fast]'"
        )
    return "numpy"


def threads(count: int | None = None) -> int:
    """Set (``count``) and return the thread count of the parallel kernels.

    Without numba this only records the count (1 is returned). With it, the count is capped
    by numba's pool size (``NUMBA_NUM_THREADS``, the machine's cores by default)."""
    if count is not None:
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ValidationError(f"threads: expected an integer >= 1, got {count!r}")
        _state.threads = count
    nb = _load_numba()
    if nb is None:
        return 1
    if count is not None:
        nb.configure(count)
    return int(nb.get_num_threads())


def parallel() -> bool:
    """Whether a parallel kernel may run now: more than one thread, the main thread, and a
    core with nothing to run at this moment (:func:`idle_core`)."""
    nb = _state.numba
    if nb is None or nb is _MISSING:
        return False
    if threading.current_thread() is not threading.main_thread() or nb.get_num_threads() < 2:
        return False
    return idle_core()


def idle_core() -> bool:
    """Whether a core is idle now: fewer threads ready to run than cores (Linux's
    ``/proc/loadavg`` counts them, this thread included); True where it cannot be read.

    A parallel launch on a machine whose cores are all taken waits for the scheduler to give
    its other threads a turn: on the shared 2-core machine that made a 5 ms kernel take 10 to
    20 ms. Then one thread is faster, and the results are the same either way.

    This process's other running threads are not counted: right after a parallel kernel the
    thread pool's workers spin, waiting for more work, and would otherwise make every second
    call of a loop over a batch run on one thread."""
    running = _runnable()
    if running is None:
        return True
    cores = os.cpu_count() or 1
    if running < cores:
        return True
    return running - _own_running() < cores


def _runnable() -> int | None:
    """Threads ready to run on the whole machine, the caller included (``/proc/loadavg``'s
    fourth field), or None where it cannot be read."""
    try:
        with open("/proc/loadavg", "rb") as f:
            return int(f.read().split()[3].split(b"/")[0])
    except (OSError, ValueError, IndexError):
        return None


def _own_running() -> int:
    """This process's threads in the running state, the calling one excepted (0 where Linux's
    ``/proc/self/task`` cannot be read)."""
    me = threading.get_native_id()
    count = 0
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return 0
    for task in tasks:
        if task == str(me):
            continue
        try:
            with open(f"/proc/self/task/{task}/stat", "rb") as f:
                state = f.read().rsplit(b")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        count += state == b"R"
    return count


def load(family: str, work: int) -> ModuleType | None:
    """The compiled kernels of ``family`` for a job of ``work`` (importing numba on first
    use), or None for the numpy path: ``work`` below ``MINIMUM[family]`` (tested first, so
    small inputs never load numba) or the numpy engine in force."""
    if work < MINIMUM[family]:
        return None
    return compiled_module(f"armatura._kernels.{family}")


def compiled_module(name: str) -> ModuleType | None:
    """The module of compiled kernels ``name`` (imported on first use, numba with it), or None
    while the numpy engine is in force (the mode may change after a load)."""
    if engine() != "numba":
        return None
    mod = _state.families.get(name)
    if mod is None:
        mod = _state.families[name] = importlib.import_module(name)
    return mod


def run(
    family: ModuleType,
    name: str,
    work: int,
    *args: Any,
    tail: tuple[int, ...] = (),
    fresh: Sequence[np.ndarray] = (),
) -> None:
    """Call kernel ``name`` of ``family``: its parallel driver ``name_parallel(*args,
    threads)`` (one contiguous part per thread) when ``work`` is large enough and
    :func:`parallel` allows, else the one-thread kernel ``name(*args, *tail)`` (``tail``:
    e.g. the whole vertex range of the skinning kernels). ``fresh``: the outputs the caller
    has just allocated, mapped by :func:`prefault` before a parallel launch."""
    short = family.__name__.rsplit(".", 1)[-1]
    if work >= PARALLEL[short] and parallel():
        for out in fresh:
            prefault(out)
        parts = _state.numba.get_num_threads()  # type: ignore[union-attr]
        getattr(family, name + "_parallel")(*args, int(parts))
    else:
        getattr(family, name)(*args, *tail)


def prefault(out: np.ndarray) -> None:
    """Map the pages of a freshly allocated C-contiguous ``out`` of :data:`PREFAULT_BYTES` or
    more from this thread: one store per 4 KiB page (its contents are to be overwritten).

    Memory the system has just handed over has no pages yet; the first store to each one
    maps it, and numpy asks for 2 MiB pages for large arrays. When a pool thread on another
    core takes those first stores, the system may stop to gather free 2 MiB pages for it: a
    40 MB forward kinematics output took 55-75 ms on two threads in the first several calls
    of a process (4-6 ms afterwards, 5-8 ms on one thread). Mapped here first, the kernel
    writes mapped memory; the stores themselves cost microseconds."""
    if out.nbytes < PREFAULT_BYTES or not out.flags.c_contiguous:
        return
    flat_view = out.reshape(-1).view(np.uint8)
    flat_view[::_PAGE] = 0


def streaming(nbytes: int) -> bool:
    """Whether an output of ``nbytes`` is written with streaming stores (:data:`STREAM_BYTES`)."""
    return nbytes >= STREAM_BYTES


def flat(x: ArrayLike, dtype: Any = np.float64) -> np.ndarray:
    """``x`` as a flat C-contiguous array of ``dtype`` (no copy when it already is one)."""
    return np.ascontiguousarray(x, dtype=dtype).reshape(-1)


def aligned(count: int, dtype: Any = np.float64) -> np.ndarray:
    """An uninitialised flat array of ``count`` items whose data starts on a
    :data:`ALIGN`-byte boundary: a kernel's vector loads from it then never straddle two
    cache lines (numpy's own arrays start 16 bytes past one; on the SMPL-sized skinning case
    the palette rows so aligned took the one-thread kernel from 5.8 ms to 4.4-4.7)."""
    kind = np.dtype(dtype)
    raw = np.empty(count * kind.itemsize + ALIGN, dtype=np.uint8)
    start = -raw.ctypes.data % ALIGN
    return raw[start : start + count * kind.itemsize].view(kind)


def flat_aligned(x: ArrayLike, dtype: Any = np.float64) -> np.ndarray:
    """``x`` as a flat C-contiguous array of ``dtype`` on an :data:`ALIGN`-byte boundary (a
    copy unless it already is one)."""
    arr = np.asarray(x)
    if arr.dtype == dtype and arr.flags.c_contiguous and arr.ctypes.data % ALIGN == 0:
        return arr.reshape(-1)
    out = aligned(arr.size, dtype)
    np.copyto(out.reshape(arr.shape), arr, casting="unsafe")
    return out


def elementwise(
    name: str,
    batch: tuple[int, ...],
    inputs: Sequence[tuple[np.ndarray, int]],
    element: tuple[int, ...],
    *,
    spread: bool = False,
) -> np.ndarray | None:
    """``rotations.name`` over the broadcast ``batch``, or None for the numpy path.

    ``inputs`` are ``(array, width)``: arrays ``(..., width)`` (``width`` 1: no element
    axis) whose batch is either the whole ``batch`` or a single element (the kernels
    broadcast one row); ``spread`` repeats single rows to the whole batch (for a kernel that
    broadcasts none). Any other broadcast, or a batch below ``MINIMUM``, is None."""
    count = math.prod(batch)
    family = load("rotations", count)
    if family is None:
        return None
    args = []
    for arr, width in inputs:
        rows = arr.size // width
        if rows == 1 and spread:
            arr = np.broadcast_to(arr.reshape(width), (count, width))
        elif rows not in (1, count):
            return None
        args.append(flat(arr))
    out = np.empty((*batch, *element))
    run(family, name, count, *args, out.reshape(-1), fresh=(out,))
    return out
