"""Problems and helpers shared by the service tests."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx

from service.settings import Settings

ROOT = Path(__file__).resolve().parents[2]

PROBLEMS_PATH = ROOT / "benchmarks" / "problems.json"


def benchmark(name: str) -> dict[str, Any]:
    """A problem of the repository's copy of the benchmark set (a missing file or name is a failure)."""
    problems = json.loads(PROBLEMS_PATH.read_text())  # FileNotFoundError if the copy is missing: a failure
    for p in problems:
        if p["name"] == name:
            return p
    raise AssertionError(f"benchmark {name!r} missing from {PROBLEMS_PATH}")


def hard_problem() -> dict[str, Any]:
    """Formula and variables of a computation still running when a test acts on it: vehicle_deg5_project_2 of
    the repository's planner.json (neither flatcad nor QEPCAD B answers it within the benchmark's 120 s; its
    projection alone takes over a minute on the development machine). vehicle_chapter_3d, used before, now
    takes about a second, so a cancellation could race its end."""
    from models.builder import build_problem

    requests = json.loads((ROOT / "benchmarks" / "planner.json").read_text())
    request = next(p["request"] for p in requests if p["name"] == "vehicle_deg5_project_2")
    built = build_problem(request)
    assert not built.parameters  # the kept control points are all its free variables
    return {"formula": built.formula, "variables": list(request["keep"])}


QUADRATIC = benchmark("quadratic_forall")["formula"]  # forall x: x^2 + b*x + c > 0
# The reference chapter's vehicle problem (degree 3): about half a second of CAD.
VEHICLE_2D = benchmark("vehicle_chapter_deg3_2d")["formula"]

# Budget cap (and default budget) of the test applications: generous, so that a problem a test needs solved
# is solved on a slow or loaded machine; a test that exercises the budget asks for a small one explicitly.
TEST_TIME_BUDGET = 1800.0
# Worker start-up (importing the engine in a spawned process) on a loaded machine can take far longer than
# the service default allows.
TEST_WORKER_START_TIMEOUT = 600.0


def make_settings(tmp: Path, **overrides: Any) -> Settings:
    """Settings of a test application; the time budget cap is TEST_TIME_BUDGET unless overridden."""
    base: dict[str, Any] = {"cache_path": tmp / "cache.sqlite3", "workers": 2, "time_budget": TEST_TIME_BUDGET,
                            "worker_start_timeout": TEST_WORKER_START_TIMEOUT,
                            "max_request_bytes": 200_000, "max_formula_length": 5_000, "max_variables": 8,
                            "max_degree": 20}
    base.update(overrides)
    return Settings(**base)


def error_of(resp: Any) -> dict[str, Any]:
    body = resp.json()
    assert set(body) == {"error"}, body
    assert {"code", "message", "detail"} <= set(body["error"]), body
    assert "Traceback" not in resp.text
    return body["error"]


# hang guard only: start-up on a loaded machine may take far longer than on an idle one
SERVER_START_TIMEOUT = 600.0
PROTOCOL = "service.protocol:ProbeFirstProtocol"  # the README's uvicorn --http


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def uvicorn_server(tmp: Path, workers: int = 1) -> Iterator[str]:
    """The real server, the README's ``uvicorn service.app:app --http PROTOCOL`` in a subprocess on a free
    port of 127.0.0.1 with its cache at ``tmp/cache.sqlite3``; yields its base URL once /healthz answers."""
    port = _free_port()
    env = {**os.environ, "FLATCAD_CACHE_PATH": str(tmp / "cache.sqlite3"), "FLATCAD_WORKERS": str(workers),
           "FLATCAD_WORKER_START_TIMEOUT": str(SERVER_START_TIMEOUT),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    # the server's output goes to a file: a pipe nobody reads could fill up and block the server
    log = open(tmp / "uvicorn.log", "wb")  # closed in the finally below
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "service.app:app", "--http", PROTOCOL,
                             "--host", "127.0.0.1", "--port", str(port)],
                            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while True:
            try:
                if httpx.get(f"{base}/healthz", timeout=5).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                log.flush()
                out = (tmp / "uvicorn.log").read_text(errors="replace")
                raise AssertionError(f"uvicorn did not start (exit code {proc.poll()}):\n{out}")
            time.sleep(0.1)
        yield base
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
