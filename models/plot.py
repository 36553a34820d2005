"""Figures of exact results (matplotlib, SVG or PNG): 2-D feasible sets from their cells, certified
boxes, and trajectories with their control polygons, envelopes and bounds.

Everything drawn comes from the exact answer; floats only place it on the page:

- a set's 2-D cells are filled between their bounds, each bound traced along its root function
  (the index-th real root in y of the bound's polynomial, for x across the cell's interval);
  sections (1-D cells) are drawn as curves and vertical segments, points as dots, and the cells'
  sample points are marked. Open bounds are dashed, closed ones solid;
- a 3-D set is cut at a value of its first variable (``at``) by exact instantiation, then drawn;
- certified boxes: inner boxes (proved inside) and undecided ones;
- a trajectory (a check request): each flat output with its control polygon at the Greville
  abscissae, and each constrained signal with its control polygon (and the elevated one when the
  constraint elevates), its Nairn-Peters-Lutterkort envelope, its bounds, its exact extremes and
  its first violation.

>>> from models.api import qe
>>> svg = render(feasible_set_figure(qe("x^2 + y^2 < 1", ["x", "y"])), "svg")
>>> svg.startswith(b"<?xml") and b"<svg" in svg
True
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
from matplotlib import rc_context
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon, Rectangle

from bezier.curve import elevate_degree
from cad.approx import poly_values, root_values
from cad.errors import InvalidInputError
from cad.formula import parse_polynomial
from cad.qe import QeResult

from .check import check_trajectory
from .values import exact_number

__all__ = ["feasible_set_figure", "boxes_figure", "trajectory_figure", "figure_of", "render", "FORMATS",
           "MAX_RESOLUTION"]

FORMATS = {"svg": "image/svg+xml", "png": "image/png"}
MAX_RESOLUTION = 2000

SET_COLOR = "#4c9be8"
EDGE_COLOR = "#1f4e8c"
SECTION_COLOR = "#d9480f"
INNER_COLOR = "#40a060"
UNDECIDED_COLOR = "#f0b040"
BOUND_COLOR = "#c92a2a"


def _level0(bound: Mapping[str, Any] | None, var: str) -> float | None:
    if bound is None:
        return None
    if bound.get("approx") is not None:
        return float(bound["approx"])
    v = root_values(bound, var, {}, 1)[0]
    return None if math.isnan(v) else float(v)


# ---------------------------------------------------------------------------- sets
def _auto_window(cells: Sequence[Mapping[str, Any]], names: Sequence[str]) -> list[list[float]]:
    """A window around the cells' samples and bounds (at the samples), wider on unbounded sides."""
    values: list[list[float]] = [[], []]
    unbounded = [[False, False], [False, False]]
    for cell in cells:
        for s in cell.get("sample") or []:
            if s.get("var") in names and s.get("approx") is not None:
                values[list(names).index(s["var"])].append(float(s["approx"]))
        for j, cond in enumerate(cell["conditions"][:2]):
            if cond.get("equals") is None:
                unbounded[j][0] |= cond.get("lower") is None
                unbounded[j][1] |= cond.get("upper") is None
            for key in ("lower", "upper", "equals"):
                b = cond.get(key)
                if b is not None and b.get("approx") is not None:
                    values[j].append(float(b["approx"]))
    out = []
    for vals, (down, up) in zip(values, unbounded, strict=True):
        finite = [v for v in vals if math.isfinite(v)]
        if not finite:
            out.append([-1.0, 1.0])
            continue
        lo, hi = min(finite), max(finite)
        if min(abs(lo), abs(hi)) <= 2 * (hi - lo) or lo == hi:
            lo, hi = min(lo, 0.0), max(hi, 0.0)  # near the origin: show it
        span = max(hi - lo, 1e-3 * max(abs(lo), abs(hi)), 1e-9)
        if hi == lo:
            span = max(1.0, abs(lo))
        out.append([lo - 0.15 * span - (span if down else 0.0), hi + 0.15 * span + (span if up else 0.0)])
    return out


