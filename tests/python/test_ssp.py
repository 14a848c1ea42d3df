"""The load cases as SSP 1.0 parameter sets and the SSP archive (scripts/make_ssp.py).

The .ssv files under scripts/ssp/ are checked against the FMU they
parametrise (names, units, values), the archive is built into a temporary
directory and its SSDs are checked with xml.etree and read with fmpy's SSP
reader; finally a load case picked by name from the archive is simulated.
"""

from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

REPO_ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO_ROOT / "scripts"))

import conveyor_cases as cc  # noqa: E402
import make_ssp  # noqa: E402

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS}

SSV_DIR = REPO_ROOT / "scripts" / "ssp"
CASES = ("empty_clean", "empty_dirty", "full_clean", "full_dirty")
# model documentation §5: F_f = f*F_N of each case [N]
FRICTION = {"empty_clean": 100.0, "empty_dirty": 1063.0, "full_clean": 400.0, "full_dirty": 4250.0}
FMU_IN_SSP = "resources/ShellConveyor.fmu"


def ns_of(tag: str) -> str:
    return tag[1:].split("}")[0] if tag.startswith("{") else ""


# --- the FMU's model description --------------------------------------------------

@pytest.fixture(scope="module")
def fmu_md(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = {}
    for sv in root.iter("ScalarVariable"):
        typ = next(iter(sv))
        variables[sv.get("name")] = {
            "causality": sv.get("causality", "local"),
            "variability": sv.get("variability", "continuous"),
            "initial": sv.get("initial"),
            "type": typ.tag,
            "unit": typ.get("unit"),
            "start": typ.get("start"),
        }
    units = {}
    for u in root.iterfind("UnitDefinitions/Unit"):
        bu = u.find("BaseUnit")
        units[u.get("name")] = {k: int(v) for k, v in (bu.attrib.items() if bu is not None else [])}
    return {"variables": variables, "units": units}


def base_units(unit_el) -> dict:
    bu = unit_el.find("ssc:BaseUnit", NS)
    assert bu is not None, f"unit {unit_el.get('name')} has no ssc:BaseUnit"
    return {k: int(v) for k, v in bu.attrib.items() if int(v) != 0}


def clean(exps: dict) -> dict:
    return {k: v for k, v in exps.items() if v != 0}


def parse_ssv(root) -> dict:
    """name -> (value, unit) of a parsed ssv:ParameterSet."""
    out = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        reals = p.findall("ssv:Real", NS)
        assert len(reals) == 1 and len(list(p)) == 1, f"{p.get('name')}: expected one ssv:Real"
        out[p.get("name")] = (float(reals[0].get("value")), reals[0].get("unit"))
    return out


# --- the .ssv sources ---------------------------------------------------------------

@pytest.mark.parametrize("case", CASES)
def test_ssv_file(case, fmu_md):
    path = SSV_DIR / f"{case}.ssv"
    root = ET.parse(path).getroot()
    assert root.tag == f"{{{SSV_NS}}}ParameterSet"
    assert root.get("version") == "1.0"
    assert root.get("name") == case
    for el in root.iter():
        assert ns_of(el.tag) in (SSV_NS, SSC_NS), f"{el.tag} is not in an SSP 1.0 namespace"

    params = parse_ssv(root)
    assert set(params) == {"m_conveyor", "F_N", "f"}
    ssv_units = {u.get("name"): u for u in root.iterfind("ssv:Units/ssc:Unit", NS)}
    variables, units = fmu_md["variables"], fmu_md["units"]
    for name, (value, unit) in params.items():
        assert name in variables, f"{name} is not a variable of the FMU"
        v = variables[name]
        # a load case sets parameters and the start values of inputs (F_N)
        assert v["causality"] in ("parameter", "input") and v["type"] == "Real", (name, v)
        if v["causality"] == "parameter":
            assert v["variability"] in ("fixed", "tunable") and v["initial"] in (None, "exact", "approx")
        else:
            assert v["variability"] == "continuous" and v["initial"] is None
        assert math.isfinite(value), (name, value)
        assert unit is not None and unit in units, f"{name}: unit {unit!r} not in the FMU's UnitDefinitions"
        assert unit == v["unit"], f"{name}: unit {unit!r}, the FMU declares {v['unit']!r}"
        # the .ssv defines the unit it uses, with the FMU's base units
        assert unit in ssv_units, f"{name}: unit {unit!r} not defined in the .ssv's Units"
        assert base_units(ssv_units[unit]) == clean(units[unit])
    assert params["m_conveyor"][0] > 0 and params["F_N"][0] > 0 and params["f"][0] > 0

    # The values of model documentation §5 (the table conveyor_cases.py holds as well).
    for name, value in cc.LOAD_CASES[case].items():
        assert params[name][0] == value, (name, params[name][0], value)
    assert params["f"][0] * params["F_N"][0] == pytest.approx(FRICTION[case], rel=1e-13)


@pytest.mark.parametrize("case", CASES)
def test_ssv_validates_against_ssp_schema(case):
    """fmpy ships the SSP 1.0 schemas; read_ssv validates with them."""
    from fmpy.ssp.ssd import read_ssv
    ps = read_ssv(str(SSV_DIR / f"{case}.ssv"), validate=True)
    assert ps.name == case
    assert {p.name: float(p.value) for p in ps.parameters} == cc.LOAD_CASES[case]


def test_full_case_has_four_times_the_empty_mass():
    m = {c: parse_ssv(ET.parse(SSV_DIR / f"{c}.ssv").getroot())["m_conveyor"][0] for c in CASES}
    assert m["full_clean"] == m["full_dirty"] == 4 * m["empty_clean"] == 4 * m["empty_dirty"]


# --- the archive -----------------------------------------------------------------

@pytest.fixture(scope="module")
def ssp(tmp_path_factory, fmu_path):
    out = tmp_path_factory.mktemp("ssp") / "ShellConveyor.ssp"
    assert make_ssp.main(["--fmu", str(fmu_path), "--ssv-dir", str(SSV_DIR), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def root_ssds(ssp):
    """file name -> parsed root element, for every .ssd at the archive's root."""
    with zipfile.ZipFile(ssp) as z:
        return {n: ET.fromstring(z.read(n)) for n in z.namelist() if "/" not in n and n.endswith(".ssd")}


def test_archive_layout(ssp, fmu_path):
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        assert z.testzip() is None
        assert "SystemStructure.ssd" in names
        assert FMU_IN_SSP in names
        assert z.read(FMU_IN_SSP) == Path(fmu_path).read_bytes()
        for case in CASES:
            assert z.read(f"resources/{case}.ssv") == (SSV_DIR / f"{case}.ssv").read_bytes()
    # nothing outside the root .ssd files and resources/
    for n in names:
        assert n.startswith("resources/") or ("/" not in n and n.endswith(".ssd")), n


def test_ssd_files(ssp, root_ssds, fmu_md):
    variables, fmu_units = fmu_md["variables"], fmu_md["units"]
    with zipfile.ZipFile(ssp) as z:
        members = set(z.namelist())
        ssv_names = {f"resources/{c}.ssv": ET.fromstring(z.read(f"resources/{c}.ssv")).get("name")
                     for c in CASES}
    names, sources = [], []
    for fname, root in root_ssds.items():
        assert root.tag == f"{{{SSD_NS}}}SystemStructureDescription", fname
        assert root.get("version") == "1.0"
        for el in root.iter():
            assert ns_of(el.tag) in (SSD_NS, SSC_NS), f"{fname}: {el.tag} not in an SSP 1.0 namespace"
        names.append(root.get("name"))
        ssd_units = {u.get("name"): base_units(u) for u in root.iterfind("ssd:Units/ssc:Unit", NS)}

        system = root.find("ssd:System", NS)
        assert system is not None
        comps = system.findall("ssd:Elements/ssd:Component", NS)
        assert len(comps) == 1
        comp = comps[0]
        assert comp.get("source") == FMU_IN_SSP and FMU_IN_SSP in members
        assert comp.get("type", "application/x-fmu-sharedlibrary") == "application/x-fmu-sharedlibrary"
        assert comp.get("implementation") in (None, "any", "CoSimulation")

        kinds = {"input": "input", "output": "output", "parameter": "parameter",
                 "calculatedParameter": "calculatedParameter"}
        for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
            name = c.get("name")
            assert name in variables, f"{fname}: connector {name} is not an FMU variable"
            v = variables[name]
            assert c.get("kind") == kinds[v["causality"]], (name, c.get("kind"), v["causality"])
            typ = list(c)
            assert len(typ) == 1 and typ[0].tag == f"{{{SSC_NS}}}{v['type']}", (name, typ)
            unit = typ[0].get("unit")
            if unit is not None:
                assert unit == v["unit"], (name, unit, v["unit"])
                assert unit in fmu_units and unit in ssd_units, (name, unit)
                assert ssd_units[unit] == clean(fmu_units[unit])

        # Nothing a master would drive with 0: no system connectors, no input
        # connectors (valve_command keeps its start 1, F_N comes from the
        # binding), and no connection (the one component has nothing to connect).
        assert system.find("ssd:Connectors", NS) is None, f"{fname}: system connectors"
        kinds_here = [c.get("kind") for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS)]
        assert "input" not in kinds_here, f"{fname}: an input connector nothing drives"
        assert set(kinds_here) == {"output"}, kinds_here
        assert system.find("ssd:Connections", NS) is None
        assert variables["valve_command"]["start"] is not None and float(variables["valve_command"]["start"]) == 1.0

        bindings = comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
        assert len(bindings) == 1, f"{fname}: one binding per variant (SSP applies all bindings)"
        b = bindings[0]
        assert b.get("type", "application/x-ssp-parameter-set") == "application/x-ssp-parameter-set"
        assert b.get("sourceBase", "SSD") == "SSD"
        src = b.get("source")
        assert src in members, f"{fname}: binding source {src} missing"
        assert ssv_names[src] == root.get("name"), f"{fname}: named {root.get('name')} but binds {src}"
        sources.append(src)
    # one variant per load case, names unique, SystemStructure.ssd the default
    assert sorted(names) == sorted(CASES) and len(set(names)) == len(names)
    assert root_ssds["SystemStructure.ssd"].get("name") == "empty_clean"
    assert sorted(sources) == sorted(f"resources/{c}.ssv" for c in CASES)


def test_fmpy_reads_the_ssp(ssp):
    """fmpy 0.3.32: read_ssd opens SystemStructure.ssd (schema-validated) and its bindings.

    read_ssd has no notion of variants (it always opens SystemStructure.ssd),
    so the other root SSDs are read with fmpy's own building blocks
    (validate_tree + handle_system) on the variant's XML.
    """
    from lxml import etree
    from fmpy.ssp.ssd import Component, handle_system, ns, read_ssd, validate_tree

    ssd = read_ssd(str(ssp), validate=True)
    assert ssd.name == "empty_clean" and ssd.version == "1.0"
    (comp,) = [e for e in ssd.system.elements if isinstance(e, Component)]
    assert comp.source == FMU_IN_SSP
    (binding,) = comp.parameterBindings
    (pset,) = binding.parameterValues
    assert {p.name: float(p.value) for p in pset.parameters} == cc.LOAD_CASES["empty_clean"]

    with zipfile.ZipFile(ssp) as z:
        variants = [n for n in z.namelist() if "/" not in n and n.endswith(".ssd")]
        for n in variants:
            root = etree.fromstring(z.read(n))
            validate_tree(root, "SystemStructureDescription.xsd")
            system = handle_system(root.find("ssd:System", namespaces=ns), filename=str(ssp))
            (c,) = system.elements
            (b,) = c.parameterBindings
            (ps,) = b.parameterValues
            assert {p.name: float(p.value) for p in ps.parameters} == cc.LOAD_CASES[root.get("name")]


# --- a load case picked by name from the archive -------------------------------------

def case_values_from_ssp(ssp: Path, case: str) -> dict:
    """Parameter values of the variant named `case`: its SSD, its binding, its .ssv."""
    with zipfile.ZipFile(ssp) as z:
        for n in z.namelist():
            if "/" in n or not n.endswith(".ssd"):
                continue
            root = ET.fromstring(z.read(n))
            if root.get("name") != case:
                continue
            b = root.find("ssd:System/ssd:Elements/ssd:Component/ssd:ParameterBindings/ssd:ParameterBinding", NS)
            ssv = ET.fromstring(z.read(b.get("source")))
            return {name: value for name, (value, _unit) in parse_ssv(ssv).items()}
    raise KeyError(case)


@pytest.fixture(scope="module")
def fmu_from_ssp(ssp, tmp_path_factory):
    d = tmp_path_factory.mktemp("ssp_fmu")
    with zipfile.ZipFile(ssp) as z:
        z.extract(FMU_IN_SSP, d)
    return d / FMU_IN_SSP


def run_case(fmu: Path, values: dict, dof: int):
    return simulate_fmu(str(fmu), start_time=0.0, stop_time=4.0, step_size=1e-3, output_interval=1e-3,
                        start_values={**values, "dof": dof, "valve_command": 1.0},
                        output=["x_conv", "p1", "F_f", "x_step", "passes"])


@pytest.mark.parametrize("dof", (1, 2))
def test_full_dirty_from_ssp(ssp, fmu_from_ssp, dof):
    full = case_values_from_ssp(ssp, "full_dirty")
    empty = case_values_from_ssp(ssp, "empty_clean")
    assert full == cc.LOAD_CASES["full_dirty"]
    rf = run_case(fmu_from_ssp, full, dof)
    re_ = run_case(fmu_from_ssp, empty, dof)
    assert rf["time"][-1] == pytest.approx(4.0)
    assert rf["F_f"][-1] == pytest.approx(4250.0, rel=1e-12)   # the values did reach the FMU
    assert re_["F_f"][-1] == pytest.approx(100.0, rel=1e-12)
    x_step = rf["x_step"][-1]
    assert abs(rf["x_conv"][-1] - x_step) < 1e-6, rf["x_conv"][-1]
    assert rf["passes"][-1] == 1
    assert np.max(rf["p1"]) > np.max(re_["p1"]), (np.max(rf["p1"]), np.max(re_["p1"]))


def test_select_variant(ssp, root_ssds, tmp_path):
    """A tool without variant support gets a copy whose default is the case asked for."""
    out = make_ssp.select_variant(ssp, "full_dirty", tmp_path / "full_dirty.ssp")
    with zipfile.ZipFile(ssp) as a, zipfile.ZipFile(out) as b:
        assert b.testzip() is None
        assert b.read("SystemStructure.ssd") == a.read("full_dirty.ssd")
        assert b.read("empty_clean.ssd") == a.read("SystemStructure.ssd")
        assert "full_dirty.ssd" not in b.namelist()
        others = [n for n in a.namelist() if not n.endswith(".ssd")]
        assert others and all(a.read(n) == b.read(n) for n in others)
        assert len(b.namelist()) == len(a.namelist())
    assert make_ssp.variant_names(out)["SystemStructure.ssd"] == "full_dirty"
    assert sorted(make_ssp.variant_names(out).values()) == sorted(CASES)
    from fmpy.ssp.ssd import read_ssd
    ssd = read_ssd(str(out), validate=True)
    (comp,) = ssd.system.elements
    (ps,) = comp.parameterBindings[0].parameterValues
    assert {p.name: float(p.value) for p in ps.parameters} == cc.LOAD_CASES["full_dirty"]
    with pytest.raises(SystemExit):
        make_ssp.select_variant(ssp, "half_full", tmp_path / "x.ssp")


def test_build_ssd_refuses_inputs_nothing_drives(fmu_path):
    """An input is a connector only where a connection drives it; connections join components."""
    fmu = make_ssp.Fmu(fmu_path)
    comp = make_ssp.Component("A", fmu, ("x_conv",))
    with pytest.raises(SystemExit):
        make_ssp.build_ssd("t", "", [make_ssp.Component("A", fmu, ("valve_command",))], [], {})
    with pytest.raises(SystemExit):  # from the system (no startElement)
        make_ssp.build_ssd("t", "", [comp], [make_ssp.Connection("", "valve_command", "A", "valve_command")], {})
    # a driven input becomes a connector of kind input
    b = make_ssp.Component("B", fmu, ())
    ssd = ET.fromstring(make_ssp.build_ssd("t", "", [comp, b], [make_ssp.Connection("A", "x_conv", "B", "F_N")], {}))
    kinds = {(c.get("name"), c.get("kind")) for c in ssd.iterfind(".//ssd:Component[@name='B']//ssd:Connector", NS)}
    assert kinds == {("F_N", "input")}


def test_standard_prefixes(ssp):
    """Every element carries the prefix the SSP 1.0 schemas use (ssd:, ssc:, ssv:).

    Namespace-aware readers do not care; readers that match prefixed tag
    names literally (Ecos) find nothing otherwise.
    """
    import re
    with zipfile.ZipFile(ssp) as z:
        for n in z.namelist():
            if n.endswith((".ssd", ".ssv")):
                tags = set(re.findall(r"<(?![?!])/?([\w.:-]+)", z.read(n).decode()))
                want = {"ssd", "ssc"} if n.endswith(".ssd") else {"ssv", "ssc"}
                assert tags and {t.split(":")[0] for t in tags if ":" in t} <= want, (n, tags)
                assert all(":" in t for t in tags), (n, tags)


def test_readme_load_case_table():
    """The README's table of load cases says what scripts/ssp/*.ssv and the default variant say."""
    text = (REPO_ROOT / "README.md").read_text()
    section = text[text.index("### Load cases"):]
    header, rows = None, {}
    for line in section.splitlines():
        if not line.startswith("|"):
            if rows:
                break
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if header is None:
            header = cells
        elif cells[0].startswith("`"):
            rows[cells[0].split("`")[1]] = (cells[0], dict(zip(header, cells)))
    assert list(rows) == list(CASES), list(rows)
    columns = {"m_conveyor": "`m_conveyor` [kg]", "F_N": "`F_N` [N]", "f": "`f` [1]"}
    for case, (label, row) in rows.items():
        ssv = parse_ssv(ET.parse(SSV_DIR / f"{case}.ssv").getroot())
        assert set(ssv) == set(columns)
        for name, col in columns.items():
            assert float(row[col]) == ssv[name][0], (case, name, row[col], ssv[name][0])
            assert columns[name].endswith(f"[{ssv[name][1]}]"), (name, ssv[name][1])
        assert float(row["f·F_N [N]"]) == pytest.approx(ssv["f"][0] * ssv["F_N"][0], rel=1e-12)
        conveyor, guides = case.split("_")
        assert row["conveyor, guides"] == f"{conveyor}, {guides}"
        assert ("(default)" in label) == (case == make_ssp.DEFAULT_CASE)


# --- dist/LoadingCycle.ssp: the conveyor and the valve controller -------------------------

@pytest.fixture(scope="module")
def cycle_ssp(tmp_path_factory, fmu_path, controller_path):
    out = tmp_path_factory.mktemp("cycle") / "LoadingCycle.ssp"
    assert make_ssp.main(["--system", "LoadingCycle", "--fmu", str(fmu_path), "--controller", str(controller_path),
                          "--ssv-dir", str(SSV_DIR), "--out", str(out)]) == 0
    return out


def fmu_variables(fmu: Path) -> dict:
    """name -> (causality, type tag, start)."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return {sv.get("name"): (sv.get("causality", "local"), next(iter(sv)).tag, next(iter(sv)).get("start"))
            for sv in root.iter("ScalarVariable")}


def test_loading_cycle_archive(cycle_ssp, fmu_path, controller_path):
    """Both FMUs as they are, the four parameter sets, one SSD per case."""
    with zipfile.ZipFile(cycle_ssp) as z:
        assert z.testzip() is None
        assert z.read(FMU_IN_SSP) == Path(fmu_path).read_bytes()
        assert z.read("resources/ValveController.fmu") == Path(controller_path).read_bytes()
        for case in CASES:
            assert z.read(f"resources/{case}.ssv") == (SSV_DIR / f"{case}.ssv").read_bytes()
    assert make_ssp.variant_names(cycle_ssp) == {
        "SystemStructure.ssd": "empty_clean", **{f"{c}.ssd": c for c in CASES[1:]}}


def test_loading_cycle_ssds_close_the_loop_by_the_standard(cycle_ssp, fmu_path, controller_path):
    """Valid against the SSP 1.0 schemas; every connection joins an output of one
    component to an input of the other, of the same type; every input connector
    is driven by exactly one connection (no system connector, nothing a master
    would drive with 0); the controller's command drives the conveyor's valve,
    the conveyor's bed and lock the controller; the experiment is the controller's."""
    from lxml import etree
    from fmpy.ssp.ssd import validate_tree
    fmus = {"ShellConveyor": fmu_variables(fmu_path), "ValveController": fmu_variables(controller_path)}
    with zipfile.ZipFile(controller_path) as z:
        experiment = ET.fromstring(z.read("modelDescription.xml")).find("DefaultExperiment")
    with zipfile.ZipFile(cycle_ssp) as z:
        ssds = {n: z.read(n) for n in z.namelist() if "/" not in n and n.endswith(".ssd")}
    for fname, xml in ssds.items():
        validate_tree(etree.fromstring(xml), "SystemStructureDescription.xsd")
        root = ET.fromstring(xml)
        system = root.find("ssd:System", NS)
        assert system.find("ssd:Connectors", NS) is None, fname
        kinds = {}
        for comp in system.iterfind("ssd:Elements/ssd:Component", NS):
            for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
                causality, typ, _start = fmus[comp.get("name")][c.get("name")]
                assert c.get("kind") == causality and next(iter(c)).tag == f"{{{SSC_NS}}}{typ}", (fname, c.attrib)
                kinds[(comp.get("name"), c.get("name"))] = (causality, typ)
        links = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                 for c in system.iterfind("ssd:Connections/ssd:Connection", NS)]
        assert sorted(links) == sorted([
            ("ShellConveyor", "bed", "ValveController", "bed"),
            ("ShellConveyor", "locked", "ValveController", "locked"),
            ("ValveController", "valve_command", "ShellConveyor", "valve_command")]), fname
        for se, sc, ee, ec in links:
            assert se != ee and kinds[(se, sc)][0] == "output" and kinds[(ee, ec)][0] == "input", fname
            assert kinds[(se, sc)][1] == kinds[(ee, ec)][1], (fname, sc, ec)
        inputs = [k for k, (causality, _) in kinds.items() if causality == "input"]
        assert sorted(inputs) == sorted((ee, ec) for _, _, ee, ec in links), fname
        # The inputs left out keep their start values: the load case's F_N (bound), the unused bed request.
        assert ("ShellConveyor", "F_N") not in kinds and ("ValveController", "bed_request") not in kinds
        de = root.find("ssd:DefaultExperiment", NS)
        assert float(de.get("startTime")) == float(experiment.get("startTime"))
        assert float(de.get("stopTime")) == float(experiment.get("stopTime")) == 20.0
        (binding,) = system.findall("ssd:Elements/ssd:Component[@name='ShellConveyor']"
                                    "/ssd:ParameterBindings/ssd:ParameterBinding", NS)
        assert binding.get("source") == f"resources/{root.get('name')}.ssv"
        assert system.find("ssd:Elements/ssd:Component[@name='ValveController']/ssd:ParameterBindings", NS) is None


def test_build_ssd_refuses_a_wrong_wiring(fmu_path, controller_path):
    conveyor = make_ssp.Component("ShellConveyor", make_ssp.Fmu(fmu_path), make_ssp.CYCLE_OUTPUTS)
    controller = make_ssp.Component("ValveController", make_ssp.Fmu(controller_path), make_ssp.CONTROLLER_OUTPUTS)
    C = make_ssp.Connection
    good = list(make_ssp.CYCLE_CONNECTIONS)
    make_ssp.build_ssd("t", "", [conveyor, controller], good, {})
    for wrong in (
        C("ShellConveyor", "passes", "ValveController", "locked"),        # an Integer to a Boolean
        C("ShellConveyor", "passes", "ValveController", "bed"),           # bed driven twice
        C("ShellConveyor", "x_conv", "ValveController", "valve_command"), # ends at an output
        C("ShellConveyor", "x_conv", "ValveController", "no_such_input"),
    ):
        with pytest.raises(SystemExit):
            make_ssp.build_ssd("t", "", [conveyor, controller], good + [wrong], {})
