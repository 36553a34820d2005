"""Benchmark of the exact CAD/QE engine (cad.qe) against QEPCAD B, on every problem set of the repository.

One run covers three sets:

* ``problems`` - benchmarks/problems.json: formulas with a variable order and a box;
* ``planner``  - benchmarks/planner.json: trajectory requests as planners send them, turned into a formula
  by ``models.builder.build_problem(request)``; flatcad gets ``variables = parameters + variables`` if the
  builder gives an order (else ``None``: flatcad's own order) and ``parameters = problem.parameters``;
* ``classic``  - benchmarks/classic.json: classic QE problems from the literature, each with its citation.

Every problem runs, on the same machine in one run, one after the other, through

* flatcad: ``cad.qe.qe(formula, variables, parameters)`` with flatcad's DEFAULT options (no budgets), in a
  subprocess that is killed once it has run ``--timeout`` seconds (the cap); the time is the engine's own
  wall time of the call, and the process's wall time (Python start-up and imports included) is shown too.
  ``--budget S`` passes ``time_budget=S`` instead of running with the defaults;
* QEPCAD B: the same formula with integer coefficients (every relation scaled to a primitive integer
  polynomial) in QEPCAD's input syntax, with the variable order flatcad used (free variables first, in
  flatcad's order; the quantified ones of each block in the order flatcad used, variables flatcad eliminated
  in prefix order), ``qepcad +N500000000``, ``finish`` at the first
  prompt; the time is the wall time of the process (its start-up included), killed after ``--timeout`` s.
  The problems it solves are timed again with ``+N20000000`` (the 500M-cell space alone costs it about
  2 s); the ratio uses the faster of the two.

Agreement: at ``--points`` rational points of the problem's box (corners, zeros, small-denominator
rationals, random rationals) and at the rational sample points of flatcad's cells, flatcad's exact
membership against QEPCAD's solution formula, parsed into the project's formula language and evaluated
exactly.  Planner requests have no box: it is taken from flatcad's cells (their bounds' and samples'
floating-point values), widened by a fifth on each side.
Sentences are compared by their truth value.

    python benchmarks/run_benchmarks.py [--set problems|planner|classic ...] [--only NAME ...]
        [--timeout S] [--budget S] [--points N] [--preprocessed] [--output PATH]

With ``--preprocessed`` QEPCAD B is given flatcad's preprocessed formula (prenex normal form with implied
relations removed, as ``cad.preprocess.simplify`` computes it) instead of the original one.

The Markdown table is printed and written to benchmarks/results.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cad.formula import (  # noqa: E402
    And,
    Const,
    Formula,
    Iff,
    Implies,
    Not,
    Or,
    Quantified,
    Rel,
    evaluate_at,
    free_variables,
    parse_formula,
)
from cad.poly import Poly  # noqa: E402
from cad.qe import QeResult  # noqa: E402

BENCH = ROOT / "benchmarks"
SETS = {"problems": BENCH / "problems.json", "planner": BENCH / "planner.json", "classic": BENCH / "classic.json"}
RESULTS = BENCH / "results.md"
QEPCAD_CELLS = "+N500000000"
# QEPCAD B spends about 2 s setting up a 500M-cell space even on trivial inputs; every problem it solves is
# also timed with this small space, closer to what it needs there
QEPCAD_SMALL = "+N20000000"
# the service's default (and maximum) cell budget: a flatcad run that builds more cells would answer
# budget_exceeded through the API
API_CELL_BUDGET = 200_000

_WORKER = r"""
import json, sys, time
from cad.qe import qe
from cad.errors import BudgetExceededError
p = json.loads(sys.argv[1])
opts = json.loads(sys.argv[2])
t = time.monotonic()
try:
    r = qe(p["formula"], variables=p["variables"], parameters=p["parameters"], options=opts or None)
    out = {"status": "ok", "result": r.to_dict()}
except BudgetExceededError as e:
    out = {"status": "budget", "message": str(e)}
