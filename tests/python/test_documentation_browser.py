"""The documentation page as a browser shows it, from an extracted FMU.

Headless Chromium (Debian's `chromium`, installed by scripts/setup.sh) opens
documentation/index.html of each FMU, driven over the DevTools protocol
(scripts/documentation/browser.py), which reports every request the page
makes. Screenshots go to out/documentation*.png for a person to look at.
"""

from __future__ import annotations

import shutil
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "out"
sys.path.insert(0, str(REPO / "scripts" / "documentation"))

from browser import Browser, chromium_binary  # noqa: E402

# Where issue 22 asks for names on the schematic: source, distributor,
# lines, motor, cross, chain, crank, guides.
SCHEMATIC_NAMES = {"pG_mean", "Q_G_max", "valve_command", "valve_opening", "p1", "p2", "Q1", "Q2", "phi1",
                   "omega1", "alpha", "beta", "x_conv", "M_hand", "i_hand", "F_N"}

IMAGES = """Array.from(document.images).map(i => ({src: i.currentSrc || i.src, complete: i.complete,
  width: i.naturalWidth, height: i.naturalHeight, attrWidth: i.getAttribute('width'),
  attrHeight: i.getAttribute('height'), shown: i.getBoundingClientRect().width}))"""

# Top of each figure of section 1, and of the first equation and of section 2.
ORDER = """(() => { const top = e => e.getBoundingClientRect().top + window.scrollY;
  return {figures: Array.from(document.querySelectorAll('figure img')).map(i => [i.getAttribute('src'), top(i)]),
          equation: top(document.querySelector('.eq')), equations: top(document.getElementById('s2'))}; })()"""

LABELS = """Array.from(document.querySelectorAll('text.var')).map(t => { const b = t.getBBox();
  return {name: t.textContent, x: b.x, y: b.y, w: b.width, h: b.height}; })"""


@pytest.fixture(scope="module")
def browser():
    if chromium_binary() is None:
        pytest.fail("no chromium on PATH: bash scripts/setup.sh installs Debian's chromium", pytrace=False)
    with Browser(1100, 900) as b:
        yield b


@pytest.fixture(scope="module", params=["fmi2", "fmi3"])
def extracted(request, fmu_path, tmp_path_factory) -> Path:
    path = fmu_path if request.param == "fmi2" else fmu_path.with_name(fmu_path.stem + "-fmi3.fmu")
    target = tmp_path_factory.mktemp(request.param)
    with zipfile.ZipFile(path) as z:
        z.extractall(target)
    return target


def outside(requests: list[str], root: Path) -> list[str]:
    """The requests that leave the extracted FMU: any scheme but file://, or
    a file outside its folder."""
    bad = []
    for url in requests:
        parsed = urlparse(url)
        if parsed.scheme == "data" or url == "about:blank":
            continue
        if parsed.scheme != "file" or not Path(unquote(parsed.path)).resolve().is_relative_to(root.resolve()):
            bad.append(url)
    return bad


def open_page(browser: Browser, page: Path) -> list[str]:
    browser.requests.clear()
    browser.open(page.as_uri())
    # Images below the fold load too (no lazy loading); wait until all are settled.
    browser.evaluate("Promise.all(Array.from(document.images).map(i => i.decode().catch(() => null)))")
    return list(browser.requests)


def test_every_image_loads_and_nothing_leaves_the_fmu(browser, extracted):
    page = extracted / "documentation" / "index.html"
    requests = open_page(browser, page)
    images = browser.evaluate(IMAGES)
    assert len(images) >= 7, images
    for image in images:
        assert image["complete"] and image["width"] > 0 and image["height"] > 0, f"broken image {image['src']}"
        assert image["shown"] > 0, f"{image['src']} takes no room on the page"
        if image["attrWidth"] and not image["src"].endswith(".svg"):
            assert (int(image["attrWidth"]), int(image["attrHeight"])) == (image["width"], image["height"]), image
    assert any(url.endswith("/diagram.svg") for url in requests), "the request log misses the schematic"
    # The machine, its cross and its behaviour come before the first formula.
    order = browser.evaluate(ORDER)
    tops = dict(order["figures"])
    assert tops["diagram.svg"] < order["equation"], order
    for src in ("figures/cross_kinematics.png", "figures/paper_pressures.png", "figures/loading_cycle.png"):
        assert tops[src] < order["equations"], (src, order)
    assert not outside(requests, extracted), outside(requests, extracted)
    OUT.mkdir(exist_ok=True)
    name = "documentation" if (extracted / "model.png").exists() else "documentation-fmi3"
    browser.screenshot(OUT / f"{name}.png")
    assert (OUT / f"{name}.png").stat().st_size > 50_000


