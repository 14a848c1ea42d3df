#!/usr/bin/env python3
"""Package the ShellConveyor FMU and its load cases as an SSP 1.0 archive.

Writes dist/ShellConveyor.ssp, a zip with

  SystemStructure.ssd        default variant: load case empty_clean
  empty_dirty.ssd            variant: load case empty_dirty
  full_clean.ssd             variant: load case full_clean
  full_dirty.ssd             variant: load case full_dirty
  resources/ShellConveyor.fmu
  resources/<case>.ssv       the four parameter sets (copied from scripts/ssp/)

Each SSD holds one system with the FMU as its single component; the
component's ParameterBinding references resources/<case>.ssv. The system's
input connector valve_command is connected to the FMU's input. The name
attribute of every root SSD is the load case, so a tool that supports SSP
variants offers the four cases by name; a tool that does not (for example
fmpy's read_ssd, which opens SystemStructure.ssd only) sees the default
case.

Why variants and not four ParameterBindings in one SSD: SSP 1.0 applies
*all* parameter bindings of an element, later ones overriding earlier ones
(SystemStructureDescription.xsd, TParameterBindings), so four bindings on
one component would always give the last case. The standard's way to offer
alternatives is several SSD files at the root of the archive, with
SystemStructure.ssd as the default variant.

The .ssv files under scripts/ssp/ are the source of the load cases (values
of model documentation §5); this script only checks that they parse, copies them, and
writes the SSDs. Connector types and units come from the FMU's
modelDescription.xml, so the SSDs cannot drift from the FMU.

Usage: .venv/bin/python scripts/make_ssp.py [--fmu dist/ShellConveyor.fmu]
           [--ssv-dir scripts/ssp] [--out dist/ShellConveyor.ssp]
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FMU = REPO_ROOT / "dist" / "ShellConveyor.fmu"
DEFAULT_SSV_DIR = REPO_ROOT / "scripts" / "ssp"
DEFAULT_OUT = REPO_ROOT / "dist" / "ShellConveyor.ssp"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

# Load cases in the order of model documentation §5; the first is the default variant.
CASES = ("empty_clean", "empty_dirty", "full_clean", "full_dirty")
DEFAULT_CASE = CASES[0]

FMU_IN_SSP = "resources/ShellConveyor.fmu"
COMPONENT = "ShellConveyor"
SYSTEM = "ShellConveyorSystem"

# FMU variables exposed as connectors of the component: the input, the
# outputs a user looks at first, and the parameters the load cases set.
CONNECTORS = ("valve_command", "x_conv", "v_conv", "omega1", "p1", "p2", "valve_opening",
              "engaged", "passes", "dof", "m_conveyor", "F_N", "f")

# Fixed timestamp: the archive's bytes depend only on its contents.
ZIP_DATE = (2024, 1, 1, 0, 0, 0)


def q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def read_fmu_description(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def fmu_variables(md: ET.Element) -> dict:
    """name -> (causality, type tag, unit or None) of the FMU's variables."""
    out = {}
    for sv in md.iter("ScalarVariable"):
        typ = next(iter(sv))
        out[sv.get("name")] = (sv.get("causality", "local"), typ.tag, typ.get("unit"))
    return out


def fmu_units(md: ET.Element) -> dict:
    """unit name -> base-unit exponents (dict) from the FMU's UnitDefinitions."""
    units = {}
    for u in md.iterfind("UnitDefinitions/Unit"):
        bu = u.find("BaseUnit")
        units[u.get("name")] = dict(bu.attrib) if bu is not None else {}
    return units


def check_ssv(path: Path, case: str, variables: dict) -> None:
    """The parameter set parses, is named after its case and sets FMU parameters or inputs."""
    root = ET.parse(path).getroot()
    if root.tag != q("ssv", "ParameterSet") or root.get("name") != case:
        raise SystemExit(f"{path}: not an ssv:ParameterSet named {case!r}")
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        # Parameters, and start values of inputs (F_N, the normal force).
        if name not in variables or variables[name][0] not in ("parameter", "input"):
            raise SystemExit(f"{path}: {name!r} is not a parameter or input of the FMU")


