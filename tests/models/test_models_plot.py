"""Figures (models.plot): what is drawn comes from the exact answer, and the files are real SVG and PNG."""

from __future__ import annotations

import json
import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from cad.errors import InvalidInputError
from models import api, plot
from service import examples as ex

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = {p["name"]: p for p in json.loads((ROOT / "benchmarks" / "problems.json").read_text())}


def _svg_ok(data: bytes, min_size: int = 5_000) -> str:
    text = data.decode("utf-8")
    assert text.startswith("<?xml") and "<svg" in text and text.rstrip().endswith("</svg>")
    assert len(data) > min_size
    assert "<path" in text
    return text


def _filled_points(fig) -> np.ndarray:  # type: ignore[no-untyped-def]
    ax = fig.axes[0]
    verts = [p.vertices for coll in ax.collections if isinstance(coll, PolyCollection) for p in coll.get_paths()]
    return np.concatenate(verts)


def test_the_filled_region_is_the_exact_set() -> None:
    """Points of the filled polygons (away from their edges) are members, exactly; and the set's samples are in."""
    r = api.qe("x^2 + y^2 < 1 and y > x^3", ["x", "y"])
    fig = plot.feasible_set_figure(r, resolution=60)
    ax = fig.axes[0]
    polys = [p for coll in ax.collections if isinstance(coll, PolyCollection) for p in coll.get_paths()]
    assert polys
    rng = np.random.default_rng(0)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    pts = np.column_stack([rng.uniform(x0, x1, 1200), rng.uniform(y0, y1, 1200)])
    inside_fill = np.zeros(len(pts), dtype=bool)
    for p in polys:
        inside_fill |= p.contains_points(pts, radius=-1e-9)
    exact = api.contains(r, [{"x": Fraction(float(a)), "y": Fraction(float(b))} for a, b in pts])
    # the traced polygons are piecewise linear: they may differ from the set only next to its boundary
    near = np.abs(pts[:, 0] ** 2 + pts[:, 1] ** 2 - 1) < 0.02
    near |= np.abs(pts[:, 1] - pts[:, 0] ** 3) < 0.02
    disagree = (inside_fill != np.array(exact)) & ~near
    assert not disagree.any(), pts[disagree][:5]
    assert inside_fill.sum() > 150


