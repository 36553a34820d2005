"""The real server: uvicorn in a subprocess on 127.0.0.1, configured through FLATCAD_* variables."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.service.helpers import uvicorn_server

# hang guard only: requests on a loaded machine may take far longer than on an idle one
TIMEOUT = httpx.Timeout(600.0)

pytestmark = pytest.mark.slow  # a real server in a subprocess


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    tmp = tmp_path_factory.mktemp("uvicorn")
    with uvicorn_server(tmp) as base:
        yield base, tmp / "cache.sqlite3"


def test_served_over_http(server: tuple[str, Path]) -> None:
    base, cache = server
    health = httpx.get(f"{base}/healthz", timeout=TIMEOUT).json()
    assert health["status"] == "ok" and health["store"]["path"] == cache.name  # the file name only
    r = httpx.post(f"{base}/v1/qe", json={"formula": "forall x: x^2 + b*x + c > 0", "variables": ["b", "c"]},
                   timeout=TIMEOUT)
    assert r.status_code == 200, r.text
    assert r.json()["formula"] == "b^2 - 4*c < 0"
    r = httpx.post(f"{base}/v1/qe/{r.json()['id']}/contains", json={"points": [{"b": 0, "c": 0.01}]},
                   timeout=TIMEOUT)
    assert r.json()["contains"] == [True]
    r = httpx.post(f"{base}/v1/qe", json={"formula": "x >"}, timeout=TIMEOUT)
    assert r.status_code == 422 and r.json()["error"]["code"] == "formula_syntax"
    assert cache.exists()
    docs = httpx.get(f"{base}/docs", timeout=TIMEOUT)
    assert docs.status_code == 200 and "swagger" in docs.text.lower()
    assert httpx.get(f"{base}/openapi.json", timeout=TIMEOUT).json()["info"]["title"] == "flatcad"
