"""The page at / and the API documentation in a real browser: headless Chromium from the Debian packages
(chromium, chromium-driver) driven by selenium, against the real server (uvicorn in a subprocess).

Missing Chromium is a failure, not a skip: install the Debian packages chromium and chromium-driver.
FLATCAD_PAGE_SCREENSHOT=docs/figures/page.png also saves the finished page there (the README's figure).
"""

from __future__ import annotations

import io
import json
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.service.helpers import uvicorn_server

pytestmark = pytest.mark.slow  # a server, a browser and a feasible set: about a minute on the 2-core machine

CHROMIUM = os.environ.get("FLATCAD_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("FLATCAD_CHROMEDRIVER", "/usr/bin/chromedriver")
# hang guards only: a job or a check on a loaded machine may take far longer than on an idle one
WAIT = 120.0
PNG = b"\x89PNG\r\n\x1a\n"
SET_FILL = (0.68, 0.82, 0.96)  # models.plot's SET_COLOR at alpha 0.45 on white

# Chromium's own connections (updates, sync, field trials) are refused on a closed network and can stall it.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage", "--window-size=1400,1000"]


@pytest.fixture(scope="module")
def base_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with uvicorn_server(tmp_path_factory.mktemp("page-server"), workers=2) as base:
        yield base


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not Path(p).is_file()]
    if missing:
        pytest.fail(f"the browser tests need headless Chromium: {', '.join(missing)} not found. Install the Debian "
                    "packages chromium and chromium-driver (apt-get install chromium chromium-driver), or point "
                    "FLATCAD_CHROMIUM and FLATCAD_CHROMEDRIVER at them.", pytrace=False)
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail("the browser tests need selenium: pip install '.[test]'", pytrace=False)
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in [*CHROMIUM_FLAGS, f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}"]:
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    # an explicit driver path: selenium-manager (which would download a driver) is never run
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()


# ---------------------------------------------------------------- helpers

def _wait(driver: Any, condition: Callable[[Any], Any], what: str) -> Any:
    """Wait for condition; an error the page shows meanwhile fails at once, with its text."""
    from selenium.webdriver.support.ui import WebDriverWait

    def ready(d: Any) -> Any:
        if d.execute_script("const e = document.getElementById('error'); return e !== null && !e.hidden"):
            raise AssertionError(f"the page shows an error while waiting for {what}: "
                                 f"{d.find_element('id', 'error').text}")
        return condition(d)

    return WebDriverWait(driver, WAIT, poll_frequency=0.2).until(ready, f"waited {WAIT} s for {what}")


def _attr(driver: Any, element_id: str, name: str) -> str | None:
    value: str | None = driver.find_element("id", element_id).get_attribute(name)
    return value


def _image(png: bytes) -> np.ndarray:
    from matplotlib.image import imread

    assert png.startswith(PNG)
    rgb: np.ndarray = imread(io.BytesIO(png), format="png")[..., :3]
    return rgb


def _assert_not_blank(png: bytes, min_colours: int = 40, min_ink: float = 0.03) -> np.ndarray:
    rgb = _image(png)
    colours = len(np.unique((rgb * 255).round().astype(np.uint8).reshape(-1, 3), axis=0))
    ink = float(np.mean(np.any(rgb < 0.9, axis=-1)))  # pixels that are not white or near-white
    assert colours >= min_colours and ink >= min_ink, f"a blank screenshot? {colours} colours, {ink:.1%} ink"
    return rgb


def _fraction_near(rgb: np.ndarray, colour: tuple[float, float, float], tol: float = 0.06) -> float:
    return float(np.mean(np.all(np.abs(rgb - np.array(colour)) < tol, axis=-1)))


def _severe_logs(driver: Any) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def _click_at(driver: Any, x: float, y: float) -> None:
    """Click the set's plot at data coordinates (x, y), placed by the plot's own X-Plot-Axes header."""
    from selenium.webdriver.common.action_chains import ActionChains

    img = driver.find_element("id", "set-plot")
    axes = json.loads(img.get_attribute("data-axes"))
    x0, x1, y0, y1 = axes["window"]
    left, top, right, bottom = axes["box"]
    fx = left + (x - x0) / (x1 - x0) * (right - left)
    fy = top + (y1 - y) / (y1 - y0) * (bottom - top)
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", img)
    width, height = driver.execute_script("const r = arguments[0].getBoundingClientRect(); return [r.width, r.height]",
                                          img)
    # offsets from the element's centre, in CSS pixels
    ActionChains(driver).move_to_element_with_offset(img, round((fx - 0.5) * width),
                                                     round((fy - 0.5) * height)).click().perform()


