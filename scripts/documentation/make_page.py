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
            "min": typed.get("min"),
            "max": typed.get("max"),
            "derivative": typed.get("derivative"),
            "description": v.get("description", ""),
        })
    return result


def value_range(v: dict) -> str:
    """min … max of the XML ('' if it gives neither)."""
    if v["min"] is None and v["max"] is None:
        return ""
    return f"{html.escape(v['min'] or '−∞')} … {html.escape(v['max'] or '∞')}"


def code(name: str) -> str:
    return f"<code>{html.escape(name)}</code>"


# The columns a table may have: header, cell of a variable, right-aligned.
COLUMNS = {
    "vr": (lambda v: str(v["vr"]), True),
    "name": (lambda v: code(v["name"]), False),
    "causality": (lambda v: v["causality"], False),
    "unit": (lambda v: pretty_unit(v["unit"], v["type"]), False),
    "start": (lambda v: html.escape(v["start"] or ""), True),
    "range": (value_range, True),
    "variability": (lambda v: v["variability"], False),
    "description": (lambda v: html.escape(v["description"]), False),
    "src": (lambda v: SOURCE.get(v["name"], "–"), False),
}


def table(headers: list[str], vs: list[dict], extra=None) -> str:
    """One row per variable; a range column only where the XML gives one."""
    headers = [h for h in headers if h != "range" or any(value_range(v) for v in vs)]
    lines = ["<table>", "<tr>" + "".join(f"<th>{h}</th>" for h in headers) + "</tr>"]
    for v in vs:
        cells = []
        for h in headers:
            cell, numeric = COLUMNS[h]
            text = cell(v) + (extra(v) if extra and h == "description" else "")
            cells.append(f'<td class="n">{text}</td>' if numeric else f"<td>{text}</td>")
        lines.append("<tr>" + "".join(cells) + "</tr>")
    lines.append("</table>")
    return "\n".join(lines)


def blocks(vs: list[dict]) -> dict[str, str]:
    def of(*causalities):
        return sorted((v for v in vs if v["causality"] in causalities), key=lambda v: v["vr"])

    inputs = of("input")
    counts = {}
    for v in inputs:
        counts.setdefault(v["variability"], []).append(code(v["name"]))
    summary = "; ".join(f"{len(names)} {variability} ({', '.join(names)})"
                        for variability, names in sorted(counts.items()))
    by_vr = {v["vr"]: v["name"] for v in vs}

    def derivative_of(v):
        target = v["derivative"] and by_vr.get(int(v["derivative"]))
        return f" (derivative of {code(target)})" if target else ""

    return {
        "parameters": table(["vr", "name", "start", "range", "unit", "variability", "description", "src"],
                            of("parameter")),
        "calculated": table(["vr", "name", "unit", "description"], of("calculatedParameter")),
        "inputs": f"<p>{len(inputs)} inputs: {summary}.</p>\n"
                  + table(["vr", "name", "unit", "start", "range", "variability", "description", "src"], inputs),
        "outputs": table(["vr", "name", "unit", "range", "variability", "description"], of("output")),
        "locals": table(["vr", "name", "causality", "unit", "description"], of("local", "independent"),
                        derivative_of),
    }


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
