"""The page at /: served with its assets, self-contained (nothing from another host), calling only real endpoints.

The page in a real browser is tested in test_page_browser.py.
"""

from __future__ import annotations

import fnmatch
import re
import tomllib
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from service.routes.page import ASSETS_URL, STATIC_DIR

ROOT = Path(__file__).resolve().parents[2]


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[tuple[str, str]] = []  # (tag, url)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for k, v in attrs:
            if k in ("src", "href") and v:
                self.refs.append((tag, v))


def _static_files() -> list[Path]:
    files = sorted(p for p in STATIC_DIR.iterdir() if p.is_file())
    assert {p.name for p in files} >= {"index.html", "app.js", "app.css"}
    return files


def test_page_and_its_assets_are_served(client: TestClient) -> None:
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    # the browser refuses anything but this service's own files and answers
    assert "default-src 'none'" in r.headers["content-security-policy"]
    parser = _Refs()
    parser.feed(r.text)
    assets = [url for tag, url in parser.refs if tag in ("script", "link")]
    assert {f"{ASSETS_URL}/app.js", f"{ASSETS_URL}/app.css"} <= set(assets)
    expected = {".js": "javascript", ".css": "text/css", ".svg": "image/svg+xml"}
    for url in assets:
        asset = client.get(url)
        assert asset.status_code == 200, url
        assert expected[Path(url).suffix] in asset.headers["content-type"], url
        assert asset.content == (STATIC_DIR / Path(url).name).read_bytes()
    links = {url for tag, url in parser.refs if tag == "a"}
    assert {"/docs", "/redoc"} <= links


def test_page_is_not_an_api_operation(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    assert "/" not in paths and not any(p.startswith("/static") for p in paths)


def test_missing_page_asset_is_a_json_404(client: TestClient) -> None:
    r = client.get(f"{ASSETS_URL}/nothing.js")
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"


def test_no_file_refers_to_another_host() -> None:
    for path in _static_files():
        text = path.read_text()
        # an SVG's xmlns is a name, not a request
        text = re.sub(r'xmlns(:\w+)?="[^"]*"', "", text)
        assert not re.search(r"(https?:)?//[\w.-]+\.\w", text), (path.name, re.findall(r"\S*//\S+", text))
        assert "@import" not in text and "cdn" not in text.lower(), path.name


def _operation_paths(spec: dict[str, Any]) -> dict[tuple[str, str], re.Pattern[str]]:
    return {(method.upper(), path): re.compile("^" + re.sub(r"\\\{[^/]+\\\}", "[^/]+", re.escape(path)) + "$")
            for path, item in spec["paths"].items() for method in item}


# every request of the page goes through api(method, url, body) or json(method, url, body) in app.js
CALL = re.compile(r"""\b(?:api|json)\(\s*"(GET|POST|PUT|DELETE|PATCH)",\s*([`"'])(.*?)\2""")


def test_the_script_calls_only_documented_endpoints(client: TestClient) -> None:
    script = (STATIC_DIR / "app.js").read_text()
    assert script.count("fetch(") == 1, "requests go through api() only"
    spec = client.get("/openapi.json").json()
    operations = _operation_paths(spec)
    called: set[str] = set()
    for method, _, url in CALL.findall(script):
        path = re.sub(r"\$\{[^}]*\}", "X", url).split("?")[0]
        if (method, path) == ("GET", "/openapi.json"):  # the page takes the documented example from it
            continue
        matches = [(m, p) for (m, p), pattern in operations.items() if m == method and pattern.match(path)]
        assert matches, f"app.js calls {method} {url}, which is not in /openapi.json"
        called |= {spec["paths"][p][m.lower()]["operationId"] for m, p in matches}
    # calls through server-given URLs (a job's url and result_url) are not literals: the rest are all here
    assert called == {"models_list", "feasible_set_create", "feasible_set_plot", "feasible_set_points",
                      "qe_contains", "trajectory_check", "trajectory_plot"}, called


def test_the_example_the_page_starts_from_is_documented(client: TestClient) -> None:
    """The page fills its form with the vehicle example of POST /v1/trajectories/feasible-set."""
    from service import examples as ex

    spec = client.get("/openapi.json").json()
    content = spec["paths"]["/v1/trajectories/feasible-set"]["post"]["requestBody"]["content"]
    assert content["application/json"]["examples"]["vehicle"]["value"] == ex.TRAJECTORY_REQUEST
    assert 'examples?.vehicle?.value' in (STATIC_DIR / "app.js").read_text()


def test_the_static_files_are_package_data() -> None:
    """``pip install .`` ships every file of service/static (setuptools takes only what package-data names)."""
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["service"]
    for path in _static_files():
        rel = path.relative_to(STATIC_DIR.parent).as_posix()
        assert any(fnmatch.fnmatch(rel, p) for p in patterns), f"{rel} is not in package-data"
