#!/usr/bin/env python3
"""Writes the variable tables of the documentation page from the model description.

modelDescription/modelDescription.xml declares every variable once (name,
value reference, causality, variability, type, unit, start, description);
the page's tables of parameters, inputs, outputs and other variables are
generated from it between the markers

    <!-- BEGIN <block>: generated ... -->  ...  <!-- END <block> -->

so a variable added to the XML appears on the page by running this script.
`--check` changes nothing and exits 1 if the page is not what the XML gives
(the documentation tests run it).

Usage: python scripts/documentation/make_page.py [--check]
"""

from __future__ import annotations

import argparse
import html
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
XML = REPO / "modelDescription" / "modelDescription.xml"
PAGE = REPO / "modelDescription" / "documentation" / "index.html"

# Where a parameter's start value comes from (section 4 gives the reasons for
# the chosen ones). P = the paper, C = chosen, - = a switch of the model.
SOURCE = {
    "dof": "–", "V_G": "C", "b_D": "P", "C1": "P", "C2": "P", "Z1": "P", "Z2": "P", "p0": "P",
    "pG_mean": "P", "pG_amp": "P", "pG_omega": "P", "R1_closed": "P", "R1_open": "P", "R2_closed": "P",
    "R2_open": "P", "t_open": "P", "dp_lam": "C", "G_cav": "C", "n_slots": "P (text)",
    "n_rollers": "P (text)", "alpha0": "C", "i13": "C", "i_out": "C", "r10": "C", "I_M1": "P", "I_a": "C",
    "I_gears2": "C", "m_conveyor": "C", "F_N": "C", "f": "C", "v_eps": "C", "k_t": "P", "b_t": "P",
    "i_hand": "C",
}

SUPERSCRIPTS = {"2": "²", "3": "³", "6": "⁶"}


def pretty_unit(unit: str | None, type_name: str) -> str:
    """The XML's unit name in print: N.m.s/rad -> N·m·s/rad, m3 -> m³."""
    if unit is None:
        return type_name if type_name != "Real" else "–"
    text = unit.replace(".", "·")
    return re.sub(r"(?<=[a-zA-Z])([236])\b", lambda m: SUPERSCRIPTS[m.group(1)], text)


def variables(xml_path: Path = XML) -> list[dict]:
    """Every ScalarVariable of the model description, in declaration order."""
    root = ET.parse(xml_path).getroot()
    result = []
    for v in root.find("ModelVariables"):
        typed = v[0]
        result.append({
            "name": v.get("name"),
            "vr": int(v.get("valueReference")),
            "causality": v.get("causality", "local"),
            "variability": v.get("variability", "continuous"),
            "type": typed.tag,
            "unit": typed.get("unit"),
            "start": typed.get("start"),
            "derivative": typed.get("derivative"),
            "description": v.get("description", ""),
        })
    return result


def row(cells: list[str], numeric: set[int]) -> str:
    tds = "".join(f'<td class="n">{c}</td>' if i in numeric else f"<td>{c}</td>" for i, c in enumerate(cells))
    return f"<tr>{tds}</tr>"


def table(headers: list[str], rows: list[list[str]], numeric: set[int]) -> str:
    head = "<tr>" + "".join(f"<th>{h}</th>" for h in headers) + "</tr>"
    return "\n".join(["<table>", head, *(row(r, numeric) for r in rows), "</table>"])


def code(name: str) -> str:
    return f"<code>{html.escape(name)}</code>"


def blocks(vs: list[dict]) -> dict[str, str]:
    def of(causality):
        return sorted((v for v in vs if v["causality"] == causality), key=lambda v: v["vr"])

    esc = html.escape
    parameters = table(
        ["vr", "name", "start", "unit", "variability", "description", "src"],
        [[str(v["vr"]), code(v["name"]), esc(v["start"] or ""), pretty_unit(v["unit"], v["type"]),
          v["variability"], esc(v["description"]), SOURCE.get(v["name"], "–")] for v in of("parameter")],
        {0, 2})
    calculated = table(
        ["vr", "name", "unit", "description"],
        [[str(v["vr"]), code(v["name"]), pretty_unit(v["unit"], v["type"]), esc(v["description"])]
         for v in of("calculatedParameter")],
        {0})
    inputs = of("input")
    counts = {}
    for v in inputs:
        counts.setdefault(v["variability"], []).append(code(v["name"]))
    summary = "; ".join(f"{len(names)} {variability} ({', '.join(names)})"
                        for variability, names in sorted(counts.items()))
    inputs_table = f"<p>{len(inputs)} inputs: {summary}.</p>\n" + table(
        ["vr", "name", "unit", "start", "variability", "description", "src"],
        [[str(v["vr"]), code(v["name"]), pretty_unit(v["unit"], v["type"]), esc(v["start"] or ""),
          v["variability"], esc(v["description"]), SOURCE.get(v["name"], "–")] for v in inputs],
        {0, 3})
    outputs = table(
        ["vr", "name", "unit", "variability", "description"],
        [[str(v["vr"]), code(v["name"]), pretty_unit(v["unit"], v["type"]), v["variability"],
          esc(v["description"])] for v in of("output")],
        {0})
    by_vr = {v["vr"]: v["name"] for v in vs}
    others = sorted((v for v in vs if v["causality"] in ("local", "independent")), key=lambda v: v["vr"])
    locals_table = table(
        ["vr", "name", "causality", "unit", "description"],
        [[str(v["vr"]), code(v["name"]), v["causality"], pretty_unit(v["unit"], v["type"]),
          esc(v["description"]) + (f" (derivative of {code(by_vr[int(v['derivative'])])})"
                                   if v["derivative"] and int(v["derivative"]) in by_vr else "")]
         for v in others],
        {0})
    return {"parameters": parameters, "calculated": calculated, "inputs": inputs_table, "outputs": outputs,
            "locals": locals_table}


def render(page: str, vs: list[dict]) -> str:
    for name, body in blocks(vs).items():
        pattern = re.compile(rf"(<!-- BEGIN {name}:[^>]*-->\n).*?(<!-- END {name} -->)", re.S)
        if not pattern.search(page):
            raise SystemExit(f"{PAGE.name}: no markers for the block {name!r}")
        page = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), page)
    return page


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only check that the page is current")
    args = ap.parse_args(argv)
    page = PAGE.read_text(encoding="utf-8")
    new = render(page, variables())
    if args.check:
        if new != page:
            print(f"{PAGE.relative_to(REPO)} is not current with the model description: "
                  "run python scripts/documentation/make_page.py", file=sys.stderr)
            return 1
        return 0
    if new != page:
        PAGE.write_text(new, encoding="utf-8")
        print(f"wrote {PAGE.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
