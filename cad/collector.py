"""The cycle collector paused over a computation, for the engine's millions of short-lived objects.

CPython's collector traverses every tracked object young enough (and, in its full passes, the whole
heap) each few hundred allocations. The engine allocates millions of short-lived lists and tuples
that reference counting alone frees. Measured with gc.callbacks, its passes took 0.015-0.06 s of
qepcad_app_strip of benchmarks/classic.json (three runs in one process), but half of the box
search's time (quadrotor_theta_3d, whose queue of Bernstein tensors every full pass traverses). The
CAD tree's parent and child links are cycles: qe unlinks a finished tree (Cell.release), and the
walks over it are functions of their modules, not recursive closures (a closure that calls itself
is a cycle holding whatever it captured). Left linked, the collection at qe's end had to find every
cell: 1.1 M objects, 0.8 s of the 9 s of vehicle_deg4_symbolic_umax_vmax. The cycles that remain
(small closures, a caught exception's frames, the tree of a round abandoned mid-way, everything of
the sentences a monotone split decides inside the outer call) wait for the first collection after
the outermost pause ends: the memory they hold is bounded by one call. While any thread's pause is
open the collector stays off; a progress callback runs with it paused too.
"""

from __future__ import annotations

import gc
import threading
from contextlib import contextmanager
from typing import Iterator

__all__ = ["collector_paused"]

# the pauses of all threads nest in one count: the collector is disabled while any is open, and the
# last to close restores what the first found (a thread reading gc.isenabled() while another's pause
# held would otherwise leave it disabled for good)
_lock = threading.Lock()
_open = 0
_was_enabled = False


@contextmanager
def collector_paused(collect: bool = False) -> Iterator[None]:
    """Run the block with the cycle collector disabled; restore its state after (nested blocks and
    other threads' blocks too).

    ``collect``: the last block to close ends with the young generation's collection that the pause
    deferred (every object allocated and left alive meanwhile is in it), so that its cost falls in
    the block's time rather than on the caller's next allocation (for a timed computation; blocks
    entered many times over small steps leave it to the collector's own schedule)."""
    global _open, _was_enabled
    with _lock:
        if _open == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
        _open += 1
    try:
        yield
    finally:
        with _lock:
            _open -= 1
            restore = _open == 0 and _was_enabled
            if restore:
                gc.enable()
        if restore and collect:
            gc.collect(0)