except Exception as e:
    out = {"status": "error", "message": f"{type(e).__name__}: {e}"}
out["seconds"] = time.monotonic() - t
with open(sys.argv[3], "w") as fh:
    json.dump(out, fh)
"""


# ---------------------------------------------------------------------------- problem sets
def load_set(kind: str, path: Path) -> list[dict]:
    """The problems of one set as dicts with name, set, formula, variables, parameters, box, citation."""
    out = []
    for p in json.loads(path.read_text()):
        if kind == "planner":
            from models.builder import build_problem

            prob = build_problem(p["request"])
            variables = list(prob.parameters) + list(prob.variables) if prob.variables else None
            out.append({"name": p["name"], "set": kind, "formula": prob.formula, "variables": variables,
                        "parameters": list(prob.parameters), "box": None, "note": p.get("note", "")})
        else:
            out.append({"name": p["name"], "set": kind, "formula": p["formula"], "variables": list(p["variables"]),
                        "parameters": list(p.get("parameters", [])), "box": p.get("box"),
                        "citation": p.get("citation", ""), "note": p.get("note", "")})
    return out


def flatcad_order(formula: str, variables: list[str] | None, parameters: list[str]) -> tuple[list[str], int]:
    """The variable order flatcad uses (as ``cad.qe`` chooses it) and the number of free variables."""
    from cad.preprocess import prenex, to_nnf
    from cad.qe import brown_order

    f = parse_formula(formula)
    blocks, matrix = prenex(to_nnf(f))
    bound = [v for _, vs in blocks for v in vs]
    params = list(parameters or [])
    if variables is not None:
        rest = [v for v in variables if v not in params]
    else:
        rest = brown_order(matrix, sorted(free_variables(f) - set(params)))
    free = params + rest
    return free + bound, len(free)


# ---------------------------------------------------------------------------- flatcad
def run_flatcad(problem: dict, cap: float, budget: float | None) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    opts = {} if budget is None else {"time_budget": budget}
    job = {k: problem[k] for k in ("formula", "variables", "parameters")}
    with tempfile.TemporaryDirectory(prefix="flatcad_bench_") as tmp:
        out = Path(tmp) / "out.json"
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-c", _WORKER, json.dumps(job), json.dumps(opts), str(out)],
                                cwd=str(ROOT), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            _, err = proc.communicate(timeout=cap)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            return {"status": "timeout", "message": f"killed after {time.monotonic() - t0:.0f} s",
                    "seconds": None, "process_seconds": time.monotonic() - t0}
        wall = time.monotonic() - t0
        if not out.exists():
            tail = err.decode(errors="replace").strip().splitlines()[-1:]
            return {"status": "error", "message": tail[0] if tail else f"exit code {proc.returncode}",
                    "seconds": None, "process_seconds": wall}
        res = json.loads(out.read_text())
        res["process_seconds"] = wall
        return res


# ---------------------------------------------------------------------------- QEPCAD B input
def _int_poly(p: Poly) -> Poly:
    """p scaled by the lcm of its denominators (and the gcd of the numerators): integer coefficients."""
    return p.primitive_integer()[1] if not p.is_zero() else p


def qepcad_poly(p: Poly) -> str:
    """Integer polynomial in QEPCAD syntax: multiplication by juxtaposition, powers with ^."""
    if p.is_zero():
        return "0"
    parts = []
    for i, m in enumerate(p.sorted_monomials()):
        c = p.terms[m]
        assert c.denominator == 1, p
        n = int(c)
        mono = " ".join(v if e == 1 else f"{v}^{e}" for v, e in m)
        a = abs(n)
        body = (str(a) if not mono else mono if a == 1 else f"{a} {mono}")
        if i == 0:
            parts.append(("-" if n < 0 else "") + body)
        else:
            parts.append(("- " if n < 0 else "+ ") + body)
    return " ".join(parts)


_OPS = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "=": "=", "!=": "/="}


def qepcad_formula(f: Formula) -> str:
    if isinstance(f, Rel):
        return f"{qepcad_poly(_int_poly(f.poly))} {_OPS[f.op]} 0"
    if isinstance(f, Const):
        return "TRUE" if f.value else "FALSE"
    if isinstance(f, Not):
        # QEPCAD B reads a negation only as a bracketed formula of its own, [~[A]] (RPFACTREAD otherwise)
        inner = qepcad_formula(f.arg)
        return f"[~{inner if inner.startswith('[') else f'[{inner}]'}]"
    if isinstance(f, And):
        return "[" + " /\\ ".join(qepcad_formula(a) for a in f.args) + "]"
    if isinstance(f, Or):
        return "[" + " \\/ ".join(qepcad_formula(a) for a in f.args) + "]"
    if isinstance(f, Implies):
        return f"[{qepcad_formula(f.lhs)} ==> {qepcad_formula(f.rhs)}]"
    if isinstance(f, Iff):
        return f"[{qepcad_formula(f.lhs)} <==> {qepcad_formula(f.rhs)}]"
    raise ValueError("quantifiers are only allowed in front (prenex form)")


def qepcad_names(names: list[str]) -> dict[str, str]:
    """QEPCAD-safe variable names (a letter, then letters and digits) for the project's names."""
    out: dict[str, str] = {}
    taken = set(names)
    for v in names:
        if re.fullmatch(r"[A-Za-z][A-Za-z0-9]*", v):
            out[v] = v
            continue
        base = re.sub(r"[^A-Za-z0-9]", "", v)
        if not base or not base[0].isalpha():
            base = "v" + base
        cand, k = base, 0
        while cand in taken:
            k += 1
            cand = f"{base}q{k}"
        taken.add(cand)
        out[v] = cand
    return out