def test_a_page_that_fetches_from_outside_is_caught(browser, extracted, tmp_path):
    """The check above can fail: the same page with one external image is caught."""
    copy = tmp_path / "fmu"
    shutil.copytree(extracted, copy)
    page = copy / "documentation" / "index.html"
    text = page.read_text(encoding="utf-8")
    page.write_text(text.replace("</body>", '<img src="http://127.0.0.1:9/x.png" alt=""/>'
                                            '<img src="../../elsewhere.png" alt=""/></body>'), encoding="utf-8")
    requests = open_page(browser, page)
    assert len(outside(requests, copy)) == 2, requests
    images = browser.evaluate(IMAGES)
    assert sum(1 for i in images if i["width"] == 0) == 2


def test_the_schematic_labels_are_the_model_descriptions_names(browser, extracted):
    # FMI 2.0: ScalarVariable elements; FMI 3.0: one element per type (Float64, Int32, ...).
    variables = ET.parse(extracted / "modelDescription.xml").getroot().find("ModelVariables")
    names = {v.get("name") for v in variables}
    svg = extracted / "documentation" / "diagram.svg"
    browser.open(svg.as_uri())
    labels = browser.evaluate(LABELS)
    shown = [label["name"] for label in labels]
    assert not set(shown) - names, f"labels that are no variable: {set(shown) - names}"
    assert not SCHEMATIC_NAMES - set(shown), f"missing on the schematic: {SCHEMATIC_NAMES - set(shown)}"
    assert len(shown) == len(set(shown)), "a name appears twice"
    view = ET.parse(svg).getroot().get("viewBox").split()
    width, height = float(view[2]), float(view[3])
    for label in labels:
        assert label["w"] > 0 and label["h"] > 0, label
        assert 0 <= label["x"] and label["x"] + label["w"] <= width and 0 <= label["y"] <= height, label
    # Legible: no two names overlap.
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            apart = (a["x"] + a["w"] <= b["x"] or b["x"] + b["w"] <= a["x"]
                     or a["y"] + a["h"] <= b["y"] or b["y"] + b["h"] <= a["y"])
            assert apart, (a["name"], b["name"])


def test_the_controller_page_shows_its_states_and_the_fmu_its_own_icon(browser, tmp_path):
    """dist/ValveController.fmu: its page's state diagram loads, names the
    states its `stage` output describes, nothing leaves the FMU, and its icon
    is its own, not the conveyor's."""
    fmu = REPO / "dist" / "ValveController.fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path)
        conveyor_icon = zipfile.ZipFile(REPO / "dist" / "ShellConveyor.fmu").read("model.png")
        assert z.read("model.png").startswith(b"\x89PNG") and z.read("model.png") != conveyor_icon
    requests = open_page(browser, tmp_path / "documentation" / "index.html")
    images = browser.evaluate(IMAGES)
    assert any(i["src"].endswith("/states.svg") and i["width"] > 0 and i["complete"] for i in images), images
    assert not outside(requests, tmp_path), outside(requests, tmp_path)
    stage = next(v for v in ET.parse(tmp_path / "modelDescription.xml").getroot().iter("ScalarVariable")
                 if v.get("name") == "stage")
    svg = ET.parse(tmp_path / "documentation" / "states.svg").getroot()
    shown = {t.text for t in svg.iter("{http://www.w3.org/2000/svg}text") if t.get("class") == "name"}
    for state in ("Driving (0)", "Pausing (1)", "Resting (2)"):
        assert state in shown
        word, number = state.split()
        assert f"{number[1]}: {word.lower()}" in stage.get("description").lower(), stage.get("description")
    browser.screenshot(OUT / "documentation-controller.png")
