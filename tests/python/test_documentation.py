"""The documentation page says what the product is.

Facts on the page and in the README are read from their text and checked
against their sources: the model description (variables, variability,
interfaces), the built FMUs (standards, icons, size), the Rust code
(integrators, state format version, the anti-cavitation band) and the
figures' record (scripts/documentation/figures.json) against fresh runs of
the FMU. The browser's view of the page is tests/python/test_documentation_browser.py.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import sys
import xml.etree.ElementTree as ET
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "modelDescription" / "documentation"
PAGE = DOCS / "index.html"
XML = REPO / "modelDescription" / "modelDescription.xml"
README = REPO / "README.md"
MANIFEST = REPO / "scripts" / "documentation" / "figures.json"

sys.path.insert(0, str(REPO / "scripts" / "documentation"))

import make_page  # noqa: E402


class Page(HTMLParser):
    """Headings, text per h2 section, list items, table rows, and every
    src/href of the page."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.headings: list[tuple[str, str | None, str]] = []
        self.sections: dict[str, str] = {}
        self.items: list[str] = []
        self.rows: list[list[str]] = []
        self.references: list[str] = []
        self.anchors: set[str] = set()
        self.product = ""
        self._heading = None
        self._section = "0"
        self._subsection = None
        self._item = None
        self._row = None
        self._cell = None
        self._in_product = False
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.anchors.add(a["id"])
        for key in ("src", "href"):
            if key in a:
                self.references.append(a[key])
        if tag in ("h2", "h3"):
            self._heading = [tag, a.get("id"), ""]
        elif tag == "li":
            self._item = ""
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = ""
        elif tag == "p" and a.get("id") == "product":
            self._in_product = True

    def handle_endtag(self, tag):
        if tag in ("h2", "h3") and self._heading:
            level, anchor, text = self._heading
            text = " ".join(text.split())
            self.headings.append((level, anchor, text))
            number = text.split()[0]
            if level == "h2":
                self._section, self._subsection = number, None
            else:
                self._subsection = number
            self._heading = None
        elif tag == "li" and self._item is not None:
            self.items.append(" ".join(self._item.split()))
            self._item = None
        elif tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append(" ".join(self._cell.split()))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None
        elif tag == "p":
            self._in_product = False

    def handle_data(self, data):
        if self._heading is not None:
            self._heading[2] += data
        if self._item is not None:
            self._item += data
        if self._cell is not None:
            self._cell += data
        if self._in_product:
            self.product += data
        # Text of an h3 counts for its own number and for its h2's.
        for key in {self._section, self._subsection} - {None}:
            self.sections[key] = self.sections.get(key, "") + data

    def text(self) -> str:
        return " ".join(" ".join(v for k, v in self.sections.items() if "." not in k).split())

    def numbers(self) -> set[str]:
        """Section numbers of the headings: '2', '2.8', '9.3', ..."""
        return {text.split()[0] for _, _, text in self.headings if re.match(r"\d", text)}


