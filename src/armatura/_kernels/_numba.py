"""The one import of numba (an optional dependency: the ``fast`` extra), and how it is set up.

Every kernel is compiled with :data:`jit`: ``cache=True`` (compiled once per machine, loaded
from ``__pycache__`` afterwards), ``fastmath=False`` (IEEE arithmetic in the order written, so
results match numpy's to rounding), ``error_model="numpy"`` (a division by zero gives inf or
nan as in numpy, and keeps loops vectorizable) and ``nogil=True``. :data:`jit_parallel` adds
``parallel=True`` for the drivers that split a batch into one contiguous range per thread.

:func:`stream_store` and :func:`store_fence` are the streaming (non-temporal) stores of the
kernels whose outputs are larger than the caches (``armatura._kernels.streaming``): such a
store goes to memory without first reading the line into the cache, as an ordinary store to a
line not in cache must (half the memory traffic of writing a large array).
"""

from __future__ import annotations

import functools
import os
import platform
from typing import Any

import numba
from llvmlite import ir
from numba import prange, types
from numba.extending import intrinsic

__all__ = [
    "bounds",
    "configure",
    "get_num_threads",
    "jit",
    "jit_inline",
    "jit_parallel",
    "prange",
    "spans",
    "store_fence",
    "stream_store",
]

_OPTIONS: dict[str, Any] = {
    "cache": True,
    "fastmath": False,
    "error_model": "numpy",
    "nogil": True,
}
# typed Any: a compiled function is called with arrays and numbers, as its Python source says
jit: Any = functools.partial(numba.njit, **_OPTIONS)
jit_parallel: Any = functools.partial(numba.njit, parallel=True, **_OPTIONS)
#: small helpers inlined into the kernels that call them (so their loops still vectorize)
jit_inline: Any = functools.partial(numba.njit, inline="always", **_OPTIONS)

# fork-safe layers first (GNU OpenMP is not fork-safe); the dispatcher keeps parallel kernels on
# the main thread, so workqueue's single-caller rule holds. The user's own setting wins.
if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    setattr(numba.config, "THREADING_LAYER_PRIORITY", ["tbb", "workqueue", "omp"])  # noqa: B010


def configure(threads: int | None) -> None:
    """Cap the parallel kernels at ``threads`` (at most numba's pool size); None: the pool."""
    pool = int(getattr(numba.config, "NUMBA_NUM_THREADS"))  # noqa: B009
    numba.set_num_threads(pool if threads is None else max(1, min(int(threads), pool)))


def get_num_threads() -> int:
    return int(numba.get_num_threads())


@jit
def spans(count: int, parts: int) -> int:
    """The length of each of ``parts`` contiguous ranges covering ``count`` items (compiled:
    the parallel drivers call it)."""
    return max(1, (count + max(1, parts) - 1) // max(1, parts))


@jit_inline
def bounds(count: int, parts: int, part: int) -> tuple[int, int]:
    """``(lo, hi)``: the range of ``part`` (from 0) of ``parts`` contiguous ranges of
    :func:`spans` items covering ``count`` items (empty past the end): a parallel driver's
    share of the batch."""
    step = spans(count, parts)
    return min(count, part * step), min(count, (part + 1) * step)


_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")


def _stream_store(typingctx: Any, arr: Any, index: Any, value: Any) -> Any:
    """``arr[index] = value`` (cast to ``arr``'s dtype) as a non-temporal store, for a flat
    C-contiguous ``arr`` and ``0 <= index < arr.size`` (not checked). Follow a run of them
    with :func:`store_fence` before the data is read by another thread."""
    sig = types.void(arr, index, value)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> None:
        data, i, v = args
        array = context.make_array(signature.args[0])(context, builder, data)
        ptr = builder.gep(array.data, [i])
        v = context.cast(builder, v, signature.args[2], signature.args[0].dtype)
        store = builder.store(v, ptr)
        store.set_metadata(
            "nontemporal", builder.module.add_metadata([ir.Constant(ir.IntType(32), 1)])
        )

    return sig, codegen


def _store_fence(typingctx: Any) -> Any:
    """Make the streaming stores before it visible to every thread (``sfence`` on x86, a full
    fence elsewhere): the end of each thread's part of a kernel that used them."""
    sig = types.void()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> None:
        if not _X86:
            builder.fence("seq_cst")
            return
        name = "llvm.x86.sse.sfence"
        fn = builder.module.globals.get(name)
        if fn is None:
            fn = ir.Function(builder.module, ir.FunctionType(ir.VoidType(), []), name=name)
        builder.call(fn, [])

    return sig, codegen


# typed Any, as jit is: the compiled kernels call them with arrays and numbers
stream_store: Any = intrinsic(_stream_store)
store_fence: Any = intrinsic(_store_fence)
