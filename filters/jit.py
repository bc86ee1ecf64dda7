"""Compiling numba functions before a real-time loop needs them.

numba compiles a function at its first call, for the types of that call's
arguments: seconds per function on a cold cache (tens of seconds for a
model's whole cycle), milliseconds to load from a warm one. A front end's
code is built before its cycle starts; :func:`compile_for` does the same for
a call a cycle will make, without making it, since the call would move state
that must not move yet.
"""

from __future__ import annotations

import numba as nb


def compile_for(func, *args) -> None:
    """Compile ``func`` for the argument types of ``func(*args)``, without calling it.

    Parameters
    ----------
    func : numba dispatcher
        An ``@njit`` function (its disk cache is used when it has one).
    *args
        Arguments like those of the calls to come: the same types, dtypes,
        ranks, layouts and writeability. Their values are not read.
    """
    func.compile(tuple(nb.typeof(a) for a in args))
