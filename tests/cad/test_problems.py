"""Every benchmark problem of benchmarks/problems.json (the repository's copy), checked at random points.

Each problem is solved once, in a subprocess of its own, one problem at a time (heavy problems side by side
only slow each other down on a small machine), with a generous ``time_budget``; a subprocess still running
well after its budget is killed.  Every problem must be solved: running out of the budget is a failure, not
an xfail, and so is a missing problems file.  Speed is not asserted here (the 60 s target is measured by
benchmarks/run_benchmarks.py): the budget is a hang guard, far above the minute or so the slowest problem
needs on a 2-core machine.

A solved problem's membership (from the cached ``to_dict`` form, as the service serves it) must equal
direct exact evaluation of the input formula (quantifier-free problems) or the z3 oracle (quantified
problems; points z3 cannot decide are skipped) at ~150 points of the problem's box, biased to corners,
zero coordinates, small-denominator rationals and points on the boundaries of the relations; the
returned quantifier-free formula, when exact, must agree at the same points.
"""

from __future__ import annotations

import fcntl
import json
import os
import random
import subprocess
import sys
import tempfile
import time
import zlib
from fractions import Fraction
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import decide, random_points  # noqa: E402

from cad.formula import Quantified, atoms, evaluate_at, parse_formula, parse_polynomial  # noqa: E402
from cad.poly import Poly  # noqa: E402
from cad.qe import QeResult  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS_PATH = ROOT / "benchmarks" / "problems.json"
TIME_BUDGET = 900.0   # generous: a slow or loaded machine must still solve every problem
GRACE = 120.0         # the engine checks its deadline between steps; allow it this long to notice
N_POINTS = 150

_WORKER = r"""
import json, sys, time
from cad.qe import qe
from cad.errors import BudgetExceededError
p = json.loads(sys.argv[1])
t = time.monotonic()
try:
    r = qe(p["formula"], variables=p["variables"], options={"time_budget": float(sys.argv[2])})
    out = {"status": "ok", "result": r.to_dict()}
except BudgetExceededError as e:
    out = {"status": "budget", "limit": e.limit, "message": str(e)}
except Exception as e:  # reported as a test failure by the parent
    out = {"status": "error", "type": type(e).__name__, "message": str(e)}
out["seconds"] = time.monotonic() - t
with open(sys.argv[3], "w") as fh:
    json.dump(out, fh)
"""


# read at collection: a missing or unreadable file is a collection error, never a skip
PROBLEMS = json.loads(PROBLEMS_PATH.read_text())


# one problem at a time on the machine, also across the test processes of the README's pytest -n 2
_LOCK = Path(tempfile.gettempdir()) / f"flatcad-benchmark-problems-{zlib.crc32(str(ROOT).encode()):08x}.lock"


