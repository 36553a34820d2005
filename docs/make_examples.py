"""Regenerate service/example_responses.json, the real responses shown in /docs: ``python docs/make_examples.py``.

Each request of service/examples.py goes through the app (a temporary cache, default settings);
``stats`` (timings) and ``cached`` are kept as they came, the test compares everything else.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "service" / "example_responses.json"


def responses() -> dict[str, Any]:
    """Name -> the service's response to the example request of that name."""
    sys.path.insert(0, str(ROOT))
    from fastapi.testclient import TestClient

    from service import examples as ex
    from service.app import create_app
    from service.settings import Settings

    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(cache_path=str(Path(tmp) / "cache.sqlite3"))
        with TestClient(create_app(settings)) as client:
            def post(path: str, body: dict[str, Any]) -> dict[str, Any]:
                r = client.post(path, json=body)
                assert r.status_code == 200, (path, r.status_code, r.text[:500])
                out: dict[str, Any] = r.json()
                return out

            qe = post("/v1/qe", ex.QE_REQUEST)
            return {
                "qe": qe,
                "contains": post(f"/v1/qe/{qe['id']}/contains", ex.CONTAINS_REQUEST),
                "feasible_set": post("/v1/trajectories/feasible-set", ex.TRAJECTORY_REQUEST),
                "check": post("/v1/trajectories/check", ex.CHECK_REQUEST),
                "approximate": post("/v1/approximate", ex.APPROXIMATE_REQUEST),
            }


if __name__ == "__main__":
    OUT.write_text(json.dumps(responses(), indent=1, sort_keys=True) + "\n")
    print(f"{OUT.relative_to(ROOT)}: {OUT.stat().st_size} bytes")
