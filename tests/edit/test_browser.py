"""The editor page in a real browser (headless Chromium driven by Playwright)."""

import json
import threading
import urllib.request

import numpy as np
import pytest

from lashgen.edit.browser import chromium_path, launch
from lashgen.edit.server import serve
from lashgen.edit.session import SAMPLES, EditSession, from_b64

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install playwright)")
if chromium_path() is None:
    pytest.skip("no Chromium: apt-get install chromium (Debian) to run the browser tests", allow_module_level=True)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


@pytest.fixture
def server():
    server = serve(EditSession(), port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield server
    server.shutdown()
    server.server_close()


@pytest.fixture
def page(browser, server):
    context = browser.new_context(viewport={"width": 1400, "height": 900}, accept_downloads=True)
    page = context.new_page()
    page.problems = []
    page.on("console", lambda m: page.problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.problems.append(str(e)))
    page.goto(server.url)
    page.wait_for_function("window.lashEditor && window.lashEditor.ready", timeout=20000)
    yield page
    context.close()


def geometry(server, lid="upper"):
    req = urllib.request.Request(server.base_url + "api/geometry", headers={"X-Lashgen-Token": server.token})
    with urllib.request.urlopen(req, timeout=10) as r:
        g = json.loads(r.read())["lids"][lid]
    return from_b64(g["points"], "<f4").reshape(g["count"], SAMPLES, 3)


def version(page):
    return page.evaluate("window.lashEditor.state.version")


def test_the_page_loads_without_console_errors(page):
    assert page.problems == []
    assert page.locator("#view3d canvas").count() == 1
    assert page.evaluate("window.lashEditor.drawn") >= 1
    assert page.locator(".lid-charts[data-lid=upper] .chart").count() == 1 + 2 * 12
    assert page.locator("#lash-count").get_attribute("data-upper") == "150"


def test_dragging_an_upper_density_point_changes_the_count_and_the_geometry(page, server):
    before = geometry(server)
    point = page.locator('.chart[data-key="upper.density"] circle.pt[data-index="2"]')
    box = point.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for dy in range(1, 9):
        page.mouse.move(x, y - 4 * dy)
    page.mouse.up()
    page.wait_for_function("Number(document.querySelector('#lash-count').dataset.upper) > 150", timeout=10000)
    page.wait_for_function("!window.lashEditor.busy && window.lashEditor.geometryVersion === window.lashEditor.state.version")
    after = geometry(server)
    shown = int(page.locator("#lash-count").get_attribute("data-upper"))
    assert len(after) == shown > len(before)
    assert page.evaluate("window.lashEditor.state.can_undo")
    page.click("#undo")  # the whole drag is one undo step
    page.wait_for_function("Number(document.querySelector('#lash-count').dataset.upper) === 150", timeout=10000)
    assert page.problems == []


def test_a_typed_length_moves_the_tips(page, server):
    roots, tips0 = geometry(server)[:, 0], geometry(server)[:, -1]
    v0 = version(page)
    field = page.locator('.chart[data-key="upper.length.mean"] input[data-index="4"]')
    field.fill("10")
    field.press("Enter")
    page.wait_for_function(f"window.lashEditor.state.version > {v0}", timeout=10000)
    pts = geometry(server)
    np.testing.assert_allclose(pts[:, 0], roots, atol=1e-5)
    grown = np.linalg.norm(pts[:, -1] - roots, axis=1) - np.linalg.norm(tips0 - roots, axis=1)
    assert grown.max() > 1.0 and grown.min() > -1e-4
    assert page.evaluate("window.lashEditor.state.params.upper.length.mean[4]") == 10


def test_a_typed_out_of_range_value_is_refused_next_to_the_field(page, server):
    v0 = version(page)
    field = page.locator('.chart[data-key="upper.length.mean"] input[data-index="3"]')
    old = field.input_value()
    field.fill("40")
    field.press("Enter")
    error = page.locator('.chart[data-key="upper.length.mean"] .field-error')
    error.wait_for(state="visible", timeout=10000)
    assert "outside the calibrated range" in error.inner_text()
    assert "invalid" in field.get_attribute("class")
    assert field.input_value() == old  # the field shows the last good value again
    assert version(page) == v0
    field.fill("abc")
    field.press("Enter")
    page.wait_for_function("document.querySelector('.chart[data-key=\"upper.length.mean\"] .field-error')"
                           ".textContent.includes('not a number')", timeout=10000)
    assert version(page) == v0


def test_save_then_load_gives_the_same_file(page, tmp_path):
    with page.expect_download() as d:
        page.click("#save")
    first = tmp_path / "first.json"
    d.value.save_as(first)
    v0 = version(page)
    page.click("#resample")  # change something that is not in the file ...
    page.click('.lid-tab[data-lid="lower"]')
    field = page.locator('.chart[data-key="lower.curvature.mean"] input[data-index="0"]')
    field.fill("9")
    field.press("Enter")  # ... and something that is
    page.wait_for_function(f"window.lashEditor.state.version >= {v0 + 2}", timeout=10000)
    page.set_input_files("#load-file", str(first))
    page.wait_for_function(f"window.lashEditor.state.version >= {v0 + 3}", timeout=10000)
    with page.expect_download() as d:
        page.click("#save")
    second = tmp_path / "second.json"
    d.value.save_as(second)
    assert first.read_bytes() == second.read_bytes()
    assert json.loads(first.read_text())["version"] == 1


def test_closing_the_page_and_reopening_it_resumes_the_session(browser, server):
    context = browser.new_context()
    page = context.new_page()
    page.goto(server.url)
    page.wait_for_function("window.lashEditor && window.lashEditor.ready", timeout=20000)
    page.click("#resample")
    page.wait_for_function("window.lashEditor.state.version >= 1", timeout=10000)
    state = page.evaluate("window.lashEditor.state")
    page.close()
    # the same browser, the address without its token: the page's cookie carries it
    page = context.new_page()
    page.goto(server.base_url)
    page.wait_for_function("window.lashEditor && window.lashEditor.ready", timeout=20000)
    again = page.evaluate("window.lashEditor.state")
    assert again["version"] == state["version"] and again["seed"] == state["seed"] == 1
    assert again["counts"] == state["counts"] and page.evaluate("window.lashEditor.state.can_undo")
    context.close()
    # another browser profile without the token is refused
    other = browser.new_context()
    response = other.new_page().goto(server.base_url)
    assert response.status == 403 and "token" in response.text()
    other.close()


def test_an_eye_file_chosen_on_the_page_is_uploaded_and_transferred(page, tmp_path):
    from lashgen.eye import Morphology

    eye = tmp_path / "narrow.json"
    eye.write_text(json.dumps(Morphology(fissure_width=26.0).to_dict()))
    v0 = version(page)
    page.set_input_files("#eye-files", str(eye))
    page.click("#transfer")
    page.wait_for_function(f"window.lashEditor.state.version >= {v0 + 1}", timeout=20000)
    state = page.evaluate("window.lashEditor.state")
    assert state["morphology"]["fissure_width"] == 26.0 and "narrow.json" in state["eye_source"]
    assert "narrow.json" in page.text_content("#eye-source")
    assert page.problems == []
