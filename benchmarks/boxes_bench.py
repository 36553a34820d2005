"""Benchmark of the certified box approximation (cad.boxes).

For each problem: boxes decided per second, and the time of the first complete run (breadth first,
max_depth increased two at a time) whose inner/outer volume ratio reaches 0.9 and 0.95.  For the
5- and 6-point quadrotor problems, which are far from converging in a minute, the time to the first
certified inner box and the ratio reached within the time cap (the boxes' and, with the undecided
boxes' affine cuts, volume.cut's; the times to 0.9 and 0.95 are measured without the cuts, then with
them); then the trajectory endpoint's
fallback on the 4-, 5- and 6-point problems (from the box the linear relations imply, with the
endpoint's limits, then without its limit on the boxes written out).  CAD timings
(cad.qe) are printed beside them for the small problems when the CAD facade is available.

    python benchmarks/boxes_bench.py [--cap SECONDS] [--problems benchmarks/problems.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cad.boxes import BoxLimits, approximate  # noqa: E402
from cad.errors import CadError  # noqa: E402
from models.scenarios import quadrotor_formula  # noqa: E402

DEFAULT_PROBLEMS = ROOT / "benchmarks" / "problems.json"
CONVERGING = ["dabbene_henrion_2d", "vehicle_chapter_deg3_2d", "quadrotor_theta_3d"]
CAD_SMALL = ["dabbene_henrion_2d", "vehicle_chapter_deg3_2d"]
THRESHOLDS = (Fraction(9, 10), Fraction(95, 100))


def exact_box(box: dict) -> dict:
    return {v: (Fraction(str(lo)), Fraction(str(hi))) for v, (lo, hi) in box.items()}


def time_to_ratios(formula: str, box: dict, cap: float, cuts: bool = False) -> dict:
    """Complete runs at growing depth until the ratio passes 0.95 or a run exceeds the cap; with
    ``cuts`` the ratio is volume.cut's (the undecided boxes cut), else the boxes' alone (cuts off)."""
    reached: dict[Fraction, tuple[int, float]] = {}
    last: dict = {}
    depth = 6
    spent = 0.0
    while spent < cap:
        start = time.perf_counter()
        out = approximate(formula, box, BoxLimits(max_depth=depth, max_boxes=10 ** 9), order="breadth",
                          time_budget=max(cap - spent, 0.01), cuts=cuts)
        seconds = time.perf_counter() - start
        spent += seconds
        if out["stopped_by"] == "time_budget":
            break
        ratio = Fraction(out["volume"]["cut"]["ratio"] if cuts else out["volume"]["ratio"])
        last = {"depth": depth, "ratio": float(ratio), "seconds": seconds, "stats": out["stats"],
                "examined": out["boxes_examined"]}
        for t in THRESHOLDS:
            if ratio >= t and t not in reached:
                reached[t] = (depth, seconds)
        if ratio >= THRESHOLDS[-1] or out["stopped_by"] == "complete":
            break
        depth += 2
    return {"reached": reached, "last": last}


def first_inner(formula: str, box: dict, cap: float) -> dict:
    """Smallest box budget (doubling) giving a certified inner box, then a run of ``cap`` seconds."""
    budget = 250
    found = None
    while found is None:
        start = time.perf_counter()
        out = approximate(formula, box, BoxLimits(max_depth=80, max_boxes=budget), time_budget=cap)
        seconds = time.perf_counter() - start
        if out["inner"]:
            found = (budget, seconds)
        elif out["stopped_by"] != "max_boxes" or seconds > cap:
            break
        budget *= 2
    long = approximate(formula, box, BoxLimits(max_depth=80, max_boxes=10 ** 9), time_budget=cap)
    return {"first": found, "long": long}


def fallback_run(n_free: int, cap: float, output: int | None) -> dict:
    """The trajectory endpoint's fallback on the n-point quadrotor problem, as a request without limits
    gets it: the box its linear relations imply (the endpoint's own service.engine.implied_box), the
    service's caps on depth (40) and boxes examined (200,000), at most ``output`` boxes written out
    (the endpoint's TRAJECTORY_OUTPUT, or None: no such limit), ``cap`` seconds."""
    from service.engine import implied_box
    from service.settings import Settings

    formula, _ = quadrotor_formula(n_free)
    caps = Settings()
    start = time.perf_counter()
    out = approximate(formula, implied_box(formula), BoxLimits(max_depth=caps.max_depth, max_boxes=caps.max_boxes,
                                                               max_output=output), time_budget=cap)
    return {"out": out, "seconds": time.perf_counter() - start}


def cad_seconds(formula: str, variables: list[str], cap: float) -> str:
    try:
        from cad.qe import QeOptions, qe
    except ImportError:
        return "cad.qe not available"
    start = time.perf_counter()
    try:
        qe(formula, variables=variables, options=QeOptions(time_budget=cap))
    except (CadError, ArithmeticError, ValueError) as err:  # a CAD failure is a benchmark result
        return f"CAD failed: {type(err).__name__}"
    return f"{time.perf_counter() - start:.2f} s"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cap", type=float, default=60.0, help="seconds per problem (default 60)")
    ap.add_argument("--problems", type=Path, default=DEFAULT_PROBLEMS)
    args = ap.parse_args(argv)
    problems = {p["name"]: p for p in json.loads(args.problems.read_text())} if args.problems.exists() else {}
    if not problems:
        print(f"problems file {args.problems} not found: only the quadrotor control-point problems run")

    print(f"{'problem':28s} {'decided/s':>10s} {'examined/s':>11s} {'ratio 0.9':>18s} {'ratio 0.95':>18s}  CAD")
    for name in CONVERGING:
        if name not in problems:
            continue
        p = problems[name]
        res = time_to_ratios(p["formula"], exact_box(p["box"]), args.cap)
        with_cuts = time_to_ratios(p["formula"], exact_box(p["box"]), args.cap, cuts=True)
        last = res["last"]
        cells = []
        for t in THRESHOLDS:
            if t in res["reached"]:
                depth, seconds = res["reached"][t]
                cells.append(f"{seconds:7.2f} s (d={depth})")
            else:
                cells.append(f"not in {args.cap:.0f} s")
        cad = cad_seconds(p["formula"], p["variables"], args.cap) if name in CAD_SMALL else "-"
        stats = last.get("stats", {})
        print(f"{name:28s} {stats.get('boxes_decided_per_second', 0):10.0f} "
              f"{stats.get('boxes_examined_per_second', 0):11.0f} {cells[0]:>18s} {cells[1]:>18s}  {cad}")
        if THRESHOLDS[-1] not in res["reached"] and last:
            print(f"{'':28s} best complete run: depth {last['depth']}, ratio {last['ratio']:.4f}")
        cut = [f"{with_cuts['reached'][t][1]:.2f} s (d={with_cuts['reached'][t][0]})" if t in with_cuts["reached"]
               else "not reached" for t in THRESHOLDS]
        print(f"{'':28s} with the cuts (volume.cut): 0.9 after {cut[0]}, 0.95 after {cut[1]}")

    for n_free in (5, 6):
        formula, box = quadrotor_formula(n_free)
        res = first_inner(formula, box, args.cap)
        long = res["long"]
        st = long["stats"]
        first = (f"first inner box after {res['first'][0]} boxes, {res['first'][1]:.2f} s"
                 if res["first"] else "no inner box")
        print(f"{f'quadrotor_{n_free}_points':28s} {st['boxes_decided_per_second']:10.0f} "
              f"{st['boxes_examined_per_second']:11.0f}  {first}; in {st['seconds']:.0f} s: "
              f"{len(long['inner'])} inner boxes, ratio {long['volume']['approx']['ratio']:.4f} "
              f"(with the cuts {long['volume']['cut']['approx']['ratio']:.4f}), "
              f"depth {long['depth']}")
    from service.routes.trajectories import TRAJECTORY_OUTPUT

    print(f"fallback of the trajectory endpoint (the box the linear relations imply, {args.cap:.0f} s, "
          f"the service's caps on depth and boxes examined; at most {TRAJECTORY_OUTPUT} boxes written out "
          "as the endpoint does, then without that limit):")
    for n_free, output in ((4, TRAJECTORY_OUTPUT), (5, TRAJECTORY_OUTPUT), (6, TRAJECTORY_OUTPUT),
                           (4, None), (5, None), (6, None)):
        res = fallback_run(n_free, args.cap, output)
        out = res["out"]
        st = out["stats"]
        first = f"{st['first_inner_seconds']:.2f} s" if st["first_inner_seconds"] is not None else "none"
        label = f"quadrotor_{n_free}_points, " + (f"<= {output} out" if output else "no output limit")
        print(f"{label:36s} ratio {out['volume']['approx']['ratio']:.4f} "
              f"(with the cuts {out['volume']['cut']['approx']['ratio']:.4f}), "
              f"{len(out['inner'])} inner boxes, first inner box after {first}, stopped by {out['stopped_by']}, "
              f"{res['seconds']:.1f} s in all")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
