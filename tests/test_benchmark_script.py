"""The benchmark script's QEPCAD B input (benchmarks/run_benchmarks.py): both engines get one order."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("run_benchmarks", ROOT / "benchmarks" / "run_benchmarks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_qepcad_gets_the_quantified_order_flatcad_used_within_each_block():
    run = _script()
    text = "exists c: forall b, a: ((a = d and b = c) or (a = c and b = 1)) implies a^2 = b"
    as_written, _ = run.qepcad_input("p", text, ["d"])
    lines = as_written.splitlines()
    assert lines[1:3] == ["(d,c,b,a)", "1"] and lines[3].startswith("(E c)(A b)(A a)")
    used, _ = run.qepcad_input("p", text, ["d"], ["d", "c", "a", "b"])
    assert used.splitlines()[1] == "(d,c,a,b)" and used.splitlines()[3].startswith("(E c)(A a)(A b)")
    # a variable flatcad eliminated (absent from its order) keeps its place after the others of its block
    elim, _ = run.qepcad_input("p", "exists x2, x1: y = x1 + x2 and x1 > x2", ["y"], ["y", "x1"])
    assert elim.splitlines()[3].startswith("(E x1)(E x2)")
    nested, _ = run.qepcad_input("p", "exists x1: exists x2: y = x1 + x2", ["y"], ["y", "x2", "x1"])
    assert nested.splitlines()[3].startswith("(E x2)(E x1)")


def test_a_negation_reaches_qepcad_as_a_bracketed_formula():
    # "~[x >= 0] /\\ ..." made QEPCAD B stop with RPFACTREAD (qepcad_app_metitarski); its own tests write [~[A]]
    run = _script()
    text, _ = run.qepcad_input("p", "exists x: x^2 < 2 and not (0 <= x) and not (x = 1 or x > 3)", [])
    matrix = text.splitlines()[3]
    assert "[~[x >= 0]]" in matrix and "[~[x - 1 = 0 \\/ x - 3 > 0]]" in matrix, matrix