class _Runs:
    """``get(name)`` solves one problem in a subprocess and waits for it: one problem at a time (_LOCK)."""

    def __init__(self) -> None:
        self.tmp = tempfile.TemporaryDirectory(prefix="flatcad_problems_")
        self.results: dict[str, dict] = {}
        self.env = dict(os.environ)
        self.env["PYTHONPATH"] = str(ROOT) + os.pathsep + self.env.get("PYTHONPATH", "")

    def get(self, name: str) -> dict:
        if name in self.results:
            return self.results[name]
        p = next(q for q in PROBLEMS if q["name"] == name)
        out = Path(self.tmp.name) / f"{name}.json"
        with open(_LOCK, "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
            t0 = time.monotonic()
            proc = subprocess.Popen([sys.executable, "-c", _WORKER, json.dumps(p), str(TIME_BUDGET), str(out)],
                                    cwd=str(ROOT), env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            try:
                _, err = proc.communicate(timeout=TIME_BUDGET + GRACE)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
                err = None
        if err is None:
            res = {"status": "killed", "seconds": time.monotonic() - t0}
        else:
            if out.exists():
                res = json.loads(out.read_text())
            else:
                res = {"status": "error", "type": "crash", "message": err.decode(errors="replace")[-2000:]}
        self.results[name] = res
        return res

    def close(self) -> None:
        self.tmp.cleanup()


@pytest.fixture(scope="module")
def runs():
    r = _Runs()
    yield r
    r.close()


# ---------------------------------------------------------------------------- test points
def _box(p: dict) -> dict[str, tuple[Fraction, Fraction]]:
    return {v: (Fraction(str(a)), Fraction(str(b))) for v, (a, b) in p["box"].items()}


def _boundary_points(polys: list[Poly], box: dict[str, tuple[Fraction, Fraction]], rng: random.Random,
                     per_poly: int = 3) -> list[dict[str, Fraction]]:
    """Rational points of the box on the zero sets of polynomials that are linear in some variable."""
    names = list(box)
    out: list[dict[str, Fraction]] = []
    for q in polys:
        if not q.variables() or not q.variables() <= set(names):
            continue
        for v in sorted(q.variables()):
            if q.degree(v) != 1:
                continue
            coeffs = q.coefficients(v)
            made = 0
            for _ in range(4 * per_poly):
                pt: dict[str, Fraction] = {}
                for w in names:
                    if w != v:
                        lo, hi = box[w]
                        den = rng.choice((1, 2, 4, 10, 97))
                        pt[w] = lo + (hi - lo) * Fraction(rng.randint(0, den), den)
                c1 = coeffs[1].evaluate(pt)
                if c1 == 0:
                    continue
                c0 = coeffs.get(0, Poly()).evaluate(pt)
                x = -c0 / c1
                lo, hi = box[v]
                if lo <= x <= hi:
                    pt[v] = x
                    out.append(pt)
                    made += 1
                    if made >= per_poly:
                        break
            break
    return out


def _points(p: dict, res: QeResult | None, f) -> list[dict[str, Fraction]]:
    box = _box(p)
    rng = random.Random(zlib.crc32(p["name"].encode()))
    polys = [a.poly for a in atoms(f)]
    if res is not None:
        if res.formula is not None and res.formula_status == "exact":
            polys += [a.poly for a in atoms(parse_formula(res.formula))]
        for cell in res.cells:
            for cond in cell["conditions"]:
                for key in ("lower", "upper", "equals"):
                    b = cond.get(key)
                    if b is not None:  # one root, or the max / min of several (cells of polyhedra)
                        polys += [parse_polynomial(e["poly"]) for e in b.get("max") or b.get("min") or [b]]
    uniq = list(dict.fromkeys(polys))
    extra = _boundary_points(uniq, box, rng)
    rng.shuffle(extra)
    return random_points(box, N_POINTS, seed=rng.randint(0, 10**6), extra=extra[: N_POINTS // 3])


# ---------------------------------------------------------------------------- the tests
def test_problems_file_present():
    assert PROBLEMS_PATH.exists(), f"benchmark problems not found at {PROBLEMS_PATH}"
    assert PROBLEMS, "problems.json is empty"


@pytest.mark.slow  # the benchmark problems: up to about a minute each on 2 cores
@pytest.mark.parametrize("name", [p["name"] for p in PROBLEMS])
def test_problem(name, runs):
    p = next(q for q in PROBLEMS if q["name"] == name)
    out = runs.get(name)
    assert out["status"] != "budget", f"{name}: not solved within budget: {out['message']}"
    assert out["status"] != "killed", (f"{name}: still running {out['seconds']:.1f} s after the start with a "
                                       f"{TIME_BUDGET:.0f} s time_budget (killed)")
    assert out["status"] == "ok", f"{name}: engine error {out.get('type')}: {out.get('message')}"
    res = QeResult.from_dict(out["result"])
    assert res.free_variables == p["variables"]
    f = parse_formula(p["formula"])
    quantified = isinstance(f, Quantified)
    pts = _points(p, res, f)
    got = res.contains(pts)
    qf = parse_formula(res.formula) if res.formula is not None and res.formula_status == "exact" else None
    checked = 0
    disagreements = []
    for pt, g in zip(pts, got, strict=True):
        want = decide(f, pt) if quantified else evaluate_at(f, pt)
        if want is None:
            continue
        checked += 1
        if g != want:
            disagreements.append(("contains", {k: str(v) for k, v in pt.items()}, g, want))
        if qf is not None and evaluate_at(qf, pt) != want:
            disagreements.append(("formula", {k: str(v) for k, v in pt.items()}, not want, want))
    assert not disagreements, f"{name}: {len(disagreements)} disagreements, e.g. {disagreements[:5]}"
    assert checked >= 0.8 * len(pts), f"{name}: the oracle decided only {checked} of {len(pts)} points"
