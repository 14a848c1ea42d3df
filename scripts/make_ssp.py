#!/usr/bin/env python3
"""Package the ShellConveyor FMU and its load cases as SSP 1.0 archives.

Writes dist/ShellConveyor.ssp (the conveyor alone, valve open) and
dist/LoadingCycle.ssp (the conveyor driven by the valve controller).

dist/ShellConveyor.ssp is a zip with

  SystemStructure.ssd        default variant: load case empty_clean
  empty_dirty.ssd            variant: load case empty_dirty
  full_clean.ssd             variant: load case full_clean
  full_dirty.ssd             variant: load case full_dirty
  resources/ShellConveyor.fmu
  resources/<case>.ssv       the four parameter sets (copied from scripts/ssp/)

Each SSD holds one system with the FMU as its single component and one
ParameterBinding of the component to resources/<case>.ssv (m_conveyor, f,
and the start value of the input F_N). The name attribute of every root SSD
is its load case.

Why variants and not four bindings in one SSD: SSP 1.0 applies *all*
parameter bindings of an element, later ones overriding earlier ones (SSD
section ParameterBindings), so four bindings on one component would always
give the last case. The standard's way to offer alternatives is several SSD
files at the root of the archive, SystemStructure.ssd being the default
variant; a tool without variant support must use the default. For such a
tool, select_variant() (CLI: --select CASE) writes a copy of an archive
with another case as its default.

Why the system has no input connector and the component no input
connectors: the standard leaves an unconnected FMU input at its start value
(valve_command 1: the valve open; F_N from the load case), but some masters
drive every declared input connector, connected or not, with 0. So a
component declares an input connector only where a connection drives it
(build_ssd refuses anything else), and a connection starts and ends at a
component. The outputs a user looks at are connectors; the parameters are
set by the binding, which needs no connector.

dist/LoadingCycle.ssp has the same four variants, each a system of two
components: ShellConveyor (bound to the load case as above) and
ValveController (dist/ValveController.fmu, on its start values: the
default stop-and-go program, 3 passes with 2 s pauses, sampled every
1 ms). Three connections close the loop, each from a component's output
to the other's input: ValveController.valve_command -> ShellConveyor.
valve_command, ShellConveyor.bed -> ValveController.bed, ShellConveyor.
locked -> ValveController.locked. The controller's input bed_request
(used by its bed-selection program only) is no connector: nothing drives
it, so it keeps its start value. The DefaultExperiment is the
controller's (0 to 20 s: the program shows itself within it).

The .ssv files under scripts/ssp/ are the source of the load cases (values
of model documentation §5); this script checks that they parse and set
parameters or inputs of the FMU, copies them, and writes the SSDs. Connector
types and units come from the FMU's modelDescription.xml, so the SSDs cannot
drift from the FMU.

Usage: .venv/bin/python scripts/make_ssp.py            (both archives into dist/)
       .venv/bin/python scripts/make_ssp.py [--system ShellConveyor|LoadingCycle]
           [--fmu dist/ShellConveyor.fmu] [--controller dist/ValveController.fmu]
           [--ssv-dir scripts/ssp] [--out dist/<system>.ssp]
       .venv/bin/python scripts/make_ssp.py --select full_dirty
           [--ssp dist/ShellConveyor.ssp] --out out/full_dirty.ssp
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
DIST = REPO_ROOT / "dist"
DEFAULT_FMU = DIST / "ShellConveyor.fmu"
DEFAULT_CONTROLLER = DIST / "ValveController.fmu"
DEFAULT_SSV_DIR = REPO_ROOT / "scripts" / "ssp"
DEFAULT_OUT = DIST / "ShellConveyor.ssp"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
# Some readers match the prefixed tag names literally: keep these prefixes.
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

# Load cases in the order of model documentation §5; the first is the default variant.
CASES = ("empty_clean", "empty_dirty", "full_clean", "full_dirty")
DEFAULT_CASE = CASES[0]
DEFAULT_SSD = "SystemStructure.ssd"

COMPONENT = "ShellConveyor"
CONTROLLER = "ValveController"
# (name, description) of each archive's system.
SYSTEM = ("ShellConveyorSystem", "Hydraulic drive of a shell conveyor with a Maltese cross")
CYCLE_SYSTEM = ("LoadingCycle", "The shell conveyor's loading program: the valve controller "
                                "stops the conveyor on each bed for a pause")

# Outputs exposed as connectors: what a user looks at first, and F_f = f*F_N,
# which shows that the load case reached the FMU.
OUTPUTS = ("x_conv", "v_conv", "omega1", "p1", "p2", "valve_opening", "engaged", "passes", "F_f")
# In the loading cycle also what the controller reads, and the controller's outputs.
CYCLE_OUTPUTS = OUTPUTS + ("bed", "locked")
CONTROLLER_OUTPUTS = ("valve_command", "passes_done", "stage", "target_bed")

# Fixed timestamp: the archive's bytes depend only on its contents.
ZIP_DATE = (2024, 1, 1, 0, 0, 0)


def q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


@dataclass
class Fmu:
    """An FMU on disk and what its model description says."""
    path: Path
    md: ET.Element = field(init=False, repr=False)

    def __post_init__(self):
        if not self.path.is_file():
            raise SystemExit(f"FMU not found: {self.path} (build it with `bash scripts/build_fmu.sh`)")
        with zipfile.ZipFile(self.path) as z:
            self.md = ET.fromstring(z.read("modelDescription.xml"))

    def variables(self) -> dict:
        """name -> (causality, type tag, unit or None)."""
        out = {}
        for sv in self.md.iter("ScalarVariable"):
            typ = next(iter(sv))
            out[sv.get("name")] = (sv.get("causality", "local"), typ.tag, typ.get("unit"))
        return out

    def units(self) -> dict:
        """unit name -> base-unit exponents."""
        units = {}
        for u in self.md.iterfind("UnitDefinitions/Unit"):
            bu = u.find("BaseUnit")
            units[u.get("name")] = dict(bu.attrib) if bu is not None else {}
        return units

    def start(self, name: str) -> str | None:
        """The start value of a variable, as the model description writes it."""
        for sv in self.md.iter("ScalarVariable"):
            if sv.get("name") == name:
                return next(iter(sv)).get("start")
        raise KeyError(name)

    def default_experiment(self) -> dict:
        de = self.md.find("DefaultExperiment")
        return {k: de.get(k) for k in ("startTime", "stopTime") if de is not None and de.get(k) is not None}


@dataclass
class Component:
    """An FMU in the system: its resource name, the outputs it exposes."""
    name: str
    fmu: Fmu
    outputs: tuple

    @property
    def source(self) -> str:
        return f"resources/{self.fmu.path.name}"


@dataclass(frozen=True)
class Connection:
    """From an output of one component to an input of another."""
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str


# The controller's loop: its command to the conveyor, the conveyor's bed and lock to it.
CYCLE_CONNECTIONS = (
    Connection(CONTROLLER, "valve_command", COMPONENT, "valve_command"),
    Connection(COMPONENT, "bed", CONTROLLER, "bed"),
    Connection(COMPONENT, "locked", CONTROLLER, "locked"),
)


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


def component_connectors(comp: Component, connections: list) -> list:
    """The connector names of a component: its outputs, and the inputs a connection drives."""
    variables = comp.fmu.variables()
    driven = [c.end_connector for c in connections if c.end_element == comp.name]
    for name in comp.outputs:
        if variables[name][0] != "output":
            raise SystemExit(f"{comp.name}.{name} is not an output")
    for name in driven:
        if variables.get(name, ("",))[0] != "input":
            raise SystemExit(f"{comp.name}.{name}: a connection ends at a non-input")
    sources = [c.start_connector for c in connections if c.start_element == comp.name]
    missing = [n for n in sources if n not in comp.outputs]
    if missing:
        raise SystemExit(f"{comp.name}: connections start at {missing}, not among its outputs")
    return list(comp.outputs) + [n for n in dict.fromkeys(driven)]


def build_ssd(name: str, description: str, components: list, connections: list,
              bindings: dict, system: tuple = SYSTEM, experiment: dict | None = None) -> bytes:
    """One SSD: the components, their connections, one parameter set per component in
    `bindings`; `system` is the system's (name, description), `experiment` the
    DefaultExperiment (default: the first component's)."""
    root = ET.Element(q("ssd", "SystemStructureDescription"), {
        "version": "1.0", "name": name, "description": description,
        "generationTool": "shell_conveyor scripts/make_ssp.py",
    })
    system_name, system_description = system
    system = ET.SubElement(root, q("ssd", "System"), {"name": system_name, "description": system_description})
    names = {c.name for c in components}
    for c in connections:
        if c.start_element not in names or c.end_element not in names:
            raise SystemExit(f"{c}: a connection must start and end at a component")
    kinds = {(comp.name, n): v[1] for comp in components for n, v in comp.fmu.variables().items()}
    for c in connections:
        start, end = kinds.get((c.start_element, c.start_connector)), kinds.get((c.end_element, c.end_connector))
        if start is not None and end is not None and start != end:
            raise SystemExit(f"{c}: connects a {start} to a {end}")
    # Every input connector is driven by exactly one connection.
    ends = [(c.end_element, c.end_connector) for c in connections]
    twice = sorted({e for e in ends if ends.count(e) > 1})
    if twice:
        raise SystemExit(f"{twice}: an input driven by more than one connection")
    elements = ET.SubElement(system, q("ssd", "Elements"))
    used_units: dict = {}
    for comp in components:
        el = ET.SubElement(elements, q("ssd", "Component"), {
            "name": comp.name, "type": "application/x-fmu-sharedlibrary",
            "source": comp.source, "implementation": "CoSimulation",
        })
        variables, units = comp.fmu.variables(), comp.fmu.units()
        connectors = ET.SubElement(el, q("ssd", "Connectors"))
        for cname in component_connectors(comp, connections):
            causality, typ, unit = variables[cname]
            c = ET.SubElement(connectors, q("ssd", "Connector"), {"name": cname, "kind": causality})
            attrs = {}
            if typ == "Real" and unit is not None:
                attrs["unit"] = unit
                used_units.setdefault(unit, units[unit])
            ET.SubElement(c, q("ssc", typ), attrs)
        if comp.name in bindings:
            pbs = ET.SubElement(el, q("ssd", "ParameterBindings"))
            ET.SubElement(pbs, q("ssd", "ParameterBinding"), {
                "type": "application/x-ssp-parameter-set", "source": bindings[comp.name]})
    if connections:
        conns = ET.SubElement(system, q("ssd", "Connections"))
        for c in connections:
            ET.SubElement(conns, q("ssd", "Connection"), {
                "startElement": c.start_element, "startConnector": c.start_connector,
                "endElement": c.end_element, "endConnector": c.end_connector})
    units_el = ET.SubElement(root, q("ssd", "Units"))
    for unit, base in used_units.items():
        u = ET.SubElement(units_el, q("ssc", "Unit"), {"name": unit})
        ET.SubElement(u, q("ssc", "BaseUnit"), base)
    ET.SubElement(root, q("ssd", "DefaultExperiment"),
                  experiment if experiment is not None else components[0].fmu.default_experiment())
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def ssd_filename(case: str, default: str = DEFAULT_CASE) -> str:
    return DEFAULT_SSD if case == default else f"{case}.ssd"


def _add(z: zipfile.ZipFile, arcname: str, data: bytes) -> None:
    info = zipfile.ZipInfo(arcname, date_time=ZIP_DATE)
    # FMUs are zips already; SSP allows stored (0) and deflated (8) only.
    info.compress_type = zipfile.ZIP_STORED if arcname.endswith(".fmu") else zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    z.writestr(info, data)


def write_archive(out: Path, entries: dict) -> Path:
    """A zip of arcname -> bytes, written atomically."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w") as z:
        for arcname, data in entries.items():
            _add(z, arcname, data)
    tmp.replace(out)
    return out


def write_variants(out: Path, components: list, connections: list, ssv_dir: Path, describe,
                   system: tuple, experiment: dict) -> Path:
    """An archive of one SSD per load case (the conveyor, components[0], bound to
    the case), the components' FMUs and the cases' parameter sets."""
    conveyor = components[0]
    variables = conveyor.fmu.variables()
    for case in CASES:
        check_ssv(ssv_dir / f"{case}.ssv", case, variables)
    entries = {}
    for case in CASES:
        entries[ssd_filename(case)] = build_ssd(case, describe(case), components, list(connections),
                                                {conveyor.name: f"resources/{case}.ssv"}, system, experiment)
    for comp in components:
        entries[comp.source] = comp.fmu.path.read_bytes()
    for case in CASES:
        entries[f"resources/{case}.ssv"] = (ssv_dir / f"{case}.ssv").read_bytes()
    return write_archive(out, entries)


def make_ssp(fmu_path: Path, ssv_dir: Path, out: Path) -> Path:
    """dist/ShellConveyor.ssp: the conveyor alone, its valve open."""
    fmu = Fmu(fmu_path)
    return write_variants(out, [Component(COMPONENT, fmu, OUTPUTS)], [], ssv_dir,
                          lambda case: f"ShellConveyor FMU with load case {case} (model documentation §5)",
                          SYSTEM, fmu.default_experiment())


def make_loading_cycle(fmu_path: Path, controller_path: Path, ssv_dir: Path, out: Path,
                       connections=CYCLE_CONNECTIONS) -> Path:
    """dist/LoadingCycle.ssp: the conveyor under the valve controller's default program."""
    controller = Fmu(controller_path)
    components = [Component(COMPONENT, Fmu(fmu_path), CYCLE_OUTPUTS),
                  Component(CONTROLLER, controller, CONTROLLER_OUTPUTS)]
    return write_variants(out, components, connections, ssv_dir,
                          lambda case: f"ShellConveyor FMU with load case {case} (model documentation §5) "
                                       f"under the ValveController FMU's stop-and-go program",
                          CYCLE_SYSTEM, controller.default_experiment())


def variant_names(ssp: Path) -> dict:
    """root SSD file name -> the name attribute of its SystemStructureDescription."""
    with zipfile.ZipFile(ssp) as z:
        return {n: ET.fromstring(z.read(n)).get("name")
                for n in z.namelist() if "/" not in n and n.endswith(".ssd")}


def select_variant(ssp: Path, name: str, out: Path) -> Path:
    """A copy of `ssp` whose default variant (SystemStructure.ssd) is the variant `name`.

    For tools that read SystemStructure.ssd only; the other variants stay,
    each under its own name.
    """
    variants = variant_names(ssp)
    by_name = {v: k for k, v in variants.items()}
    if name not in by_name:
        raise SystemExit(f"{ssp}: no variant named {name!r} (has {sorted(by_name)})")
    with zipfile.ZipFile(ssp) as z:
        entries = {}
        for n in z.namelist():
            arcname = n
            if n in variants:
                arcname = DEFAULT_SSD if variants[n] == name else f"{variants[n]}.ssd"
            entries[arcname] = z.read(n)
    return write_archive(out, dict(sorted(entries.items(), key=lambda kv: kv[0] != DEFAULT_SSD)))


SYSTEMS = ("ShellConveyor", "LoadingCycle")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--system", choices=SYSTEMS, default=None,
                    help="write only this archive (default: both; with --out: ShellConveyor)")
    ap.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help="the FMU (default dist/ShellConveyor.fmu)")
    ap.add_argument("--controller", type=Path, default=DEFAULT_CONTROLLER,
                    help="the controller FMU of LoadingCycle.ssp (default dist/ValveController.fmu)")
    ap.add_argument("--ssv-dir", type=Path, default=DEFAULT_SSV_DIR,
                    help="directory of the <case>.ssv files (default scripts/ssp)")
    ap.add_argument("--out", type=Path, default=None, help="the SSP (default dist/<system>.ssp)")
    ap.add_argument("--select", metavar="CASE", choices=CASES,
                    help="instead: copy --ssp with CASE as its default variant to --out")
    ap.add_argument("--ssp", type=Path, default=DEFAULT_OUT, help="the archive --select reads")
    args = ap.parse_args(argv)
    if args.select:
        if args.out is None:
            ap.error("--select needs --out")
        outs = [select_variant(args.ssp, args.select, args.out)]
    else:
        systems = [args.system] if args.system else ["ShellConveyor"] if args.out else list(SYSTEMS)
        outs = []
        for system in systems:
            out = args.out or DIST / f"{system}.ssp"
            if system == "ShellConveyor":
                outs.append(make_ssp(args.fmu, args.ssv_dir, out))
            else:
                outs.append(make_loading_cycle(args.fmu, args.controller, args.ssv_dir, out))
    for out in outs:
        print(f"wrote {out}:")
        for n, v in variant_names(out).items():
            print(f"  {n}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
