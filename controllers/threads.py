"""Designs that do not depend on the machine's thread count, nor on other threads of the process.

A threaded BLAS splits a matrix product or solve across threads, and the
rounding then depends on how many there are: the GPC gain of a 300-sample
horizon differs in its last bits between one and two threads, and so does
every run that uses it.  The designs therefore run with BLAS (and OpenMP)
limited to one thread; they are small enough that nothing is lost.

OpenBLAS's thread count is one for the whole process, and threadpoolctl
lets one Python thread at a time change it (the first to set it; the others'
limits are silently ignored until that thread's last ``threadpool_limits``
block ends).  Designs in several threads at once therefore got in each
other's way: a design entering while another held the limit set nothing,
and the first one leaving restored the count while the second was still
running, which then came out with two threads (its closed-loop run
differed from the same run made alone, by 1e-10 rad); the second one's
exit then "restored" the one thread it had found, and the process stayed
at one thread.  So the designs of a process take turns (a lock): each sets
the limit, designs and restores it, in its own thread, with no other design
in between.  A design takes milliseconds (an H-infinity synthesis that is
not shipped, seconds): nothing is lost.
"""
from __future__ import annotations

import functools
import threading

from threadpoolctl import threadpool_limits

#: One design at a time in the process (reentrant: a design may call another).
_DESIGN_LOCK = threading.RLock()


def single_threaded(fn):
    """Run ``fn`` with BLAS/OpenMP pools limited to one thread (restored afterwards), one design at a time."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with _DESIGN_LOCK, threadpool_limits(limits=1):
            return fn(*args, **kwargs)
    return wrapper