def _window(auto: list[list[float]], given: Mapping[str, float | None] | None) -> list[list[float]]:
    given = given or {}
    win = []
    for (klo, khi), (alo, ahi) in zip((("xmin", "xmax"), ("ymin", "ymax")), auto, strict=True):
        lo, hi = given.get(klo), given.get(khi)
        win.append([float(alo if lo is None else lo), float(ahi if hi is None else hi)])
    for lo, hi in win:
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidInputError(f"a plot window needs finite bounds lo < hi, not [{lo}, {hi}]", [lo, hi])
    return win


def _two_dimensional(result: Mapping[str, Any], at: Any) -> tuple[dict[str, Any], list[str]]:
    """The qe part of a result, cut at ``at`` of its first variable when it has three."""
    qe_part = dict(result["qe"]) if isinstance(result.get("qe"), Mapping) else dict(result)
    if "cells" not in qe_part:
        raise InvalidInputError("a plot of a set needs an exact result with cells (or certified boxes)", None)
    names = list(qe_part.get("free_variables") or [])
    if at is not None:
        if len(names) != 3:
            raise InvalidInputError(f"'at' cuts a set of three variables at a value of the first; this set has "
                                    f"{len(names)} ({', '.join(names) or 'none'})", at)
        value = exact_number(at, "at")
        cut = QeResult.from_dict(qe_part).instantiate({names[0]: value}).to_dict()
        cut["formula"] = None
        cut["input_formula"] = f"{names[0]} = {at}: {qe_part.get('formula') or qe_part.get('input_formula') or ''}"
        qe_part, names = cut, list(cut["free_variables"])
    if len(names) != 2:
        hint = " (give 'at', a value of the first, to cut it)" if len(names) == 3 else ""
        raise InvalidInputError(f"a set plot needs two free variables; this set has {len(names)} "
                                f"({', '.join(names) or 'none'}){hint}", names)
    return qe_part, names


def _title(text: str | None, limit: int = 90) -> str:
    if not text:
        return ""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _same(x: float, y: float) -> bool:
    return abs(x - y) <= 1e-9 * (1 + abs(x) + abs(y))