def build_ssd(case: str, variables: dict, units: dict, md: ET.Element) -> bytes:
    root = ET.Element(q("ssd", "SystemStructureDescription"), {
        "version": "1.0",
        "name": case,
        "description": f"ShellConveyor FMU with load case {case} (model documentation §5)"
                       + (" - default variant" if case == DEFAULT_CASE else ""),
        "generationTool": "shell_conveyor scripts/make_ssp.py",
    })
    system = ET.SubElement(root, q("ssd", "System"), {
        "name": SYSTEM,
        "description": "Hydraulic drive of a shell conveyor with a Maltese cross",
    })
    # The valve command is the system's input: a controller (or a tool's
    # input signal) connects to it; the connection passes it to the FMU.
    sys_conns = ET.SubElement(system, q("ssd", "Connectors"))
    c = ET.SubElement(sys_conns, q("ssd", "Connector"), {"name": "valve_command", "kind": "input"})
    ET.SubElement(c, q("ssc", "Real"), {"unit": variables["valve_command"][2]})
    elements = ET.SubElement(system, q("ssd", "Elements"))
    comp = ET.SubElement(elements, q("ssd", "Component"), {
        "name": COMPONENT,
        "type": "application/x-fmu-sharedlibrary",
        "source": FMU_IN_SSP,
        "implementation": "CoSimulation",
    })
    connectors = ET.SubElement(comp, q("ssd", "Connectors"))
    used_units = []
    for name in CONNECTORS:
        causality, typ, unit = variables[name]
        kind = {"input": "input", "output": "output", "parameter": "parameter",
                "calculatedParameter": "calculatedParameter"}[causality]
        c = ET.SubElement(connectors, q("ssd", "Connector"), {"name": name, "kind": kind})
        attrs = {}
        if typ == "Real" and unit is not None:
            attrs["unit"] = unit
            if unit not in used_units:
                used_units.append(unit)
        ET.SubElement(c, q("ssc", typ), attrs)
    bindings = ET.SubElement(comp, q("ssd", "ParameterBindings"))
    ET.SubElement(bindings, q("ssd", "ParameterBinding"), {
        "description": f"load case {case}",
        "type": "application/x-ssp-parameter-set",
        "source": f"resources/{case}.ssv",
    })
    connections = ET.SubElement(system, q("ssd", "Connections"))
    ET.SubElement(connections, q("ssd", "Connection"), {
        "startConnector": "valve_command", "endElement": COMPONENT, "endConnector": "valve_command"})
    # Units of the connectors, with the FMU's base units.
    units_el = ET.SubElement(root, q("ssd", "Units"))
    for unit in used_units:
        u = ET.SubElement(units_el, q("ssc", "Unit"), {"name": unit})
        ET.SubElement(u, q("ssc", "BaseUnit"), units[unit])
    de = md.find("DefaultExperiment")
    exp = {}
    if de is not None:
        for key in ("startTime", "stopTime"):
            if de.get(key) is not None:
                exp[key] = de.get(key)
    ET.SubElement(root, q("ssd", "DefaultExperiment"), exp)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def ssd_filename(case: str) -> str:
    return "SystemStructure.ssd" if case == DEFAULT_CASE else f"{case}.ssd"


def make_ssp(fmu: Path, ssv_dir: Path, out: Path) -> Path:
    if not fmu.is_file():
        raise SystemExit(f"FMU not found: {fmu} (build it with `bash scripts/build_fmu.sh`)")
    md = read_fmu_description(fmu)
    variables, units = fmu_variables(md), fmu_units(md)
    for case in CASES:
        check_ssv(ssv_dir / f"{case}.ssv", case, variables)

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")

    def add(z, arcname, data, compress=zipfile.ZIP_DEFLATED):
        info = zipfile.ZipInfo(arcname, date_time=ZIP_DATE)
        info.compress_type = compress
        info.external_attr = 0o644 << 16
        z.writestr(info, data)

    with zipfile.ZipFile(tmp, "w") as z:
        for case in CASES:
            add(z, ssd_filename(case), build_ssd(case, variables, units, md))
        add(z, FMU_IN_SSP, fmu.read_bytes(), zipfile.ZIP_STORED)  # already compressed
        for case in CASES:
            add(z, f"resources/{case}.ssv", (ssv_dir / f"{case}.ssv").read_bytes())
    tmp.replace(out)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help="the FMU (default dist/ShellConveyor.fmu)")
    ap.add_argument("--ssv-dir", type=Path, default=DEFAULT_SSV_DIR,
                    help="directory of the <case>.ssv files (default scripts/ssp)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the SSP (default dist/ShellConveyor.ssp)")
    args = ap.parse_args(argv)
    out = make_ssp(args.fmu, args.ssv_dir, args.out)
    with zipfile.ZipFile(out) as z:
        names = z.namelist()
    print(f"wrote {out}:")
    for n in names:
        print(f"  {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
