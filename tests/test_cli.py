"""The ``flatcad`` command (service.cli) in-process, and the Python API it calls (models.api)."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from models import api
from service import cli
from service import examples as ex


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, Any, str]:
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, (json.loads(out) if out.strip() else None), err


def test_qe_prints_the_result(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = _run(capsys, "qe", "forall x: x^2 + b*x + c > 0", "--variables", "b,c")
    assert status == 0 and err == ""
    assert out["formula"] == "b^2 - 4*c < 0" and out["free_variables"] == ["b", "c"]
    assert out == api.qe("forall x: x^2 + b*x + c > 0", ["b", "c"]) | {"stats": out["stats"]}


def test_qe_parameters_and_options(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = _run(capsys, "qe", "exists x: x^2 + b*x + c = 0", "--parameters", "b", "--variables", "c",
                          "--no-formula", "--indent", "2")
    assert status == 0
    assert out["parameters"] == ["b"] and out["free_variables"] == ["b", "c"]
    assert out["formula"] is None


def test_every_engine_option_is_a_flag_of_qe(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
                                             ) -> None:
    # the flags are made from cad.options.QeOptions: each non-default value reaches the engine
    import dataclasses

    from cad.options import QeOptions

    seen: list[dict[str, Any]] = []
    real = api._options

    def spy(*args: Any) -> QeOptions:
        opts = real(*args)
        seen.append(dataclasses.asdict(opts))
        return opts

    monkeypatch.setattr(api, "_options", spy)
    flags = ["--time-budget", "600", "--cell-budget", "100000", "--full-dimensional-only", "--no-simplify",
             "--no-solution-formula", "--no-merge", "--no-monotone-split", "--no-equational-constraints",
             "--projection", "lazard", "--open-coverings", "--parameter-position", "first"]
    status, out, _ = _run(capsys, "qe", "x^2 + y^2 < 1", "--variables", "x,y", *flags)
    assert status == 0 and out["formula"] is None and "open_coverings" in out["stats"]
    wanted = {"time_budget": 600.0, "cell_budget": 100000, "full_dimensional_only": True, "simplify": False,
              "solution_formula": False, "merge": False, "monotone_split": False, "equational_constraints": False,
              "projection": "lazard", "open_coverings": True, "parameter_position": "first"}
    assert set(wanted) == {f.name for f in dataclasses.fields(QeOptions)}  # a new option needs a flag here
    assert seen == [wanted]
    defaults = dataclasses.asdict(QeOptions())
    for name in wanted:
        assert cli.parser().parse_args(["qe", "x > 0"]).__dict__[name] == defaults[name]


def test_errors_go_to_stderr_with_status_1(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = _run(capsys, "qe", "0 < 3*a1 <")
    assert status == 1 and out is None
    assert err.startswith("flatcad: error: formula_syntax: unexpected end of input at position 10")
    status, out, err = _run(capsys, "qe", "exists x: a*x^2 + b*x + c = 0", "--variables", "a,b,c",
                            "--cell-budget", "3")
    assert status == 1 and "budget_exceeded" in err


def test_budget_is_honoured(capsys: pytest.CaptureFixture[str]) -> None:
    # a problem of seconds, stopped at once
    status, _, err = _run(capsys, "qe", "exists x: a*x^2 + b*x + c = 0 and d*x + e > 0",
                          "--variables", "a,b,c,d,e", "--time-budget", "0.001", "--quiet")
    assert status == 1 and "budget_exceeded" in err and "time_budget" in err


def test_progress_goes_to_stderr(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cli, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(cli, "PROGRESS_EVERY", 0.0)
    status, out, err = _run(capsys, "qe", "exists x: a*x^2 + b*x + c = 0", "--variables", "a,b,c")
    assert status == 0 and out["formula"]
    lines = err.splitlines()
    assert lines and all(line.startswith("flatcad: ") for line in lines)
    assert any(line.startswith("flatcad: projection, level") for line in lines)
    status, _, err = _run(capsys, "qe", "exists x: a*x^2 + b*x + c = 0", "--variables", "a,b,c", "--quiet")
    assert status == 0 and err == ""


def test_progress_printer_throttles() -> None:
    stream = io.StringIO()
    p = cli.ProgressPrinter(stream, after=0.0, every=3600.0)
    for i in range(100):
        p({"phase": "lifting", "level": 1, "cells": i})
    assert stream.getvalue().count("\n") == 1
    quiet = io.StringIO()
    late = cli.ProgressPrinter(quiet, after=3600.0, every=0.0)
    late({"phase": "projection"})
    assert quiet.getvalue() == ""


def test_feasible_set_points_and_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    request = tmp_path / "vehicle.json"
    request.write_text(json.dumps(ex.TRAJECTORY_REQUEST))
    status, fs, _ = _run(capsys, "feasible-set", str(request))
    assert status == 0 and fs["exact"] is True
    assert fs["control_points"] == {"V": ["0", "V_1", "V_2", "1"]}
    assert len(fs["qe"]["cells"]) == 2
    result = tmp_path / "set.json"
    result.write_text(json.dumps(fs))
    status, pts, _ = _run(capsys, "points", str(result), "--count", "2", "--strategy", "center")
    assert status == 0 and len(pts["points"]) == 2
    for p in pts["points"]:
        assert api.contains(fs, [p["point"]]) == [True]
        body = tmp_path / "check.json"
        body.write_text(json.dumps({**ex.TRAJECTORY_REQUEST, "control_points": p["control_points"]}))
        status, report, _ = _run(capsys, "check", str(body))
        assert status == 0 and report["satisfied"] is True


def test_check_reads_stdin(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "stdin", io.StringIO(json.dumps(ex.CHECK_REQUEST)))
    status, report, _ = _run(capsys, "check", "-")
    assert status == 0 and report["satisfied"] is False
    assert report["constraints"][0]["first_violation"]["bound"] == "lower"


def test_unreadable_input_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit, match="cannot read"):
        cli.main(["check", str(tmp_path / "missing.json")])
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(SystemExit, match="not JSON"):
        cli.main(["check", str(bad)])


def test_model_errors_name_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    body = tmp_path / "boat.json"
    body.write_text(json.dumps({**ex.TRAJECTORY_REQUEST, "model": "boat"}))
    status, _, err = _run(capsys, "feasible-set", str(body))
    assert status == 1 and "unknown_model" in err and '"field": "model"' in err


def test_usage() -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main([])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        cli.main(["points", "x.json", "--strategy", "nearest"])
    assert exc.value.code == 2


def test_module_entry_point_runs() -> None:
    run = subprocess.run([sys.executable, "-m", "service.cli", "qe", "exists x: x^2 = 2"], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["truth"] is True


# ---------------------------------------------------------------------------- models.api
def test_api_matches_the_service_shapes() -> None:
    built = api.build(ex.TRAJECTORY_REQUEST)
    fs = api.feasible_set(ex.TRAJECTORY_REQUEST)
    for key in ("control_points", "signals", "system", "formula", "variables"):
        assert fs[key] == built[key]
    assert fs["qe"]["free_variables"] == ["V_1", "V_2"]
    # the service's own keys (budgets, method) are accepted and read
    fs2 = api.feasible_set({**ex.TRAJECTORY_REQUEST, "method": "cad", "options": {"time_budget": 60}})
    assert fs2["qe"]["cells"] == fs["qe"]["cells"] and fs2["method"] == "cad"
    json.dumps(fs, allow_nan=False)


def test_api_refuses_boxes() -> None:
    from cad.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="exact sets only"):
        api.feasible_set({**ex.TRAJECTORY_REQUEST, "method": "boxes"})


def test_api_points_of_a_qe_result() -> None:
    r = api.qe("x^2 + y^2 < 1", ["x", "y"])
    found = api.points(r, 3, "random", seed=1)
    assert found and all(api.contains(r, [p["point"]]) == [True] for p in found)
    assert all("control_points" not in p for p in found)


def test_api_progress_callback() -> None:
    seen: list[dict[str, Any]] = []
    api.qe("exists x: a*x^2 + b*x + c = 0", ["a", "b", "c"], progress=seen.append)
    assert "projection" in {r.get("phase") for r in seen}


def test_api_minimum_time() -> None:
    body = {"model": "double_integrator", "horizon": "T", "symbolic_parameters": ["T"],
            "flat_outputs": {"y": {"degree": 3, "initial": ["0", "0"], "final": ["1", "0"]}},
            "constraints": [{"signal": "u", "lower": "-1", "upper": "1"}]}
    fs = api.feasible_set(body, time_budget=120)
    assert fs["horizon"]["symbol"] == "T" and fs["horizon"]["feasible"] is True
    assert fs["horizon"]["infimum"] is not None and fs["horizon"]["approx"] > 0


def test_plot_writes_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    request = tmp_path / "vehicle.json"
    request.write_text(json.dumps(ex.TRAJECTORY_REQUEST))
    # a feasible-set request is solved, then drawn
    status, out, _ = _run(capsys, "plot", str(request), "-o", str(tmp_path / "set.svg"))
    assert status == 0 and out["format"] == "svg" and out["bytes"] > 5_000
    svg = (tmp_path / "set.svg").read_text()
    assert svg.startswith("<?xml") and "2 exact cells" in svg
    check = tmp_path / "check.json"
    check.write_text(json.dumps(ex.CHECK_REQUEST))
    status, out, _ = _run(capsys, "plot", str(check), "-o", str(tmp_path / "check.png"))
    assert status == 0 and (tmp_path / "check.png").read_bytes().startswith(b"\x89PNG")
    status, _, err = _run(capsys, "plot", str(check), "-o", str(tmp_path / "check.gif"))
    assert status == 1 and "unknown plot format" in err
