"""The /plot endpoints: SVG and PNG figures of stored sets, boxes and trajectories, drawn in the workers."""

from __future__ import annotations

import io
import json
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service import examples as ex

PNG = b"\x89PNG\r\n\x1a\n"


def _svg(r: Any, min_size: int = 5_000) -> str:
    assert r.status_code == 200, r.text[:500]
    assert r.headers["content-type"].startswith("image/svg+xml")
    text: str = r.text
    assert text.startswith("<?xml") and "<svg" in text and "<path" in text and len(r.content) > min_size
    return text


@pytest.fixture(scope="module")
def vehicle_set(client: TestClient) -> dict[str, Any]:
    r = client.post("/v1/trajectories/feasible-set", json=ex.TRAJECTORY_REQUEST)
    assert r.status_code == 200
    out: dict[str, Any] = r.json()
    return out


def test_feasible_set_plot_svg_and_png(client: TestClient, vehicle_set: dict[str, Any]) -> None:
    svg = _svg(client.get(f"/v1/trajectories/feasible-set/{vehicle_set['id']}/plot"))
    assert "V_1" in svg and "2 exact cells" in svg and "feasible (2-D cells)" in svg
    r = client.get(f"/v1/trajectories/feasible-set/{vehicle_set['id']}/plot", params={"format": "png", "width": 400})
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert r.content.startswith(PNG) and len(r.content) > 5_000


def test_qe_plot_with_a_window(client: TestClient, vehicle_set: dict[str, Any]) -> None:
    qe_id = vehicle_set["qe"]["id"]
    svg = _svg(client.get(f"/v1/qe/{qe_id}/plot", params={"xmin": -1, "xmax": 3, "ymin": -1, "ymax": 2}))
    assert "window [-1, 3] x [-1, 2]" in svg


def test_plot_axes_header_maps_the_image_to_coordinates(client: TestClient, vehicle_set: dict[str, Any]) -> None:
    """X-Plot-Axes tells where the data lie in the image: mapped through it, points inside the exact set land
    on the set's fill and points outside on the background (the page at / turns clicks into points this way)."""
    from matplotlib.image import imread

    url = f"/v1/trajectories/feasible-set/{vehicle_set['id']}/plot"
    r = client.get(url, params={"format": "png", "width": 800, "height": 600,
                                "xmin": -0.5, "xmax": 2.5, "ymin": -0.5, "ymax": 1.5})
    assert r.status_code == 200
    axes = json.loads(r.headers["x-plot-axes"])
    assert axes["x"] == "V_1" and axes["y"] == "V_2" and axes["window"] == [-0.5, 2.5, -0.5, 1.5]
    left, top, right, bottom = axes["box"]
    assert 0 < left < right < 1 and 0 < top < bottom < 1
    image = imread(io.BytesIO(r.content), format="png")
    height, width = image.shape[:2]
    assert (width, height) == (800, 600)
    x0, x1, y0, y1 = axes["window"]

    def pixel(x: float, y: float) -> Any:
        fx = left + (x - x0) / (x1 - x0) * (right - left)
        fy = top + (y1 - y) / (y1 - y0) * (bottom - top)
        return image[int(fy * height), int(fx * width)]

    # inside, near the boundary too (off the grid lines and the cells' sample dots)
    for x, y in [(1.13, 0.93), (0.07, 0.45), (1.83, 0.81), (0.9, 1.3)]:
        red, _, blue = pixel(x, y)[:3]
        assert blue - red > 0.15, (x, y, pixel(x, y))
    # outside: V_2 < 4/3, V_1 < 2, and below the curved boundary
    for x, y in [(0.9, 1.37), (2.07, 0.93), (1.9, 0.07), (-0.07, 0.45)]:
        red, _, blue = pixel(x, y)[:3]
        assert abs(blue - red) < 0.05, (x, y, pixel(x, y))
    svg = client.get(url)
    assert json.loads(svg.headers["x-plot-axes"])["x"] == "V_1"  # every format, and the automatic window
    r = client.post("/v1/trajectories/plot", json=ex.CHECK_REQUEST)
    assert r.status_code == 200 and "x-plot-axes" not in r.headers  # a trajectory has many axes


def test_slice_of_a_three_dimensional_result(client: TestClient) -> None:
    r = client.post("/v1/qe", json={"formula": "x^2 + y^2 + z^2 < 1 and z > x*y", "variables": ["x", "y", "z"]})
    assert r.status_code == 200
    qe_id = r.json()["id"]
    r = client.get(f"/v1/qe/{qe_id}/plot")
    assert r.status_code == 422 and r.json()["error"]["code"] == "invalid_input"
    assert "give 'at'" in r.json()["error"]["message"]
    svg = _svg(client.get(f"/v1/qe/{qe_id}/plot", params={"at": "1/2"}))
    assert "x = 1/2" in svg


def test_approximation_plot(client: TestClient) -> None:
    r = client.post("/v1/approximate", json={"formula": "x^2 + y^2 < 1", "box": {"x": [-1, 1], "y": [-1, 1]},
                                             "limits": {"max_depth": 5}})
    assert r.status_code == 200
    out = r.json()
    svg = _svg(client.get(f"/v1/approximate/{out['id']}/plot"))
    cut = sum(1 for c in out["cuts"] if c["inner"])
    assert f"inner ({len(out['inner'])} boxes, {cut} cut parts)" in svg and "with the cuts" in svg


def test_boxes_feasible_set_plot(client: TestClient) -> None:
    body = {**ex.TRAJECTORY_REQUEST, "method": "boxes", "box": {"V_1": [-0.5, 2.5], "V_2": [-1.5, 2]},
            "limits": {"max_depth": 5}}
    r = client.post("/v1/trajectories/feasible-set", json=body)
    assert r.status_code == 200
    plot = client.get(f"/v1/trajectories/feasible-set/{r.json()['id']}/plot", params={"xmin": -1, "xmax": 3})
    assert "undecided (" in _svg(plot)
    axes = json.loads(plot.headers["x-plot-axes"])
    assert (axes["x"], axes["y"], axes["window"][:2]) == ("V_1", "V_2", [-1, 3])
    r = client.get(f"/v1/trajectories/feasible-set/{r.json()['id']}/plot", params={"at": "1"})
    assert r.status_code == 422


def test_trajectory_plot(client: TestClient) -> None:
    svg = _svg(client.post("/v1/trajectories/plot", json=ex.CHECK_REQUEST), 10_000)
    for label in ("first violation (lower) at t = 0.775", "envelope (Nairn-Peters-Lutterkort)", "V control polygon"):
        assert label in svg
    r = client.post("/v1/trajectories/plot", params={"format": "png"}, json=ex.CHECK_REQUEST)
    assert r.status_code == 200 and r.content.startswith(PNG)


def test_plot_errors(client: TestClient) -> None:
    r = client.get("/v1/qe/0000/plot")
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"
    r = client.get("/v1/qe/0000/plot", params={"format": "gif"})
    assert r.status_code == 422 and r.json()["error"]["code"] == "validation_error"
    r = client.post("/v1/trajectories/plot", json={**ex.CHECK_REQUEST, "model": "boat"})
    assert r.status_code == 404 and r.json()["error"]["code"] == "unknown_model"
    r = client.post("/v1/trajectories/plot", json={k: v for k, v in ex.CHECK_REQUEST.items() if k != "control_points"})
    assert r.status_code == 422