def test_vehicle_figure_svg_and_png() -> None:
    fs = api.feasible_set(ex.TRAJECTORY_REQUEST)
    fig = plot.feasible_set_figure(fs)
    svg = _svg_ok(plot.render(fig, "svg"))
    assert "V_1" in svg and "V_2" in svg and "2 exact cells" in svg
    png = plot.render(fig, "png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert plot.render(fig, "svg") == svg.encode()  # reproducible files
    # the window covers the set: its breakpoints 0 and 2 in V_1, its top 4/3 in V_2
    (x0, x1), (y0, y1) = fig.axes[0].get_xlim(), fig.axes[0].get_ylim()
    assert x0 < 0 and x1 > 2 and y0 < -0.11 and y1 > 4 / 3


def test_dabbene_henrion_figure_shows_the_whole_set() -> None:
    p = PROBLEMS["dabbene_henrion_2d"]
    r = api.qe(p["formula"], p["variables"])
    fig = plot.feasible_set_figure(r)
    (x0, x1), (y0, y1) = fig.axes[0].get_xlim(), fig.axes[0].get_ylim()
    assert x0 < -5 / 8 and x1 > 1 / 2 and y0 < -1 / 2 and y1 >= 1.0
    _svg_ok(plot.render(fig, "svg"))


def test_window_and_lower_dimensional_cells() -> None:
    r = api.qe("x^2 + y^2 <= 1 and y >= x^3 or x = 1/2 or (x = -2 and y = 0)", ["x", "y"])
    fig = plot.feasible_set_figure(r, window={"xmin": -3, "xmax": 2, "ymin": -2, "ymax": 2})
    assert fig.axes[0].get_xlim() == (-3, 2) and fig.axes[0].get_ylim() == (-2, 2)
    svg = _svg_ok(plot.render(fig, "svg"))
    assert "lower-dimensional cells" in svg
    with pytest.raises(InvalidInputError, match="lo < hi"):
        plot.feasible_set_figure(r, window={"xmin": 1, "xmax": 0})


def test_slice_of_a_three_dimensional_set() -> None:
    r = api.qe("x^2 + y^2 + z^2 < 1 and z > x*y", ["x", "y", "z"])
    with pytest.raises(InvalidInputError, match="give 'at'"):
        plot.feasible_set_figure(r)
    fig = plot.feasible_set_figure(r, at="1/2")
    assert fig.axes[0].get_xlabel() == "y" and fig.axes[0].get_ylabel() == "z"
    pts = _filled_points(fig)
    # the slice x = 1/2 is the half disc y^2 + z^2 < 3/4, z > y/2
    assert np.all(pts[:, 0] ** 2 + pts[:, 1] ** 2 <= 0.75 + 1e-6)
    assert np.all(pts[:, 1] >= pts[:, 0] / 2 - 1e-6)
    with pytest.raises(InvalidInputError, match="three variables"):
        plot.feasible_set_figure(api.qe("x^2 + y^2 < 1", ["x", "y"]), at="0")


def test_not_two_dimensional() -> None:
    with pytest.raises(InvalidInputError, match="two free variables"):
        plot.feasible_set_figure(api.qe("x^2 < 1", ["x"]))
    with pytest.raises(InvalidInputError, match="unknown plot format"):
        plot.render(plot.feasible_set_figure(api.qe("x^2 + y^2 < 1", ["x", "y"])), "jpg")


def test_boxes_figure() -> None:
    from cad.boxes import BoxLimits, approximate
    from models.values import json_ready

    out = json_ready(approximate("x^2 + y^2 < 1", {"x": (Fraction(-1), Fraction(1)), "y": (Fraction(-1), Fraction(1))},
                                 limits=BoxLimits(max_depth=6)))
    fig = plot.boxes_figure(out)
    svg = _svg_ok(plot.render(fig, "svg"))
    cut = sum(1 for c in out["cuts"] if c["inner"])
    assert cut and f"inner ({len(out['inner'])} boxes, {cut} cut parts)" in svg
    assert f"undecided ({len(out['undecided'])} boxes)" in svg and "with the cuts, inner / outer: 0.9" in svg
    # a rectangle per box and a polygon per inner part of a cut box, which lies inside its box
    assert len(fig.axes[0].patches) == len(out["inner"]) + len(out["undecided"]) + cut
    polygons = [p for p in fig.axes[0].patches if type(p).__name__ == "Polygon"]
    assert len(polygons) == cut
    for poly, c in zip(polygons, [c for c in out["cuts"] if c["inner"]], strict=True):
        box = out["undecided"][c["undecided"]]["approx"]
        for px, py in poly.get_xy():
            assert box["x"][0] - 1e-9 <= px <= box["x"][1] + 1e-9 and box["y"][0] - 1e-9 <= py <= box["y"][1] + 1e-9
            assert px * px + py * py < 1 + 1e-9  # the inner part lies in the disk
    plain = plot.boxes_figure({**out, "cuts": []})
    assert len(plain.axes[0].patches) == len(out["inner"]) + len(out["undecided"])



def test_trajectory_figure_marks_the_chapter_violation() -> None:
    req = {**ex.CHECK_REQUEST, "constraints": [{**ex.CHECK_REQUEST["constraints"][0], "elevate": 3}]}
    report = api.check(req)
    fig = plot.trajectory_figure(req, report)
    assert len(fig.axes) == 2
    svg = _svg_ok(plot.render(fig, "svg"), 10_000)
    for label in ("V control polygon", "control polygon", "elevated polygon (+3)", "envelope (Nairn-Peters-Lutterkort)",
                  "lower bound", "upper bound", "first violation (lower) at t = 0.775", "exact min -0.4755",
                  "u: violated", "constraints not satisfied"):
        assert label in svg, label
    # the signal curve is the check's samples, the envelope its exact vertices
    u_line = fig.axes[1].lines[0]
    assert np.allclose(u_line.get_ydata(), report["samples"]["u"])
    # without a report the figure computes the check itself
    assert plot.render(plot.trajectory_figure(req), "svg") == plot.render(fig, "svg")


def test_time_varying_bound_is_drawn() -> None:
    req = {"model": "double_integrator", "horizon": "1", "control_points": {"y": ["0", "0", "1", "1"]},
           "constraints": [{"signal": "y", "lower": "t - 1/2", "upper": "2"}]}
    fig = plot.trajectory_figure(req)
    lower = [ln for ln in fig.axes[1].lines if ln.get_label() == "lower bound"]
    assert lower and np.allclose(lower[0].get_ydata(), np.array(lower[0].get_xdata()) - 0.5)


def test_figure_of_dispatches() -> None:
    assert re.search(r"\d+ exact cells", plot.render(plot.figure_of(ex.TRAJECTORY_REQUEST), "svg").decode())
    assert len(plot.figure_of(ex.CHECK_REQUEST).axes) == 2
    with pytest.raises(InvalidInputError):
        plot.figure_of([])  # type: ignore[arg-type]