def _rename(text: str, mapping: dict[str, str]) -> str:
    if all(k == v for k, v in mapping.items()):
        return text
    pat = re.compile(r"\b(" + "|".join(re.escape(k) for k in sorted(mapping, key=len, reverse=True)) + r")\b")
    return pat.sub(lambda m: mapping[m.group(1)], text)


def qepcad_input(name: str, formula: str, free: list[str], used: list[str] | None = None
                 ) -> tuple[str, dict[str, str]]:
    """QEPCAD B input for ``formula`` with the free variables in the order ``free``, the quantified
    variables of each block in the order of ``used`` (flatcad's order; variables it eliminated, and all of
    them without ``used``, in prefix order), and the renaming of variables it uses."""
    f = parse_formula(formula)
    blocks: list[tuple[str, str]] = []
    rank = {v: i for i, v in enumerate(used or [])}
    while isinstance(f, Quantified):
        q = "A" if f.kind == "forall" else "E"
        here = list(f.variables)
        while isinstance(f.body, Quantified) and f.body.kind == f.kind:  # one block, however it is written
            f = f.body
            here += list(f.variables)
        ordered = sorted(here, key=lambda v: (v not in rank, rank.get(v, 0), here.index(v)))
        blocks += [(q, v) for v in ordered]
        f = f.body
    names = list(free) + [v for _, v in blocks]
    ren = qepcad_names(names)
    prefix = "".join(f"({q} {ren[v]})" for q, v in blocks)
    matrix = _rename(qepcad_formula(f), ren)
    if not matrix.startswith("["):
        matrix = f"[{matrix}]"
    return (f"[{name}]\n({','.join(ren[v] for v in names)})\n{len(free)}\n{prefix}{matrix}.\nfinish\n"), ren


