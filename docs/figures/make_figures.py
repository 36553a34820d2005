"""Regenerate the README's figures from requests: ``python docs/figures/make_figures.py``.

Each figure is what the service's /plot endpoints (and ``flatcad plot``) draw for the request.
"""

from __future__ import annotations

import json
from pathlib import Path

from models import api, plot
from service import examples as ex

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def quadrotor_check_request() -> dict:
    """The chapter's quadrotor scenario 1 (x axis, acceleration bounds on the elevated polygon), at the
    Chebyshev point of its exact feasible set (the deepest point of the polytope), as a check request."""
    planner = {p["name"]: p for p in json.loads((ROOT / "benchmarks" / "planner.json").read_text())}
    request = planner["quadrotor_x_scenario"]["request"]
    point = api.points(api.feasible_set(request), count=1, strategy="chebyshev")[0]
    return {**request, "control_points": point["control_points"]}


def figures() -> dict[str, bytes]:
    """File name -> SVG bytes of every README figure."""
    problems = {p["name"]: p for p in json.loads((ROOT / "benchmarks" / "problems.json").read_text())}
    dh = problems["dabbene_henrion_2d"]
    return {
        # the chapter's quadrotor scenario 1: x(t) and its acceleration against -3.222 <= x'' <= 1.682
        "quadrotor-x.svg": plot.render(plot.trajectory_figure(quadrotor_check_request()), "svg"),
        # the reference chapter's vehicle: the feasible (V_1, V_2) of a degree-3 speed profile, 0 < u < 10
        "vehicle-set.svg": plot.render(plot.feasible_set_figure(api.feasible_set(ex.TRAJECTORY_REQUEST)), "svg"),
        # the chapter's simulated choice V = (0, 2, 2.3, 1.3, 1): u dips below 0
        "vehicle-check.svg": plot.render(plot.trajectory_figure(ex.CHECK_REQUEST), "svg"),
        # the Dabbene-Henrion set of the chapter's section on approximations
        "dabbene-henrion.svg": plot.render(plot.feasible_set_figure(api.qe(dh["formula"], dh["variables"])), "svg"),
    }


if __name__ == "__main__":
    for name, data in figures().items():
        (HERE / name).write_bytes(data)
        print(f"{name}: {len(data)} bytes")