@pytest.fixture(scope="module")
def page() -> Page:
    return Page(PAGE.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def variables() -> list[dict]:
    return make_page.variables(XML)


def fmu_descriptions(fmu_path: Path) -> dict[str, ET.Element]:
    """{fmiVersion: root element} of both FMUs."""
    roots = {}
    for path in (fmu_path, fmu_path.with_name(fmu_path.stem + "-fmi3.fmu")):
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        roots[root.get("fmiVersion")] = root
    return roots


# --- the variables ---------------------------------------------------------------------


def test_the_variable_tables_are_those_the_model_description_gives(variables):
    page = PAGE.read_text(encoding="utf-8")
    assert make_page.render(page, variables) == page, (
        "the page's variable tables differ from modelDescription.xml: run "
        "python scripts/documentation/make_page.py")


def test_every_variable_is_listed_with_its_variability_and_causality(page, variables):
    # Read back from the rendered tables, independently of the generator.
    by_name = {}
    for cells in page.rows:
        if len(cells) >= 4 and cells[0].isdigit():
            by_name.setdefault(cells[1], []).append(cells)
    for v in variables:
        rows = by_name.get(v["name"])
        assert rows, f"{v['name']} is not in the page's tables"
        row = next(r for r in rows if r[0] == str(v["vr"]))
        if v["causality"] in ("parameter", "input", "output"):
            assert v["variability"] in row, (v["name"], row)
        if v["causality"] in ("local", "independent"):
            assert v["causality"] in row, (v["name"], row)
    inputs = [v for v in variables if v["causality"] == "input"]
    text = page.text()
    assert re.search(rf"\b{len(inputs)} inputs", text)
    if any(v["variability"] != "continuous" for v in inputs):
        words = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten"]
        every = rf"\b({len(inputs)}|{words[len(inputs)]}|all) continuous inputs\b"
        assert not re.search(every, text, re.I), "the page calls every input continuous"
        assert "All continuous," not in text, "the page calls every input continuous"


def test_the_inputs_prose_names_each_discrete_input_as_discrete(page, variables):
    text = page.sections["2.8"]
    for v in variables:
        if v["causality"] == "input":
            name = v["name"]
            assert name in text, f"2.8 does not name the input {name}"
            if v["variability"] == "discrete":
                assert re.search(rf"discrete\s+{name}", " ".join(text.split())), name


# --- standards, interfaces, integrators, states -----------------------------------------


INTERFACES = {"CoSimulation": "Co-Simulation", "ModelExchange": "Model Exchange"}


def test_the_header_names_every_standard_and_interface_of_the_fmus(page, fmu_path):
    roots = fmu_descriptions(fmu_path)
    assert set(roots) == {"2.0", "3.0"}
    product = " ".join(page.product.split())
    for version, root in roots.items():
        assert f"FMI {version}" in product, version
        for element, name in INTERFACES.items():
            if root.find(element) is not None:
                assert name in product, (version, name)
    # A claim of one standard or one interface only.
    assert not re.search(r"FMI \d\.\d (Co-Simulation|Model Exchange) FMU", page.text())
    section9 = " ".join(page.sections["9"].split())
    for version in roots:
        assert f"FMI {version}" in section9
    # The README's opening says the same of each file.
    opening = " ".join(README.read_text().split("## ")[0].split())
    for version, root in roots.items():
        name = fmu_path.name if version.startswith("2.") else fmu_path.stem + "-fmi3.fmu"
        assert re.search(rf"{re.escape(name)}` \(FMI {re.escape(version)}\b", opening), (name, version)
    for root in roots.values():
        for element, name in INTERFACES.items():
            assert root.find(element) is None or name in opening, name


def integrator_names() -> dict[int, str]:
    """{dof: name of its integrator} as src/simulation.rs pairs them and the
    solver modules name them."""
    simulation = (REPO / "src" / "simulation.rs").read_text()
    structs = {1: re.search(r"One\(Run<OneDof, (\w+)<", simulation).group(1),
               2: re.search(r"Two\(Run<TwoDof, (\w+)<", simulation).group(1)}
    names = {}
    for dof, struct in structs.items():
        source = (REPO / "src" / "solver" / f"{struct.lower()}.rs").read_text()
        match = (re.search(r"///\s*Explicit (.+?) integrator", source)
                 or re.search(r"// Coefficients of (\S+) \(", source))
        assert match, f"no method name in src/solver/{struct.lower()}.rs"
        names[dof] = match.group(1)
    return names


def test_integrators_are_named_as_in_the_code(page):
    names = integrator_names()
    for dof, name in names.items():
        item = next(i for i in page.items if i.startswith(f"Integrator, {dof}-DOF:"))
        assert name in item, (dof, item)
    readme = README.read_text()
    for name in names.values():
        assert name in readme
    assert "Dormand" not in page.text()


def test_the_state_format_version_is_the_codes():
    version = int(re.search(r"pub const FORMAT_VERSION: u64 = (\d+);", (REPO / "src" / "state.rs").read_text()).group(1))
    page = " ".join(Page(PAGE.read_text(encoding="utf-8")).text().split())
    on_page = {int(n) for n in re.findall(r"format version (\d+)", page)}
    in_readme = {int(n) for n in re.findall(r"\bformat (\d+)\b", README.read_text())}
    assert on_page == {version}, on_page
    assert in_readme == {version}, in_readme


def test_the_pressure_reference_and_the_anti_cavitation_inflow_are_stated(page, variables):
    text = " ".join(page.sections["2"].split())
    assert "gauge" in text and "reference" in text
    band = float(re.search(r"pub const CAVITATION_BAND: f64 = ([\d.]+);",
                           (REPO / "src" / "model" / "hydraulics.rs").read_text()).group(1))
    assert f"{band:g} Pa" in text
    g_cav = float(next(v["start"] for v in variables if v["name"] == "G_cav"))
    exponent = round(np.log10(g_cav))
    assert g_cav == 10.0 ** exponent
    superscript = str(exponent).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    assert f"G cav = 10{superscript}" in text or f"Gcav = 10{superscript}" in text.replace(" cav", "cav")
    assert "Below 0 Pa" in text
    assert "absolute pressures, as in the paper" not in text


# --- section numbers, contents, the source ----------------------------------------------


def cited_sections(text: str) -> set[str]:
    found = set()
    for group in re.findall(r"model documentation ((?:§[\d.]+\d(?:, )?)+)", text):
        found |= set(re.findall(r"§([\d.]*\d)", group))
    found |= set(re.findall(r"sections? ([\d.]*\d) of the documentation page", text))
    return found


def test_the_sections_the_readme_and_the_code_cite_exist(page):
    numbers = page.numbers()
    cited = {"README.md": cited_sections(README.read_text())}
    assert cited["README.md"], "the README cites no section: the pattern no longer matches"
    sources = [*(REPO / "scripts").rglob("*.py"), *(REPO / "src").rglob("*.rs"), *(REPO / "tests").rglob("*.py"),
               *(REPO / "tests").rglob("*.rs")]
    for path in sources:
        cited[str(path.relative_to(REPO))] = cited_sections(path.read_text(encoding="utf-8"))
    missing = {where: sorted(n - numbers) for where, n in cited.items() if n - numbers}
    assert not missing, f"cited sections the page does not have: {missing}"


def test_the_page_cites_only_its_own_sections_and_lists_them_all(page):
    numbers = page.numbers()
    text = page.text()
    for number in re.findall(r"\bsections? (\d+(?:\.\d+)*)", text):
        assert number in numbers, f"the page cites section {number}"
    for level, anchor, heading in page.headings:
        if level == "h2":
            assert anchor and f"#{anchor}" in page.references, f"contents lack {heading}"
    for reference in page.references:
        if reference.startswith("#"):
            assert reference[1:] in page.anchors, reference


def test_the_paper_is_cited_as_fully_as_its_copy_allows(page):
    source = " ".join(page.sections["10"].split())
    for part in ("Jiri Balla", "Van Yen Duong", "Zbynek Krist", "Dynamics of shell conveyer with Maltese cross",
                 "University of Defence", "POV DELO No. OVUOFVT200901"):
        assert part in source, part
    # No venue or year is invented: a four-digit year would be one.
    assert not re.search(r"\b(19|20)\d\d\b", source)


def test_reference_text_carries_no_history(page):
    text = page.text()
    for pattern in (r"\bNow an\b", r"\bwas a\b", r"\bno longer\b", r"\bpreviously\b", r"\bformerly\b",
                    r"\bhad as\b", r"\bthe method before\b"):
        assert not re.search(pattern, text, re.I), pattern


# --- figures and files --------------------------------------------------------------------


def documentation_files() -> set[str]:
    return {str(p.relative_to(DOCS)) for p in DOCS.rglob("*") if p.is_file()}


def test_the_page_references_only_files_inside_the_fmu_and_each_of_them(page):
    files = documentation_files()
    external = [r for r in page.references if re.match(r"[a-z]+:", r)]
    assert not external, external
    local = {r.split("#")[0] for r in page.references if not r.startswith("#")}
    assert local <= files, local - files
    # Files nothing refers to: only the standard's diagram.png beside diagram.svg, and licences.
    unreferenced = {f for f in files - local - {"index.html"} if not f.startswith("licenses/")}
    assert unreferenced <= {"diagram.png"}, unreferenced
    assert "diagram.svg" in local and "diagram.png" in files


def test_the_figures_are_the_ones_their_script_recorded():
    manifest = json.loads(MANIFEST.read_text())
    assert manifest["sha256"], "no figures recorded"
    for name, digest in manifest["sha256"].items():
        path = REPO / name
        assert hashlib.sha256(path.read_bytes()).hexdigest() == digest, (
            f"{name} is not what scripts/documentation/make_figures.py drew: run it again")
    recorded = {str((REPO / n).relative_to(DOCS)) for n in manifest["sha256"] if (REPO / n).is_relative_to(DOCS)}
    figures = {f for f in documentation_files() if f.endswith(".png")}
    assert figures <= recorded, figures - recorded


def test_the_figures_show_what_the_fmu_computes(conveyor):
    """The numbers the figures were drawn from agree with fresh runs."""
    import conveyor_cases as cc

    manifest = json.loads(MANIFEST.read_text())
    for case in ("empty_clean", "full_dirty"):
        result = conveyor.simulate(case, 1)
        fresh = cc.summarize(result, conveyor.case_parameters(case, 1))
        drawn = manifest["paper"][cc.run_name(1, case)]
        for key, value in fresh.items():
            if drawn[key] is None:
                assert not np.isfinite(value), key
            else:
                assert value == pytest.approx(drawn[key], rel=1e-6, abs=1e-9), (case, key)


def test_the_cross_kinematics_figure_is_what_the_fmu_outputs(conveyor, variables):
    """The kinematics come from the Rust example; the FMU's outputs i3 and
    beta at the same driver angles must be the same."""
    start = {v["name"]: float(v["start"]) for v in variables if v["start"] is not None}
    k = {name: np.array(values) for name, values in json.loads(MANIFEST.read_text())["cross_kinematics"].items()}
    result = conveyor.simulate("empty_clean", 1)
    theta = start["alpha0"] + start["i13"] * result["phi1"]
    assert np.all(np.diff(theta) >= 0)
    inside = (k["theta"] > theta[0]) & (k["theta"] < theta[-1])
    assert inside.sum() >= 5, "the FMU run covers too little of the revolution"
    assert set(k["engaged"][inside]) == {0.0, 1.0}, "the run should cover an engagement and a dwell"
    for name in ("i3", "beta"):
        fmu = np.interp(k["theta"][inside], theta, result[name])
        assert np.allclose(fmu, k[name][inside], atol=2e-3), name
    # Over a revolution: i3 reaches 1/(mu - 1) in each engagement and is 0 in each dwell.
    mu = 1.0 / np.sin(np.pi / start["n_slots"])
    assert max(k["i3"]) == pytest.approx(1.0 / (mu - 1.0), rel=1e-3)
    assert np.all(np.array(k["i3"])[np.array(k["engaged"]) == 0] == 0)
    assert k["beta"][-1] - k["beta"][0] == pytest.approx(start["n_rollers"] * 2 * np.pi / start["n_slots"])


# --- the FMUs: icons, documentation, size ---------------------------------------------------


def test_both_fmus_carry_the_icon_where_their_standard_puts_it(fmu_path):
    from PIL import Image

    places = {fmu_path: ["model.png"],
              fmu_path.with_name(fmu_path.stem + "-fmi3.fmu"): ["terminalsAndIcons/icon.png",
                                                                "terminalsAndIcons/icon.svg"]}
    pngs = []
    for path, names in places.items():
        with zipfile.ZipFile(path) as z:
            listed = set(z.namelist())
            for name in names:
                assert name in listed, (path.name, name)
            pngs.append(z.read(names[0]))
            if len(names) > 1:
                svg = ET.fromstring(z.read(names[1]))
                assert svg.tag.endswith("svg")
            for name in ("documentation/index.html", "documentation/diagram.svg", "documentation/diagram.png"):
                assert name in listed, (path.name, name)
            assert "model.png" not in listed or names == ["model.png"]
    assert pngs[0] == pngs[1], "the two FMUs show different icons"
    image = Image.open(io.BytesIO(pngs[0]))
    assert image.format == "PNG" and image.size[0] == image.size[1] >= 100


def test_both_fmus_stay_small(fmu_path):
    for path in (fmu_path, fmu_path.with_name(fmu_path.stem + "-fmi3.fmu")):
        assert path.stat().st_size < 2_000_000, path
        with zipfile.ZipFile(path) as z:
            documentation = sum(i.compress_size for i in z.infolist() if i.filename.startswith("documentation/"))
        assert documentation < 1_000_000, documentation


def test_a_line_goes_below_zero_only_as_far_as_the_page_says(conveyor, variables, page):
    """2.4: under suction p >= -q·|omega1|/G_cav; 2.8: about -10 kPa under the crank."""
    start = {v["name"]: float(v["start"]) for v in variables if v["start"] is not None}
    q = start["V_G"] / (2 * np.pi)
    result = conveyor.simulate("full_dirty", 1, stop_time=12.0,
                               start_values={"valve_command": 0.0, "M_hand": 40.0})
    p = np.minimum(result["p1"], result["p2"])
    bound = -q * np.abs(result["omega1"]) / start["G_cav"]
    assert p.min() < -1e3, "the crank should draw a line below 0 Pa"
    assert np.all(p >= 1.02 * bound - 10.0), float(np.min(p - bound))
    text = " ".join(page.sections["2.8"].split())
    stated = re.search(r"below 0 Pa \(≈ −(\d+) kPa while cranking; about −(\d+) kPa in the first ([\d.]+) s", text)
    assert stated, "2.8 no longer states the crank's suction"
    cranking, first, within = (float(g) for g in stated.groups())
    assert p[result["time"] > 1.0].min() == pytest.approx(-1e3 * cranking, rel=0.1)
    assert p.min() == pytest.approx(-1e3 * first, rel=0.05)
    assert result["time"][p.argmin()] < within


def test_the_loading_cycle_figure_is_the_cycle_the_script_runs(fmu_path):
    import loading_cycle

    drawn = json.loads(MANIFEST.read_text())["loading_cycle"]
    cycle = loading_cycle.run(fmu_path)
    assert [label for label, _, _ in cycle["phases"]] == [label for label, _, _ in drawn["phases"]]
    for (_, t0, t1), (_, d0, d1) in zip(cycle["phases"], drawn["phases"]):
        assert (t0, t1) == pytest.approx((d0, d1), rel=1e-9, abs=1e-9)
    assert cycle["data"]["x_conv"][-1] == pytest.approx(drawn["x_end_m"], rel=1e-9, abs=1e-12)
    assert int(cycle["data"]["passes"][-1]) == drawn["passes_end"]


def test_the_captions_state_what_the_figures_show(page):
    drawn = json.loads(MANIFEST.read_text())["paper"]
    text = " ".join(page.sections["1.3"].split())
    pitch = float(re.search(r"indexes exactly one pitch \(([\d.]+) m\)", text).group(1))
    peak = float(re.search(r"pressure peak of about ([\d.]+) MPa at the start", text).group(1))
    for run in drawn.values():
        assert run["x_end_m"] == pytest.approx(pitch, abs=5e-5)
        assert run["p1_max_Pa"] * 1e-6 == pytest.approx(peak, abs=0.1)
    end = {case: drawn[f"dof1_{case}"]["t_pass_end_s"] for case in ("empty_clean", "empty_dirty", "full_clean",
                                                                    "full_dirty")}
    assert "the later the pass ends" in text
    assert end["empty_clean"] < end["full_clean"] < end["full_dirty"]
    assert end["empty_clean"] < end["empty_dirty"] < end["full_dirty"]


def test_the_log_categories_are_the_model_descriptions(page):
    declared = [c.get("name") for c in ET.parse(XML).getroot().find("LogCategories")]
    item = next(i for i in page.items if i.startswith("Log categories:"))
    named = re.findall(r"\blog[A-Z]\w+", item)
    assert sorted(named) == sorted(declared), (named, declared)
    readme = re.search(r"Log categories: (.+?)\.", " ".join(README.read_text().split())).group(1)
    assert sorted(re.findall(r"\blog[A-Z]\w+", readme)) == sorted(declared)


def test_the_load_cases_table_is_the_ssp_parameter_sets(page):
    rows = {r[0]: r[1:] for r in page.rows if len(r) == 5 and (REPO / "scripts" / "ssp" / f"{r[0]}.ssv").is_file()}
    files = sorted((REPO / "scripts" / "ssp").glob("*.ssv"))
    assert sorted(rows) == sorted(p.stem for p in files)
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    for path in files:
        values = {p.get("name"): float(p.find("ssv:Real", ns).get("value"))
                  for p in ET.parse(path).getroot().iterfind(".//ssv:Parameter", ns)}
        m, f_n, f, f_f = rows[path.stem]
        assert float(m) == values["m_conveyor"] and float(f_n) == values["F_N"], path.stem
        numerator, denominator = (float(x) for x in f.split("/"))
        assert numerator / denominator == pytest.approx(values["f"], rel=1e-12), path.stem
        assert float(f_f) == pytest.approx(values["f"] * values["F_N"], rel=1e-12), path.stem