def _checked(driver: Any, what: str) -> str:
    """Wait for the check of the point shown (verdict and trajectory plot); the verdict's data-satisfied."""
    _wait(driver, lambda d: _attr(d, "verdict", "data-satisfied") in ("true", "false")
          and _attr(d, "trajectory-plot", "data-ready") == "true", what)
    return str(_attr(driver, "verdict", "data-satisfied"))


def _point(driver: Any) -> dict[str, str]:
    return {i.get_attribute("data-var"): i.get_attribute("value")
            for i in driver.find_elements("css selector", "#point-inputs input[data-var]")}


# ---------------------------------------------------------------- the documentation

@pytest.mark.parametrize(("path", "selector", "items"), [
    ("/docs", ".swagger-ui .info .title", ".swagger-ui .opblock"),  # Swagger UI: one block per operation
    ("/redoc", ".api-content h1", "[data-item-id]"),  # ReDoc: the menu's entries
])
def test_docs_render_in_a_browser(browser: Any, base_url: str, tmp_path: Path, path: str, selector: str,
                                  items: str) -> None:
    """The offline documentation works: elements that exist only once the bundled scripts ran and read
    /openapi.json are there."""
    browser.get(base_url + path)
    title = _wait(browser, lambda d: (d.find_elements("css selector", selector) or [None])[0], f"{path} to render")
    assert "flatcad" in title.text
    operations = browser.execute_script("return document.querySelectorAll(arguments[0]).length", items)
    assert operations >= 15, operations
    png = browser.get_screenshot_as_png()
    (tmp_path / f"{path.strip('/')}.png").write_bytes(png)
    _assert_not_blank(png)
    # ReDoc's bundle asks for a badge image on cdn.redoc.ly: the page's Content-Security-Policy makes the browser
    # refuse it before any request, so nothing leaves this host (the refusal is the one message allowed)
    others = [m for m in _severe_logs(browser) if not ("cdn.redoc.ly" in m and "Content Security Policy" in m)]
    assert not others, others


# ---------------------------------------------------------------- the page

