"""Designs that do not depend on the machine's thread count.

A threaded BLAS splits a matrix product or solve across threads, and the
rounding then depends on how many there are: the GPC gain of a 300-sample
horizon differs in its last bits between one and two threads, and so does
every run that uses it.  The designs therefore run with BLAS (and OpenMP)
limited to one thread; they are small enough that nothing is lost.
"""
from __future__ import annotations

import functools

from threadpoolctl import threadpool_limits


def single_threaded(fn):
    """Run ``fn`` with BLAS/OpenMP pools limited to one thread (restored afterwards)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with threadpool_limits(limits=1):
            return fn(*args, **kwargs)
    return wrapper