# ---------------------------------------------------------------------------- QEPCAD B output
def parse_qepcad_formula(text: str) -> Formula:
    """QEPCAD's solution formula in the project's formula language."""
    s = text.replace("/\\", " and ").replace("\\/", " or ").replace("/=", " != ")
    s = s.replace("<==>", " iff ").replace("==>", " implies ").replace("~", " not ")
    s = s.replace("[", "(").replace("]", ")").replace("{", "(").replace("}", ")")
    s = re.sub(r"\bTRUE\b", "true", s)
    s = re.sub(r"\bFALSE\b", "false", s)
    tokens = re.findall(r"\d+|[A-Za-z_][A-Za-z0-9_]*|!=|<=|>=|[-+*/^()<>=]", s)
    out: list[str] = []
    operand_end = re.compile(r"^(\d+|[A-Za-z_][A-Za-z0-9_]*|\))$")
    operand_start = re.compile(r"^(\d+|[A-Za-z_][A-Za-z0-9_]*|\()$")
    words = {"and", "or", "not", "implies", "iff", "true", "false"}
    for t in tokens:
        if out and operand_end.match(out[-1]) and operand_start.match(t) and out[-1] not in words \
                and t not in words and not (out[-1] == ")" and t == "("):
            if not (out[-2:-1] == ["^"] and out[-1].isdigit() and t == "("):
                out.append("*")
        out.append(t)
    return parse_formula(" ".join(out))


def run_qepcad(name: str, formula: str, free: list[str], timeout: float, cells: str = QEPCAD_CELLS,
               used: list[str] | None = None) -> dict:
    exe = shutil.which("qepcad")
    if exe is None:
        return {"status": "not installed", "seconds": None}
    env = dict(os.environ)
    if not env.get("qe"):
        env["qe"] = "/usr/lib/qepcad"
    inp, ren = qepcad_input(name, formula, free, used)
    back = {v: k for k, v in ren.items()}
    t0 = time.monotonic()
    try:
        proc = subprocess.run([exe, cells], input=inp, capture_output=True, text=True, env=env,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "message": f"no answer after {timeout:.0f} s", "seconds": None}
    secs = time.monotonic() - t0
    out = proc.stdout + proc.stderr
    m = re.search(r"An equivalent quantifier-free formula:\s*\n(.*?)\n\s*\n", out, re.S)
    if m:
        text = _rename(" ".join(m.group(1).split()), back)
        if "_root_" in text:
            return {"status": "ok", "formula": None, "text": text, "seconds": secs,
                    "message": "answer uses _root_ (extended language), not compared"}
        try:
            formula_q = parse_qepcad_formula(text)
        except Exception as err:  # noqa: BLE001 - reported in the table
            return {"status": "ok", "formula": None, "text": text, "seconds": secs,
                    "message": f"answer not parsed ({err}), not compared"}
        return {"status": "ok", "formula": formula_q, "text": text, "seconds": secs}
    reason = None
    for pat in (r"Reason for the failure:\s*(.*)", r"(Too few cells reclaimed[^\n]*)", r"(Prime list exhausted)",
                r"(Prime list exausted)", r"(Error[^\n]*)", r"(Failure[^\n]*)"):
        r = re.search(pat, out)
        if r:
            reason = r.group(1).strip()
            break
    if reason is None:
        tail = [ln for ln in out.strip().splitlines() if ln.strip()][-1:]
        reason = tail[0] if tail else f"exit code {proc.returncode}"
    return {"status": "failed", "message": reason, "seconds": secs}