def test_vehicle_example_end_to_end(browser: Any, base_url: str, tmp_path: Path) -> None:
    """The reference chapter's vehicle: compute the set (a job, with its progress), see it, pick points by the
    service's strategy and by clicks, and read each exact check."""
    from selenium.webdriver.support.ui import Select

    d = browser
    _severe_logs(d)  # reading the log empties it: what follows is this page's
    d.set_window_size(1400, 1000)
    d.get(base_url + "/")
    _wait(d, lambda d: d.execute_script("return document.body.dataset.ready") == "true", "the models")
    # the form starts from the documented example
    assert Select(d.find_element("id", "model")).first_selected_option.text == "vehicle_longitudinal"
    assert d.find_element("css selector", "[data-output=V] [name=degree]").get_attribute("value") == "3"
    row = d.find_element("css selector", "#constraints tbody tr")
    assert [row.find_element("name", k).get_attribute("value") for k in ("signal", "lower", "upper")] == \
        ["u", "0", "10"]
    assert d.find_element("id", "keep").get_attribute("value") == "V_1, V_2"

    d.find_element("id", "compute").click()
    _wait(d, lambda d: _attr(d, "set-plot", "data-ready") == "true", "the feasible set and its plot")
    assert _attr(d, "job-status", "data-status") == "done"
    assert "level 2" in d.find_element("id", "job-status").text  # the job's progress, as it reported it
    flags = {li.get_attribute("data-flag"): li.get_attribute("data-value")
             for li in d.find_elements("css selector", "#set-flags li")}
    assert flags["exact"] == "true" and flags["empty"] == "false" and flags["cells"] == "2", flags
    assert d.execute_script("return document.querySelectorAll('#set-cells li').length") == 2
    assert "V_1" in d.execute_script("return document.querySelector('#set-formula pre').textContent")
    plot = _assert_not_blank(d.find_element("id", "set-plot").screenshot_as_png)
    assert _fraction_near(plot, SET_FILL) > 0.1  # the set's fill, not an empty frame

    # a point of the service's choosing
    Select(d.find_element("id", "strategy")).select_by_value("chebyshev")
    d.find_element("id", "pick").click()
    assert _checked(d, "the check of the picked point") == "true"
    assert all(v for v in _point(d).values()) and _attr(d, "membership", "data-inside") == "true"
    assert "Certified margin" in d.find_element("id", "membership").text

    # a click outside: u dips below 0 (first at t = 0.537), decided exactly by the service
    _click_at(d, 1.9, 0.07)
    assert _checked(d, "the check of a point outside") == "false"
    assert _attr(d, "membership", "data-inside") == "false"
    u = d.find_element("css selector", "#report tr[data-signal=u]")
    assert u.get_attribute("data-satisfied") == "false" and "lower bound at t =" in u.text

    # a click inside: the trajectory keeps 0 < u < 10
    _click_at(d, 1.13, 0.93)
    assert _checked(d, "the check of a point inside") == "true"
    point = _point(d)
    # the click became a rounded decimal, sent as exact text (floats here only check the click landed)
    assert abs(float(point["V_1"]) - 1.13) < 0.02 and abs(float(point["V_2"]) - 0.93) < 0.02, point
    assert _attr(d, "membership", "data-inside") == "true"
    u = d.find_element("css selector", "#report tr[data-signal=u]")
    assert u.get_attribute("data-satisfied") == "true" and "none" in u.text
    assert "Feasible" in d.find_element("id", "verdict").text
    assert not d.find_element("id", "marker").get_attribute("hidden")
    _assert_not_blank(d.find_element("id", "trajectory-plot").screenshot_as_png)

    # the whole page, tall enough to show every section
    d.set_window_size(1400, d.execute_script("return document.documentElement.scrollHeight"
                                             " + window.outerHeight - window.innerHeight + 20"))
    d.execute_script("window.scrollTo(0, 0)")
    png = d.get_screenshot_as_png()
    (tmp_path / "page.png").write_bytes(png)
    rgb = _assert_not_blank(png, min_colours=100)
    assert _fraction_near(rgb, SET_FILL) > 0.01
    if os.environ.get("FLATCAD_PAGE_SCREENSHOT"):
        shutil.copyfile(tmp_path / "page.png", os.environ["FLATCAD_PAGE_SCREENSHOT"])
    # no script error and no refused resource (the page's Content-Security-Policy allows only this service)
    assert not _severe_logs(d)


def test_errors_are_shown_readably(browser: Any, base_url: str) -> None:
    """The service's error envelope, as the page shows it: a request it refuses, and a job that fails."""
    from selenium.webdriver.support.ui import WebDriverWait

    def error_text() -> str:
        WebDriverWait(d, WAIT).until(lambda d: d.find_element("id", "error").is_displayed(), "the error")
        text: str = d.find_element("id", "error").text
        d.find_element("id", "error-close").click()
        return text

    d = browser
    d.get(base_url + "/")
    _wait(d, lambda d: d.execute_script("return document.body.dataset.ready") == "true", "the models")
    degree = d.find_element("css selector", "[data-output=V] [name=degree]")
    degree.clear()
    degree.send_keys("0")  # the service validates every field: the page sends what it is given
    d.find_element("id", "compute").click()
    text = error_text()
    assert text.startswith("validation_error (HTTP 422):") and "degree" in text, text
    degree.clear()
    degree.send_keys("3")
    signal = d.find_element("css selector", "#constraints tbody tr [name=signal]")
    signal.clear()
    signal.send_keys("w")  # not a signal of the vehicle: found when the job builds the system
    d.find_element("id", "compute").click()
    text = error_text()
    assert text.startswith("invalid_model_input (the job failed):") and "unknown name 'w'" in text, text
    assert _attr(d, "job-status", "data-status") == "failed"
