"""The two-segment double integrator worked by hand, shared by the builder's and the service's tests.

Two degree-2 segments of 1 s, C^1, from rest at 0 to y(2) = 1. Segment 0 is (0, 0, a); C^0 and C^1 give
segment 1 (a, 2a, 1). Then u = y'' is 2a on segment 0 and 2(a - 4a + 1) = 2 - 6a on segment 1, so |u| <= 1
holds exactly when -1/2 <= a <= 1/2 and 1/6 <= a <= 1/2: the feasible set is 1/6 <= y_0_2 <= 1/2.
"""

from __future__ import annotations

from typing import Any

BY_HAND: dict[str, Any] = {
    "model": "double_integrator", "horizon": "2",
    "flat_outputs": {"y": {"segments": [{"duration": "1", "degree": 2}, {"duration": "1", "degree": 2}],
                           "continuity": 1, "initial": ["0", "0"], "final": ["1"]}},
    "constraints": [{"signal": "u", "lower": "-1", "upper": "1"}]}


def with_output(**changes: Any) -> dict[str, Any]:
    """BY_HAND with fields of its flat output changed (None removes one)."""
    spec = {**BY_HAND["flat_outputs"]["y"], **changes}
    return {**BY_HAND, "flat_outputs": {"y": {k: v for k, v in spec.items() if v is not None}}}
