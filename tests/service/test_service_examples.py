"""The responses shown in /docs are the service's real answers to the example requests.

service/example_responses.json is written by docs/make_examples.py; here every example request is
sent again and the answer must equal the stored one, timings (``stats``) and ``cached`` aside. When
an answer changes on purpose, regenerate the file: ``python docs/make_examples.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def _stable(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _stable(v) for k, v in d.items() if k not in ("stats", "cached")}
    if isinstance(d, list):
        return [_stable(x) for x in d]
    return d


def test_example_responses_are_real_output() -> None:
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import make_examples
    finally:
        sys.path.pop(0)
    stored = json.loads((ROOT / "service" / "example_responses.json").read_text())
    fresh = make_examples.responses()
    assert set(fresh) == set(stored)
    for name in stored:
        assert _stable(fresh[name]) == _stable(stored[name]), f"{name}: run python docs/make_examples.py"


def test_the_examples_in_the_schema_come_from_the_stored_responses() -> None:
    from service import examples as ex

    stored = json.loads((ROOT / "service" / "example_responses.json").read_text())
    assert ex.QE_RESPONSE["id"] == stored["qe"]["id"] == ex.CONTAINS_RESPONSE["id"]
    assert ex.QE_RESPONSE["cells"] == stored["qe"]["cells"][:1]
    assert ex.FEASIBLE_SET_RESPONSE["qe"]["formula"] == stored["feasible_set"]["qe"]["formula"]
    assert ex.CHECK_RESPONSE["satisfied"] is stored["check"]["satisfied"] is False
