"""Arrays packed into one table of addresses, for compiled calls with one argument.

A numba call costs about 80 ns per array argument (its type is checked and
the array unboxed on every call), more for a tuple of arrays: a kernel with
thirty arrays pays microseconds a call before it computes anything. A
:class:`PackedArrays` writes each array's address and shape into one int64
table, once; compiled code rebuilds the arrays from the table with the
accessors below (``f64_1d(table, k)`` and the like: views, no copy) and runs
the same arithmetic on them.

The table holds addresses, not the arrays: the :class:`PackedArrays` keeps a
reference to every array so that they stay valid, arrays written in place are
seen by the next call, and an array replaced by a new one needs a new table.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types
from numba.extending import intrinsic

#: int64 slots per array in a table: address, then the shape padded to three dimensions
SLOTS = 4


class PackedArrays:
    """The addresses and shapes of named arrays, in one int64 table.

    Parameters
    ----------
    specs : sequence of (name, dtype, ndim)
        What array ``k`` must be: the order fixes its place in the table.
    arrays : sequence of ndarray
        One per spec, C-contiguous.
    extra : int
        Free int64 slots after the arrays' (for integer scalars), from
        ``SLOTS * len(specs)``.

    Raises
    ------
    ValueError
        An array of the wrong dtype, rank or layout (named), or a count of
        arrays other than the specs'.
    """

    def __init__(self, specs, arrays, extra: int = 0):
        arrays = tuple(arrays)
        if len(arrays) != len(specs):
            raise ValueError(f"{len(arrays)} arrays for {len(specs)} table entries")
        table = np.zeros(SLOTS * len(specs) + extra, dtype=np.int64)
        for k, ((name, dtype, ndim), a) in enumerate(zip(specs, arrays)):
            if a.dtype != dtype or a.ndim != ndim or not a.flags.c_contiguous:
                raise ValueError(f"kernel argument {name}: expected a C-contiguous {ndim}-D "
                                 f"{np.dtype(dtype).name} array, got {a.ndim}-D {a.dtype} "
                                 f"(C-contiguous: {a.flags.c_contiguous})")
            shape = a.shape + (1,) * (3 - ndim)
            table[SLOTS * k:SLOTS * k + SLOTS] = (a.ctypes.data, *shape)
        #: the arrays, kept alive as long as the table is used
        self.arrays = arrays
        #: the int64 table the compiled code reads
        self.table = table


@intrinsic
def _pointer(typingctx, addr, like):
    """The address ``addr`` as a pointer to ``like``'s type (for ``numba.carray``)."""
    ptr = types.CPointer(like)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(ptr))

    return ptr(types.int64, like), codegen


@nb.njit(cache=True, inline="always")
def f64_1d(t, k):
    """Array ``k`` of table ``t``: float64, 1-D."""
    return nb.carray(_pointer(t[SLOTS * k], 0.0), (t[SLOTS * k + 1],))


@nb.njit(cache=True, inline="always")
def f64_2d(t, k):
    """Array ``k`` of table ``t``: float64, 2-D."""
    return nb.carray(_pointer(t[SLOTS * k], 0.0), (t[SLOTS * k + 1], t[SLOTS * k + 2]))


@nb.njit(cache=True, inline="always")
def f64_3d(t, k):
    """Array ``k`` of table ``t``: float64, 3-D."""
    return nb.carray(_pointer(t[SLOTS * k], 0.0), (t[SLOTS * k + 1], t[SLOTS * k + 2], t[SLOTS * k + 3]))


@nb.njit(cache=True, inline="always")
def i64_1d(t, k):
    """Array ``k`` of table ``t``: int64, 1-D."""
    return nb.carray(_pointer(t[SLOTS * k], np.int64(0)), (t[SLOTS * k + 1],))


@nb.njit(cache=True, inline="always")
def i64_2d(t, k):
    """Array ``k`` of table ``t``: int64, 2-D."""
    return nb.carray(_pointer(t[SLOTS * k], np.int64(0)), (t[SLOTS * k + 1], t[SLOTS * k + 2]))


@nb.njit(cache=True, inline="always")
def u64_1d(t, k):
    """Array ``k`` of table ``t``: uint64, 1-D."""
    return nb.carray(_pointer(t[SLOTS * k], np.uint64(0)), (t[SLOTS * k + 1],))


@nb.njit(cache=True, inline="always")
def u64_2d(t, k):
    """Array ``k`` of table ``t``: uint64, 2-D."""
    return nb.carray(_pointer(t[SLOTS * k], np.uint64(0)), (t[SLOTS * k + 1], t[SLOTS * k + 2]))


@nb.njit(cache=True, inline="always")
def u8_2d(t, k):
    """Array ``k`` of table ``t``: uint8, 2-D."""
    return nb.carray(_pointer(t[SLOTS * k], np.uint8(0)), (t[SLOTS * k + 1], t[SLOTS * k + 2]))
