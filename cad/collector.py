"""The cycle collector paused over a computation whose objects hold no cycles it could reclaim.

CPython's collector traverses every tracked object young enough (and, in its full passes, the whole
heap) each few hundred allocations. The engine allocates millions of short-lived lists and tuples
that reference counting alone frees; its only cycles are the finished CAD tree's parent and child
links, garbage when the tree is dropped, after the computation. Measured on qepcad_app_strip of
benchmarks/classic.json: the collector took 0.09-0.11 s of a 0.59 s decomposition.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager
from typing import Iterator

__all__ = ["collector_paused"]


@contextmanager
def collector_paused(collect: bool = False) -> Iterator[None]:
    """Run the block with the cycle collector disabled; restore its state after (nested calls too).

    ``collect``: the outermost block ends with the young generation's collection that the pause
    deferred (every object the block allocated and left alive is in it), so that its cost falls in
    the block's time rather than on the caller's next allocation (for a timed computation; blocks
    entered many times over small conversions leave it to the collector's own schedule)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
            if collect:
                gc.collect(0)