# ---------------------------------------------------------------------------- comparison
def box_points(box: dict, names: list[str], n: int, seed: int = 0) -> list[dict[str, Fraction]]:
    rng = random.Random(seed)
    box = {v: (Fraction(str(a)), Fraction(str(b))) for v, (a, b) in box.items()}
    pts: list[dict[str, Fraction]] = [{}]
    for v in names:
        pts = [dict(p, **{v: x}) for p in pts for x in box[v]]
    pts = pts[:8]
    while len(pts) < n:
        p = {}
        for v in names:
            lo, hi = box[v]
            u = rng.random()
            if u < 0.1 and lo <= 0 <= hi:
                p[v] = Fraction(0)
            elif u < 0.4:
                d = rng.choice((1, 2, 3, 4, 8))
                p[v] = Fraction(rng.randint(int(lo * d // 1), int(hi * d // 1)), d)
                p[v] = min(max(p[v], lo), hi)
            else:
                d = rng.choice((97, 1000, 65536))
                p[v] = lo + (hi - lo) * Fraction(rng.randint(0, d), d)
        pts.append(p)
    return pts


def box_from_cells(res: QeResult) -> dict[str, tuple[str, str]]:
    """A box around flatcad's cells: the range of their bounds' and samples' float values, widened by a fifth
    on each side (at least 1/2)."""
    vals: dict[str, list[float]] = {v: [] for v in res.free_variables}
    for c in res.cells:
        for cond in c.get("conditions", []):
            for side in ("lower", "upper"):
                b = cond.get(side)
                if b is not None and b.get("approx") is not None:
                    vals[cond["var"]].append(float(b["approx"]))
        for s in c.get("sample", []):
            if s.get("approx") is not None:
                vals[s["var"]].append(float(s["approx"]))
    box = {}
    for v, xs in vals.items():
        lo, hi = (min(xs), max(xs)) if xs else (-5.0, 5.0)
        w = max((hi - lo) / 5, 0.5)
        box[v] = (f"{lo - w:.3f}", f"{hi + w:.3f}")
    return box


def cell_samples(res: QeResult) -> list[dict[str, Fraction]]:
    """The rational sample points of flatcad's cells (they also test lower-dimensional cells, which random
    points miss)."""
    pts = []
    for c in res.cells:
        try:
            pt = {s["var"]: Fraction(s["exact"]) for s in c.get("sample", [])}
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            continue
        if set(pt) == set(res.free_variables):
            pts.append(pt)
    return pts


def agreement(p: dict, res: QeResult, q_formula: Formula, npoints: int) -> tuple[str, bool]:
    """``(text, agrees)``: flatcad's exact membership against QEPCAD's formula."""
    names = list(res.free_variables)
    if not names:
        t_mine = bool(res.truth) if res.truth is not None else bool(res.cells)
        t_theirs = evaluate_at(q_formula, {})
        return (f"same truth ({'true' if t_mine else 'false'})" if t_mine == t_theirs else
                f"DISAGREE: flatcad {t_mine}, QEPCAD {t_theirs}"), t_mine == t_theirs
    box = p["box"] if p.get("box") else box_from_cells(res)
    pts = box_points(box, names, npoints, seed=len(p["name"])) + cell_samples(res)
    mine = res.contains(pts)
    theirs = [evaluate_at(q_formula, pt) for pt in pts]
    same = sum(1 for a, b in zip(mine, theirs, strict=True) if a == b)
    text = f"{same}/{len(pts)}"
    if same != len(pts):
        bad = next(pt for pt, a, b in zip(pts, mine, theirs, strict=True) if a != b)
        text = "DISAGREE " + text + f" (e.g. {{{', '.join(f'{k}: {v}' for k, v in bad.items())}}})"
    return text, same == len(pts)


def machine() -> list[str]:
    import flint

    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    ncpu = os.cpu_count()
    qv = "not installed"
    if shutil.which("qepcad"):
        try:
            qv = subprocess.run(["qepcad", "-v"], input="", capture_output=True, text=True, timeout=10).stdout.strip()
        except (subprocess.TimeoutExpired, OSError):
            qv = "unknown"
    uname = " ".join(platform.uname())
    try:
        uname = subprocess.run(["uname", "-a"], capture_output=True, text=True, timeout=5).stdout.strip()
    except OSError:
        pass
    return [f"- machine: `{uname}`", f"- CPU: {cpu} ({ncpu} logical CPUs); load average at start: {_load()}",
            f"- Python {platform.python_version()}, python-flint {flint.__version__}", f"- QEPCAD: {qv}"]


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def revision() -> str:
    """The commit the run measured, and whether the working tree differs from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                            capture_output=True, text=True, timeout=10).stdout.splitlines()
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    if not st:
        return f"`{head}` (clean working tree)"
    tops: dict[str, int] = {}
    for ln in st:
        top = ln[3:].split("/", 1)[0] if "/" in ln[3:] else "top level"
        tops[top] = tops.get(top, 0) + 1
    where = ", ".join(f"{k} {v}" for k, v in sorted(tops.items()))
    return f"`{head}` with uncommitted changes in {len(st)} tracked files ({where}); the run measured the working tree"


def fmt_s(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def preprocessed(formula: str) -> str:
    """``formula`` replaced by flatcad's preprocessed, equivalent formula."""
    from cad.formula import to_text
    from cad.preprocess import prenex, simplify, to_nnf

    blocks, matrix = prenex(to_nnf(parse_formula(formula)))
    text = to_text(simplify(matrix, set()))
    for kind, names in reversed(blocks):
        text = f"{kind} {', '.join(names)}: {text}"
    return text


# ---------------------------------------------------------------------------- one problem
def run_one(p: dict, args: argparse.Namespace) -> dict:
    row: dict = {"set": p["set"], "name": p["name"]}
    print(f"... [{p['set']}] {p['name']}: flatcad", file=sys.stderr, flush=True)
    fc = run_flatcad(p, args.timeout, args.budget)
    row["fc"] = fc
    res = QeResult.from_dict(fc["result"]) if fc["status"] == "ok" else None
    order, nfree = flatcad_order(p["formula"], p["variables"], p["parameters"])
    if res is not None:
        used = list(res.stats.get("variable_order", order))
        if used != order:
            row["order_note"] = f"flatcad reported order {used}, predicted {order}"
        order, nfree = used, len(res.free_variables)
    row["order"] = order
    row["nfree"] = nfree
    row["res"] = res
    print(f"... [{p['set']}] {p['name']}: QEPCAD B", file=sys.stderr, flush=True)
    q_formula = preprocessed(p["formula"]) if args.preprocessed else p["formula"]
    try:
        qp = run_qepcad(p["name"], q_formula, order[:nfree], args.timeout, used=order)
    except ValueError as err:
        qp = {"status": "failed", "message": f"no QEPCAD input: {err}", "seconds": None}
    qs = run_qepcad(p["name"], q_formula, order[:nfree], args.timeout, QEPCAD_SMALL, used=order) \
        if qp["status"] == "ok" \
        else None
    row["qp"], row["qs"] = qp, qs
    q_times = [q["seconds"] for q in (qp, qs) if q is not None and q["status"] == "ok"]
    # flatcad may put a quantifier block in another order than the formula's (Brown's heuristic): QEPCAD B
    # is then also run with the formula's own order, and the faster of all its runs is its time
    row["q_written"] = None
    try:
        differs = qepcad_input(p["name"], q_formula, order[:nfree], order)[0] != \
            qepcad_input(p["name"], q_formula, order[:nfree])[0]
    except ValueError:
        differs = False
    if differs:
        wp = run_qepcad(p["name"], q_formula, order[:nfree], args.timeout)
        ws = run_qepcad(p["name"], q_formula, order[:nfree], args.timeout, QEPCAD_SMALL) \
            if wp["status"] == "ok" else None
        w_times = [q["seconds"] for q in (wp, ws) if q is not None and q["status"] == "ok"]
        row["q_written"] = min(w_times) if w_times else wp["status"]
        if qp["status"] != "ok" and wp["status"] == "ok":
            row["qp"], row["qs"], qp = wp, ws, wp  # the written order is the one that answers
        q_times += w_times
    row["q_best"] = min(q_times) if q_times else None
    row["agree"], row["agrees"] = "n/a", None
    if res is not None and qp["status"] == "ok":
        if qp.get("formula") is None:
            row["agree"] = qp.get("message", "not compared")
        else:
            row["agree"], row["agrees"] = agreement(p, res, qp["formula"], args.points)
    row["ratio"] = (fc["seconds"] / row["q_best"]) if res is not None and row["q_best"] else None
    return row


def row_cells(r: dict) -> list[str]:
    fc, res, qp, qs = r["fc"], r["res"], r["qp"], r["qs"]
    nbound = len(r["order"]) - r["nfree"]
    if res is not None:
        fc_status = "ok"
        out_cells = str(len(res.cells)) if res.truth is None else f"({str(res.truth).lower()})"
        built = res.stats.get("cells_built")
        built_s = "-" if built is None else (f"{built}†" if built > API_CELL_BUDGET else str(built))
        cells = f"{out_cells} / {built_s}"
        method = res.stats.get("method") or "cad"
    else:
        fc_status = fc["status"] if fc["status"] != "error" else f"error: {fc.get('message', '')}"
        if fc["status"] == "budget":
            fc_status = f"budget: {fc.get('message', '')}"
        cells, method = "-", "-"
    if qp["status"] == "ok":
        q_status = "ok"
    else:
        q_status = f"{qp['status']}: {qp.get('message', '')}".strip().rstrip(":")
    small = "-"
    if qs is not None:
        small = fmt_s(qs["seconds"]) if qs["status"] == "ok" else qs["status"]
    ratio = "-" if r["ratio"] is None else f"{r['ratio']:.3g}"
    if isinstance(r.get("q_written"), float) and r["q_best"] == r["q_written"] and ratio != "-":
        ratio += "‡"
    return [r["set"], r["name"], f"{r['nfree']}/{nbound}", fc_status, fmt_s(fc.get("seconds")),
            fmt_s(fc.get("process_seconds")), cells, method, q_status, fmt_s(qp.get("seconds")), small, ratio,
            r["agree"]]


HEADER = ["set", "problem", "free/bound", "flatcad", "flatcad time (s)", "flatcad process (s)",
          "cells out / built", "method", "QEPCAD B", f"QEPCAD {QEPCAD_CELLS} (s)", f"QEPCAD {QEPCAD_SMALL} (s)",
          "flatcad / best QEPCAD", "agreement"]


def summary(rows: list[dict]) -> list[str]:
    lines = []
    for s in [None] + sorted({r["set"] for r in rows}, key=list(SETS).index):
        rs = [r for r in rows if s is None or r["set"] == s]
        fc_ok = [r for r in rs if r["res"] is not None]
        q_ok = [r for r in rs if r["qp"]["status"] == "ok"]
        both = [r for r in rs if r["ratio"] is not None]
        faster = [r for r in both if r["ratio"] < 1]
        med = f"{statistics.median(r['ratio'] for r in both):.3g}" if both else "-"
        only_fc = [r["name"] for r in fc_ok if r["qp"]["status"] != "ok"]
        only_q = [r["name"] for r in q_ok if r["res"] is None]
        bad = [r["name"] for r in rs if r["agrees"] is False]
        label = "all sets" if s is None else f"`{s}`"
        lines.append(
            f"- {label}: {len(rs)} problems; flatcad solves {len(fc_ok)}, QEPCAD B {len(q_ok)}; both {len(both)}, "
            f"flatcad faster on {len(faster)} of them, median flatcad/QEPCAD {med}; only flatcad: "
            f"{', '.join(only_fc) or 'none'}; only QEPCAD B: {', '.join(only_q) or 'none'}; "
            f"disagreements: {', '.join(bad) or 'none'}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", action="append", choices=list(SETS), help="run only this set (repeatable)")
    ap.add_argument("--only", action="append", help="run only this problem (repeatable)")
    ap.add_argument("--timeout", type=float, default=120.0,
                    help="wall-clock cap per problem and per system, in seconds (default 120)")
    ap.add_argument("--budget", type=float, default=None,
                    help="pass time_budget S to flatcad (default: none, flatcad's default options)")
    ap.add_argument("--points", type=int, default=200, help="random points for the agreement check")
    ap.add_argument("--output", type=Path, default=RESULTS)
    ap.add_argument("--preprocessed", action="store_true",
                    help="give QEPCAD B flatcad's preprocessed formula (implied relations removed)")
    args = ap.parse_args(argv)
    problems: list[dict] = []
    for kind in args.set or list(SETS):
        path = SETS[kind]
        if not path.exists():
            print(f"problems file not found: {path}", file=sys.stderr)
            return 2
        problems += load_set(kind, path)
    if args.only:
        unknown = set(args.only) - {p["name"] for p in problems}
        if unknown:
            print(f"unknown problems {sorted(unknown)}", file=sys.stderr)
            return 2
        problems = [p for p in problems if p["name"] in args.only]
    started = datetime.datetime.now(datetime.UTC)
    header = machine()
    rev = revision()
    print("\n".join(header), flush=True)
    rows = []
    for p in problems:
        r = run_one(p, args)
        rows.append(r)
        print(" | ".join(row_cells(r)), file=sys.stderr, flush=True)
        if r.get("order_note"):
            print(f"    note: {r['order_note']}", file=sys.stderr, flush=True)
    finished = datetime.datetime.now(datetime.UTC)
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row_cells(r)) + " |" for r in rows]
    table = "\n".join(lines)
    flat = ("flatcad's default options (no time or cell budget)" if args.budget is None
            else f"time_budget {args.budget:g} s")
    info = [f"- run: {started:%Y-%m-%d %H:%M} to {finished:%H:%M} UTC; load average at the end: {_load()}",
            f"- code: {rev}",
            f"- caps: every problem is capped at {args.timeout:g} s of wall-clock time per system (flatcad: "
            f"{flat}, its subprocess killed at the cap; QEPCAD B killed at the cap)"]
    notes = [
        "Columns: `free/bound` is the number of free (parameters included) and quantified variables as flatcad "
        "kept them (after its Gauss elimination of quantified variables). "
        "`flatcad time` is the engine's wall time of the `qe` call; `flatcad process` the wall time of the "
        "whole subprocess (Python start-up and imports, about 1 s, included); `timeout` means killed at the cap. "
        "`cells out / built`: output cells (or the constant truth value) / cells built during lifting "
        f"(`-` for the polyhedral route, which builds none; † marks more than {API_CELL_BUDGET:,} cells, the "
        "service's default cell budget, so that request would answer `budget_exceeded` through the API). "
        "`method`: `res.stats['method']` (`polyhedral` is the exact polyhedral route), `cad` when unset. "
        f"QEPCAD B: `qepcad {QEPCAD_CELLS}`, `finish` at the first prompt (wall time of the process, start-up "
        f"included), and the problems it solves again with `{QEPCAD_SMALL}`; it gets the same formula, with "
        "integer coefficients, and the variable order flatcad used; where flatcad put a quantifier block in "
        "another order than the formula's, QEPCAD B also runs with the formula's own order (both cell spaces), "
        "and ‡ marks a ratio whose best QEPCAD time came from that order. `flatcad / best QEPCAD`: flatcad's "
        "engine time over the fastest QEPCAD time (below 1: flatcad faster). Agreement: flatcad's exact membership "
        f"against QEPCAD's solution formula evaluated exactly, at {args.points} rational points of each box "
        "(corners, zeros, small-denominator and random rationals; planner requests: a box around flatcad's "
        "cells) and at the rational sample points of flatcad's cells, or the truth value of a sentence."
        + (" QEPCAD B was given flatcad's preprocessed formulas (--preprocessed)." if args.preprocessed else ""),
    ]
    text = ("# CAD benchmark: flatcad vs QEPCAD B\n\n" + "\n".join(header + info) + "\n\n" + table + "\n\n" +
            "\n".join(summary(rows)) + "\n\n" + "\n".join(notes) + "\n")
    print()
    print(table)
    print("\n".join(summary(rows)))
    args.output.write_text(text)
    print(f"\nwritten to {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
