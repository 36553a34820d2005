"""The cycle collector paused over the engine's computations, and restored after them."""

from __future__ import annotations

import gc

import pytest

from cad.collector import collector_paused
from cad.errors import InvalidInputError
from cad.qe import qe


def test_paused_inside_restored_after_even_on_an_exception():
    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled()
        with collector_paused():  # nested: the outer block's pause stays
            assert not gc.isenabled()
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(KeyError):
        with collector_paused():
            raise KeyError("inside")
    assert gc.isenabled()


def test_a_disabled_collector_stays_disabled():
    gc.disable()
    try:
        with collector_paused():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_qe_pauses_it_and_gives_it_back(monkeypatch: pytest.MonkeyPatch):
    from cad.lifting import Lifter

    seen: list[bool] = []
    lift = Lifter.lift

    def watched(self, *args, **kwargs):
        seen.append(gc.isenabled())
        return lift(self, *args, **kwargs)

    monkeypatch.setattr(Lifter, "lift", watched)
    qe("exists y: x^2 + y^2 < 1", variables=["x"])
    assert seen and not any(seen)
    assert gc.isenabled()
    with pytest.raises(InvalidInputError):
        qe("x^2 < 1", variables=["x", "x"])
    assert gc.isenabled()


def test_the_outermost_block_collects_what_it_deferred():
    events: list[tuple[str, int]] = []

    def seen(phase: str, info: dict) -> None:
        events.append((phase, info["generation"]))

    gc.callbacks.append(seen)
    try:
        with collector_paused(collect=True):
            with collector_paused(collect=True):  # nested: the outer block is still paused
                [[] for _ in range(10_000)]
            assert events == []  # no pass while paused, none at the nested block's end
        assert ("start", 0) in events
    finally:
        gc.callbacks.remove(seen)


def test_pauses_of_two_threads_nest():
    # regression: each pause kept its own "was it enabled": B's pause, opened inside A's, lost the collector
    # when A's ended, and a thread reading gc.isenabled() just before A's end could leave it disabled for good
    import threading

    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    held: list[bool] = []

    def a() -> None:
        with collector_paused():
            a_in.set()
            b_in.wait(5)
        a_out.set()

    def b() -> None:
        a_in.wait(5)
        with collector_paused():
            b_in.set()
            a_out.wait(5)
            held.append(not gc.isenabled())  # A's block has ended, B's holds

    threads = [threading.Thread(target=a), threading.Thread(target=b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert held == [True] and gc.isenabled()


def test_the_box_search_runs_paused():
    from cad.boxes import BoxLimits, approximate

    seen: list[bool] = []  # the search reports its progress at least once, at its end
    approximate("x^2 + y^2 < 1", {"x": (-2, 2), "y": (-2, 2)}, BoxLimits(max_depth=6, max_boxes=200),
                progress=lambda _report: seen.append(gc.isenabled()))
    assert seen and not any(seen) and gc.isenabled()


@pytest.mark.parametrize("formula, variables", [
    # free variables only (the trajectory problems' shape), quantified leaves, and a formula whose
    # first round's signs clash (derivative augmentation keeps that tree for the next round)
    ("x^2 + y^2 < 1 and x*y < 1/3 and (x - 1/2)^2 + y^2 > 1/9 and y^3 - x < 1/2", ["x", "y"]),
    ("exists z: x^2 + y^2 + z^2 < 1 and x*y*z > 1/20 and z^3 - x*y < 1/4", ["x", "y"]),
    ("forall x: x^4 + p*x^2 + q*x + r >= 0", ["p", "q", "r"]),
])
def test_a_finished_decomposition_leaves_no_cycles_for_the_collector(formula: str, variables: list[str]):
    # regression: the CAD tree's parent and child links, and recursive closures holding the list of
    # every leaf and the matrix's verdict memo, were cycles: the collection at qe's end had to find
    # every cell of the tree (1.1 M objects, 0.8 s of the 9 s of vehicle_deg4_symbolic_umax_vmax)
    collected: list[int] = []

    def seen(phase: str, info: dict) -> None:
        if phase == "stop":
            collected.append(info["collected"])

    gc.collect()
    gc.callbacks.append(seen)
    try:
        res = qe(formula, variables=variables)
    finally:
        gc.callbacks.remove(seen)
    assert res.stats["cells_built"] >= 200 and ("q" not in variables or res.stats["derivatives_added"])
    assert collected and sum(collected) < 100, (sum(collected), res.stats["cells_built"])