def _subtract(segment: tuple[float, float], covers: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The parts of a segment outside the union of covering segments."""
    parts = [segment]
    for c0, c1 in covers:
        nxt = []
        for a, b in parts:
            if c1 <= a or c0 >= b:
                nxt.append((a, b))
                continue
            if c0 > a:
                nxt.append((a, c0))
            if c1 < b:
                nxt.append((c1, b))
        parts = nxt
    return [(a, b) for a, b in parts if b - a > 1e-9 * (1 + abs(a) + abs(b))]


class _Sector:
    """A 2-D cell on the page: x from a to b, y between two traced root functions."""

    def __init__(self, cond_x: Mapping[str, Any], cond_y: Mapping[str, Any], a_raw: float | None,
                 b_raw: float | None, xs: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        self.cx, self.cy = cond_x, cond_y
        self.a_raw, self.b_raw = a_raw, b_raw
        self.xs, self.lo, self.hi = xs, lo, hi
        self.ok = ~(np.isnan(lo) | np.isnan(hi))

    def edge(self, side: int) -> tuple[float, float, float] | None:
        """(x, y_lo, y_hi) of its left (0) or right (1) vertical edge, where the cell is bounded in x."""
        raw = self.a_raw if side == 0 else self.b_raw
        j = 0 if side == 0 else -1
        if raw is None or not self.ok[j]:
            return None
        return raw, float(min(self.lo[j], self.hi[j])), float(max(self.lo[j], self.hi[j]))


def _key(bound: Mapping[str, Any] | None) -> str | None:
    if bound is None:
        return None
    return repr({k: v for k, v in bound.items() if k != "approx"})


def _traced(bound: Mapping[str, Any] | None, var: str, pre: Mapping[str, np.ndarray], n: int) -> np.ndarray | None:
    return None if bound is None else root_values(bound, var, pre, n)


def _y_window(auto: list[float], traces: Sequence[np.ndarray]) -> list[float]:
    """The automatic y-window widened to the traced bounds (not beyond two spans of the automatic one)."""
    lo, hi = auto
    span = hi - lo
    values = [t[np.isfinite(t)] for t in traces]
    finite = np.concatenate(values) if values else np.array([])
    finite = finite[(finite >= lo - 2 * span) & (finite <= hi + 2 * span)]
    if not len(finite):
        return auto
    a, b = min(lo, float(finite.min())), max(hi, float(finite.max()))
    pad = 0.05 * (b - a) if (a < lo or b > hi) else 0.0
    return [a - (pad if a < lo else 0.0), b + (pad if b > hi else 0.0)]


def feasible_set_figure(result: Mapping[str, Any], *, window: Mapping[str, float | None] | None = None,
                        at: Any = None, resolution: int = 200, size: tuple[float, float] = (7.2, 5.4),
                        title: str | None = None) -> Figure:
    """A 2-D set (a qe or exact feasible-set result) drawn from its exact cells."""
    qe_part, names = _two_dimensional(result, at)
    resolution = max(8, min(int(resolution), MAX_RESOLUTION))
    cells = qe_part["cells"]
    auto = _auto_window(cells, names)
    (x0, x1), _ = _window(auto, {k: v for k, v in (window or {}).items() if k in ("xmin", "xmax")})
    xv, yv = names
    # trace every cell's bounds across the x-window first: the y-window follows them
    traced: list[dict[str, Any]] = []
    for cell in cells:
        cx, cy = cell["conditions"][0], cell["conditions"][1]
        if cx.get("equals") is not None:
            xe = _level0(cx["equals"], xv)
            if xe is None or not x0 <= xe <= x1:
                continue
            pre = {xv: np.array([xe])}
            traced.append({"x": xe, "cx": cx, "cy": cy, "lo": _traced(cy.get("lower"), yv, pre, 1),
                           "hi": _traced(cy.get("upper"), yv, pre, 1), "eq": _traced(cy.get("equals"), yv, pre, 1)})
            continue
        a_raw, b_raw = _level0(cx.get("lower"), xv), _level0(cx.get("upper"), xv)
        a = x0 if a_raw is None else max(a_raw, x0)
        b = x1 if b_raw is None else min(b_raw, x1)
        if not a < b:
            continue
        eps = 1e-9 * (b - a)
        xs = np.linspace(a + eps, b - eps, resolution)
        pre = {xv: xs}
        traced.append({"xs": xs, "cx": cx, "cy": cy, "lo": _traced(cy.get("lower"), yv, pre, len(xs)),
                       "hi": _traced(cy.get("upper"), yv, pre, len(xs)),
                       "eq": _traced(cy.get("equals"), yv, pre, len(xs)),
                       "a": a_raw if a_raw is not None and a_raw >= x0 else None,
                       "b": b_raw if b_raw is not None and b_raw <= x1 else None})
    y_auto = _y_window(auto[1], [t[k] for t in traced for k in ("lo", "hi", "eq") if t[k] is not None])
    (x0, x1), (y0, y1) = _window([[x0, x1], y_auto], window)
    span_y = y1 - y0
    far_lo, far_hi = y0 - span_y, y1 + span_y

    def clip(ys: np.ndarray | None, n: int, default: float) -> np.ndarray:
        return np.full(n, default) if ys is None else np.clip(ys, far_lo, far_hi)

    fig = Figure(figsize=size)
    ax = fig.add_subplot()
    sectors: list[_Sector] = []
    x_sections: list[tuple[float, float, float]] = []  # vertical 1-D cells (x, y_lo, y_hi)
    lower_dim = 0
    for t in traced:
        if "x" in t:
            xe = t["x"]
            if t["eq"] is not None:
                if not math.isnan(t["eq"][0]):
                    ax.plot([xe], [t["eq"][0]], "o", color=SECTION_COLOR, ms=5, zorder=5)
                    lower_dim += 1
                continue
            lo, hi = clip(t["lo"], 1, far_lo)[0], clip(t["hi"], 1, far_hi)[0]
            if not (math.isnan(lo) or math.isnan(hi)):
                ax.plot([xe, xe], [lo, hi], color=SECTION_COLOR, lw=2, zorder=4)
                x_sections.append((xe, min(lo, hi), max(lo, hi)))
                lower_dim += 1
            continue
        xs = t["xs"]
        if t["eq"] is not None:
            ax.plot(xs, clip(t["eq"], len(xs), far_lo), color=SECTION_COLOR, lw=2, zorder=4)
            lower_dim += 1
            continue
        sectors.append(_Sector(t["cx"], t["cy"], t["a"], t["b"], xs, clip(t["lo"], len(xs), far_lo),
                               clip(t["hi"], len(xs), far_hi)))
    divisions = 0
    for s in sectors:
        ax.fill_between(s.xs, s.lo, s.hi, where=s.ok, color=SET_COLOR, alpha=0.45, lw=0, zorder=2)
        # curves: a bound another sector over the same x-range starts from is a division, not the boundary
        for key, other_key, ys in (("lower", "upper", s.lo), ("upper", "lower", s.hi)):
            if s.cy.get(key) is None:
                continue
            shared = any(t is not s and _key(t.cy.get(other_key)) == _key(s.cy.get(key))
                         and _key(t.cx.get("lower")) == _key(s.cx.get("lower"))
                         and _key(t.cx.get("upper")) == _key(s.cx.get("upper")) for t in sectors)
            closed = s.cy.get(f"{key}_closed")
            if shared:
                ax.plot(s.xs, np.where(s.ok, ys, np.nan), color=EDGE_COLOR, lw=0.5, ls=":", alpha=0.6, zorder=3)
                divisions += 1
            else:
                ax.plot(s.xs, np.where(s.ok, ys, np.nan), color=EDGE_COLOR, lw=1.2, zorder=3,
                        ls="-" if closed or closed is None else "--")
        # vertical edges: the parts next to another sector (or a vertical section) are divisions
        for side in (0, 1):
            e = s.edge(side)
            if e is None:
                continue
            xe, ylo, yhi = e
            covers = [(t_e[1], t_e[2]) for t in sectors if t is not s
                      for t_e in [t.edge(1 - side)] if t_e is not None and _same(t_e[0], xe)]
            covers += [(c0, c1) for xsec, c0, c1 in x_sections if _same(xsec, xe)]
            outside = _subtract((ylo, yhi), covers)
            inside = _subtract((ylo, yhi), outside)
            closed = s.cx.get("lower_closed" if side == 0 else "upper_closed")
            for p0, p1 in outside:
                ax.plot([xe, xe], [p0, p1], color=EDGE_COLOR, lw=1.2, zorder=3, ls="-" if closed else "--")
            for p0, p1 in inside:
                ax.plot([xe, xe], [p0, p1], color=EDGE_COLOR, lw=0.5, ls=":", alpha=0.6, zorder=3)
                divisions += 1
    samples = [(float(s[0]["approx"]), float(s[1]["approx"])) for s in (c.get("sample") or [] for c in cells)
               if len(s) == 2 and s[0].get("approx") is not None and s[1].get("approx") is not None]
    if samples:
        sx, sy = zip(*samples, strict=True)
        ax.plot(sx, sy, "k.", ms=4, zorder=6)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel(xv)
    ax.set_ylabel(yv)
    ax.grid(True, alpha=0.3)
    handles: list[Any] = [Patch(color=SET_COLOR, alpha=0.45, label="feasible (2-D cells)"),
                          Line2D([], [], color=EDGE_COLOR, label="boundary, included"),
                          Line2D([], [], color=EDGE_COLOR, ls="--", label="boundary, excluded")]
    if divisions:
        handles.append(Line2D([], [], color=EDGE_COLOR, lw=0.5, ls=":", label="between cells"))
    if lower_dim:
        handles.append(Line2D([], [], color=SECTION_COLOR, lw=2, label="lower-dimensional cells"))
    if samples:
        handles.append(Line2D([], [], color="k", marker=".", ls="", label="cell samples"))
    ax.legend(handles=handles, loc="best", fontsize=8, framealpha=0.8)
    count = len(cells)
    ax.set_title(title if title is not None else _title(qe_part.get("formula") or qe_part.get("input_formula")),
                 fontsize=9)
    fig.text(0.99, 0.01, f"{count} exact cell{'s' if count != 1 else ''}; window [{x0:.4g}, {x1:.4g}] x "
             f"[{y0:.4g}, {y1:.4g}]", ha="right", va="bottom", fontsize=7, color="0.4")
    fig.tight_layout()
    return fig


def boxes_figure(result: Mapping[str, Any], *, window: Mapping[str, float | None] | None = None,
                 size: tuple[float, float] = (7.2, 5.4), title: str | None = None) -> Figure:
    """Certified boxes of a 2-D set (an approximation, or a feasible set answered by boxes)."""
    part = result["boxes"] if isinstance(result.get("boxes"), Mapping) else result
    names = list(part.get("variables") or [])
    if len(names) != 2:
        raise InvalidInputError(f"a box plot needs two variables; these boxes have {len(names)}", names)
    xv, yv = names
    fig = Figure(figsize=size)
    ax = fig.add_subplot()
    xs: list[float] = []
    ys: list[float] = []
    for key, color, alpha in (("undecided", UNDECIDED_COLOR, 0.55), ("inner", INNER_COLOR, 0.7)):
        for box in part.get(key) or []:
            (a, b), (c, d) = box["approx"][xv], box["approx"][yv]
            ax.add_patch(Rectangle((a, c), b - a, d - c, facecolor=color, edgecolor="white", lw=0.3, alpha=alpha))
            xs += [a, b]
            ys += [c, d]
    # the inner parts of cut undecided boxes (the box clipped by its inner halfspaces, drawn in floats)
    undecided = part.get("undecided") or []
    cut_parts = 0
    for cut in part.get("cuts") or []:
        if not cut.get("inner"):
            continue
        (a, b), (c, d) = undecided[cut["undecided"]]["approx"][xv], undecided[cut["undecided"]]["approx"][yv]
        polygon = [(a, c), (b, c), (b, d), (a, d)]
        for h in cut["inner"]:
            polygon = _clipped(polygon, float(h["coefficients"].get(xv, 0)), float(h["coefficients"].get(yv, 0)),
                               float(h["constant"]))
        if len(polygon) >= 3:
            ax.add_patch(Polygon(polygon, closed=True, facecolor=INNER_COLOR, edgecolor="none", alpha=0.7))
            cut_parts += 1
    auto = [[min(xs), max(xs)], [min(ys), max(ys)]] if xs else [[-1.0, 1.0], [-1.0, 1.0]]
    (x0, x1), (y0, y1) = _window(auto, window)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel(xv)
    ax.set_ylabel(yv)
    volume = part.get("volume") or {}
    vol = volume.get("approx") or {}
    label = f"inner ({len(part.get('inner') or [])} boxes" + (f", {cut_parts} cut parts)" if cut_parts else ")")
    ax.legend(handles=[Patch(color=INNER_COLOR, alpha=0.7, label=label),
                       Patch(color=UNDECIDED_COLOR, alpha=0.55,
                             label=f"undecided ({len(part.get('undecided') or [])} boxes)")],
              loc="best", fontsize=8)
    ax.set_title(title if title is not None else _title(part.get("formula") or "certified boxes"), fontsize=9)
    if vol.get("ratio") is not None:
        footer = f"inner / (inner + undecided) volume: {vol['ratio']:.3g}"
        cut_ratio = ((volume.get("cut") or {}).get("approx") or {}).get("ratio")
        if cut_parts and cut_ratio is not None:
            footer += f"; with the cuts, inner / outer: {cut_ratio:.3g}"
        fig.text(0.99, 0.01, footer, ha="right", va="bottom", fontsize=7, color="0.4")
    fig.tight_layout()
    return fig


def _clipped(polygon: list[tuple[float, float]], a: float, b: float, c: float) -> list[tuple[float, float]]:
    """The convex polygon's part where a x + b y + c >= 0 (Sutherland-Hodgman, one edge; for drawing)."""
    out: list[tuple[float, float]] = []
    for i, p in enumerate(polygon):
        q = polygon[(i + 1) % len(polygon)]
        fp, fq = a * p[0] + b * p[1] + c, a * q[0] + b * q[1] + c
        if fp >= 0:
            out.append(p)
        if (fp >= 0) != (fq >= 0):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


# ---------------------------------------------------------------------------- trajectories
def _float(text: Any) -> float | None:
    try:
        return float(exact_number(text, "value"))
    except Exception:  # noqa: BLE001 - a symbolic value: nothing to draw
        return None


def _bound_values(text: Any, ts: np.ndarray) -> np.ndarray | None:
    """A bound as floats at the times ts (a number, or a polynomial in the time t); None if symbolic."""
    if text is None:
        return None
    v = _float(text)
    if v is not None:
        return np.full(len(ts), v)
    try:
        p = parse_polynomial(str(text))
    except Exception:  # noqa: BLE001
        return None
    if not p.variables() <= {"t"}:
        return None
    return poly_values(p, {"t": ts}, len(ts))


def _approx(entry: Any) -> float | None:
    if isinstance(entry, Mapping) and entry.get("approx") is not None:
        return float(entry["approx"])
    return None


def _control_polygons(request: Mapping[str, Any], horizon: float
                      ) -> dict[str, list[tuple[list[float], list[float]]]]:
    """Each output's control polygon(s) at the Greville abscissae (floats, for drawing only): one per segment of a
    piecewise output, placed at its start time."""
    out: dict[str, list[tuple[list[float], list[float]]]] = {}
    for y, pts in (request.get("control_points") or {}).items():
        if pts and all(isinstance(p, list) for p in pts):
            raw = (((request.get("flat_outputs") or {}).get(y) or {}).get("segments")) or []
            durations = [exact_number(g.get("duration"), f"flat_outputs.{y}.segments.{s}.duration")
                         for s, g in enumerate(raw) if isinstance(g, Mapping)]
            if len(durations) != len(pts):
                raise InvalidInputError(f"{y}: one list of control points per segment of flat_outputs.{y}.segments",
                                        f"control_points.{y}")
            segs = [(float(d), seg) for d, seg in zip(durations, pts, strict=True)]
        else:
            segs = [(horizon, pts)]
        start = 0.0
        pieces = []
        for s, (d, cps) in enumerate(segs):
            n = len(cps) - 1
            greville = [start + d * j / n for j in range(n + 1)] if n else [start]
            pieces.append((greville, [float(exact_number(v, f"control_points.{y}.{s}")) for v in cps]))
            start += d
        out[y] = pieces
    return out


def trajectory_figure(request: Mapping[str, Any], report: Mapping[str, Any] | None = None, *,
                      size: tuple[float, float] | None = None, title: str | None = None) -> Figure:
    """A trajectory (a check request) against its constraints; ``report`` is its check (computed if absent)."""
    if report is None:
        report = check_trajectory(request)
    samples = report.get("samples") or {}
    ts = np.array(samples.get("t") or [], dtype=float)
    constraints = list(report.get("constraints") or [])
    rows = 1 + len(constraints)
    fig = Figure(figsize=size or (9.6, 2.6 * rows))
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    horizon = _float(request.get("horizon", 1))
    horizon = horizon if horizon is not None else (float(ts[-1]) if len(ts) else 1.0)
    polygons = _control_polygons(request, horizon)
    ax = axes[0]
    for y, pieces in polygons.items():
        line = None
        if y in samples:
            (line,) = ax.plot(ts, np.array(samples[y], dtype=float), lw=2, label=y)
        for i, (greville, cps) in enumerate(pieces):
            ax.plot(greville, cps, "o--", lw=0.8, ms=4, color=line.get_color() if line is not None else None,
                    alpha=0.8, label=f"{y} control polygon" if i == 0 else None)
    ax.set_ylabel("flat outputs")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    ax.grid(True, alpha=0.3)
    elevations = [int((c or {}).get("elevate") or 0) for c in (request.get("constraints") or [])]
    for i, c in enumerate(constraints):
        ax = axes[1 + i]
        name = str(c.get("signal"))
        ok = bool(c.get("satisfied"))
        values = samples.get(name)
        if values is not None:
            ys = np.array([np.nan if v is None else v for v in values], dtype=float)
            ax.plot(ts, ys, lw=2, color="#1c7ed6", label=name)
        # a piecewise signal has an envelope per piece (abscissae in the global time)
        envs = [c.get("envelope")] if c.get("envelope") else [p.get("envelope") for p in c.get("segments") or []]
        for k, env in enumerate(envs):
            if not (isinstance(env, Mapping) and env.get("abscissae")):
                continue
            first = k == 0
            abscissae = np.array([float(Fraction(a)) for a in env["abscissae"]])
            coefficients = [Fraction(v) for v in env["control_points"]]
            ax.fill_between(abscissae, [float(Fraction(v)) for v in env["lower"]],
                            [float(Fraction(v)) for v in env["upper"]], color="#74c0fc", alpha=0.25, lw=0,
                            label="envelope (Nairn-Peters-Lutterkort)" if first else None)
            ax.plot(abscissae, [float(v) for v in coefficients], "s--", color="#495057", lw=0.8, ms=3,
                    label="control polygon" if first else None)
            j = int(c.get("index", i))
            e = elevations[j] if 0 <= j < len(elevations) else 0
            if e > 0:
                up = [float(p.constant_value()) for p in elevate_degree(coefficients, e)]
                m = len(up) - 1
                a, b = float(abscissae[0]), float(abscissae[-1])
                ax.plot([a + (b - a) * q / m for q in range(m + 1)], up, ".:", color="#f08c00", lw=0.9, ms=3,
                        label=f"elevated polygon (+{e})" if first else None)
        for key in ("lower", "upper"):
            vals = _bound_values(c.get(key), ts) if len(ts) else None
            if vals is not None:
                ax.plot(ts, vals, color=BOUND_COLOR, lw=1, ls="--" if c.get("strict") else "-",
                        label=f"{key} bound")
        for key, marker in (("min", "v"), ("max", "^")):
            ext = c.get(key)
            t, v = _approx((ext or {}).get("t")), _approx(ext)
            if t is not None and v is not None:
                ax.plot([t], [v], marker, color="#2b8a3e", ms=7, label=f"exact {key} {v:.4g} at t = {t:.4g}")
        fv = c.get("first_violation")
        if isinstance(fv, Mapping):
            t = _approx(fv.get("t"))
            if t is not None:
                ax.axvline(t, color=BOUND_COLOR, lw=1.5, alpha=0.7,
                           label=f"first violation ({fv.get('bound')}) at t = {t:.4g}")
        ax.set_ylabel(name)
        ax.set_title(f"{name}: {'satisfied' if ok else 'violated'}", fontsize=9,
                     color="#2b8a3e" if ok else BOUND_COLOR, loc="left")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[-1].set_xlim(0, horizon)
    verdict = "satisfied" if report.get("satisfied") else "not satisfied"
    fig.suptitle(title if title is not None else f"{request.get('model', 'trajectory')}: constraints {verdict}",
                 fontsize=10)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------- dispatch and output
def figure_of(data: Mapping[str, Any], **options: Any) -> Figure:
    """The figure a result or request calls for: a trajectory (a check request), certified boxes, or a set
    (a qe or feasible-set result, or a feasible-set request, solved here)."""
    if not isinstance(data, Mapping):
        raise InvalidInputError("a plot needs a result or a check request (a JSON object)", None)
    request = "model" in data and "cells" not in data and "qe" not in data and "boxes" not in data
    if request and "control_points" in data:
        return trajectory_figure(data, **{k: v for k, v in options.items() if k in ("size", "title")})
    if request:  # a feasible-set request: solve it first
        from .api import feasible_set

        data = feasible_set(data)
    if "inner" in data or isinstance(data.get("boxes"), Mapping):
        return boxes_figure(data, **{k: v for k, v in options.items() if k in ("window", "size", "title")})
    return feasible_set_figure(data, **options)


def render(fig: Figure, fmt: str = "svg", dpi: int = 100) -> bytes:
    """The figure as SVG or PNG bytes (reproducible: no date in the file)."""
    if fmt not in FORMATS:
        raise InvalidInputError(f"unknown plot format {fmt!r} (svg or png)", fmt)
    buf = io.BytesIO()
    metadata: dict[str, Any] = {"Date": None} if fmt == "svg" else {"Software": None}
    # SVG text stays text (selectable, searchable, smaller), drawn in the viewer's sans-serif font
    with rc_context({"svg.fonttype": "none", "svg.hashsalt": "flatcad"}):
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=metadata)
    return buf.getvalue()
