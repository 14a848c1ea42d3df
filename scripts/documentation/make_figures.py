#!/usr/bin/env python3
"""Draws the figures of the documentation page from the product itself.

- figures/cross_kinematics.png: i3, di3/dalpha and beta over one revolution
  of the driver, from the model's own functions (the Rust example
  `cross_kinematics`, which calls src/model/maltese_cross.rs);
- figures/paper_*.png: the paper's scenario run on the FMU (subsets of the
  paper's Figs. 12-17 and 19-22, as scripts/run_paper.py draws them);
- figures/loading_cycle.png: the loading cycle of scripts/loading_cycle.py;
- diagram.png and the FMU icons' PNGs: the schematic diagram.svg,
  scripts/package/icon/icon.svg and the controller's
  crates/valve-controller/modelDescription/icon/icon.svg rendered by
  headless Chromium (FMI 3.0 wants a PNG beside every SVG of these).

The figures are committed, not drawn on every build: drawing them takes
about a minute of simulation and plotting and needs the venv, cargo and
Chromium, and the FMU build needs none of these. figures.json beside this
script records the numbers each figure shows and each file's SHA-256, and
tests/python/test_documentation.py checks the figures against it and those
numbers against the FMU, so a figure that no longer shows the product fails.

Usage: .venv/bin/python scripts/documentation/make_figures.py [--fmu PATH]
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import math
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO / "scripts"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

import conveyor_cases as cc  # noqa: E402
import loading_cycle  # noqa: E402
import run_paper as rp  # noqa: E402
from browser import render_svg  # noqa: E402

DOCS = REPO / "modelDescription" / "documentation"
FIGURES = DOCS / "figures"
MANIFEST = HERE / "figures.json"
ICON = REPO / "scripts" / "package" / "icon"
CONTROLLER_ICON = REPO / "crates" / "valve-controller" / "modelDescription" / "icon"
DPI = 80


def save(fig, path: Path) -> Path:
    """PNG with a 64-colour palette: a few tens of kB for a line plot."""
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=DPI, format="png")
    plt.close(fig)
    image = Image.open(buffer).convert("RGB").quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    image.save(path, optimize=True)
    return path


def cross_kinematics(points: int = 2001) -> dict:
    """The example's CSV: driver angle, zone, beta, i3, di3 over one revolution."""
    out = subprocess.run(
        ["cargo", "run", "--release", "--locked", "-q", "--example", "cross_kinematics", "--", str(points)],
        cwd=REPO, check=True, capture_output=True, text=True).stdout
    rows = list(csv.DictReader(io.StringIO(out)))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def plot_cross(k: dict) -> Path:
    theta = np.degrees(k["theta"])
    fig, ax = plt.subplots(3, 1, figsize=(9, 6.4), sharex=True)
    engaged = k["engaged"] > 0.5
    for a in ax:
        a.fill_between(theta, 0, 1, where=engaged, transform=a.get_xaxis_transform(), color="#e4eefa",
                       step="mid", label="engagement (roller in a slot)")
        a.grid(True, alpha=0.3)
    ax[0].plot(theta, k["i3"], color="tab:blue")
    ax[0].set_ylabel("$i_3$ = dβ/dα [1]")
    ax[1].plot(theta, k["di3_dalpha"], color="tab:red")
    ax[1].set_ylabel("d$i_3$/dα [1/rad]")
    ax[2].plot(theta, np.degrees(k["beta"]), color="tab:green")
    ax[2].set_ylabel("β [deg]")
    ax[2].set_xlabel("driver angle θ = alpha0 + i13·φ1 [deg], one revolution")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[2].text(0.99, 0.05, "white: dwell, the cross is locked (i3 = 0)", transform=ax[2].transAxes,
               ha="right", fontsize=8)
    fig.suptitle("Maltese cross, 6 slots, 2 rollers: kinematics from src/model/maltese_cross.rs")
    fig.tight_layout()
    return save(fig, FIGURES / "cross_kinematics.png")


def plot_cases(results: dict, names: list[str], filename: str, title: str) -> Path:
    fig, axes = plt.subplots(len(names), 1, sharex=True, squeeze=False, figsize=(9, 1.2 + 2.0 * len(names)))
    for ax, name in zip(axes[:, 0], names):
        for case in cc.CASE_NAMES:
            r = results[(1, case)]
            ax.plot(r["time"], rp.scaled(r, name), lw=1.1, **rp.CASE_STYLE[case])
        ax.set_ylabel(rp.ylabel(name), fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 0].set_xlim(0, cc.STOP_TIME)
    fig.suptitle(title)
    fig.tight_layout()
    return save(fig, FIGURES / filename)


def plot_dof2(results: dict, tight: dict) -> Path:
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(9, 5.6))
    for case in cc.CASE_NAMES:
        style = rp.CASE_STYLE[case]
        r1, r2 = results[(1, case)], results[(2, case)]
        ax[0].plot(r2["time"], r2["p1"] * 1e-6, lw=1.3, color=style["color"], label=f"2-DOF, {style['label']}")
        ax[0].plot(r1["time"], r1["p1"] * 1e-6, lw=0.7, ls="--", color="k")
        t1, t2 = tight[(1, case)], tight[(2, case)]
        ax[1].plot(t2["time"], (t2["p1"] - t1["p1"]) * 1e-3, lw=1.0, color=style["color"])
    ax[0].plot([], [], lw=0.7, ls="--", color="k", label="1-DOF")
    ax[0].set_ylabel("input pressure $p_1$ [MPa]")
    ax[1].set_ylabel("$p_1$(2-DOF) − $p_1$(1-DOF) [kPa]")
    ax[1].set_xlabel("time [s]")
    ax[1].set_xlim(0, cc.STOP_TIME)
    ax[0].legend(fontsize=7, loc="best")
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.suptitle("Paper Figs. 19-22: flexible shaft (2-DOF) against the rigid drive (difference at tolerance 1e-10)")
    fig.tight_layout()
    return save(fig, FIGURES / "paper_dof2.png")


def plot_loading(res: dict) -> Path:
    return save(loading_cycle.figure(res, compact=True), FIGURES / "loading_cycle.png")


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", default=str(cc.DEFAULT_FMU))
    args = ap.parse_args(argv)
    fmu_path = Path(args.fmu)
    FIGURES.mkdir(parents=True, exist_ok=True)

    kinematics = cross_kinematics()
    written = [plot_cross(kinematics)]
    results, facts = {}, {"paper": {}}
    with cc.ConveyorFMU(fmu_path) as fmu:
        for dof in cc.DOFS:
            for case in cc.CASE_NAMES:
                results[(dof, case)] = fmu.simulate(case, dof)
                summary = cc.summarize(results[(dof, case)], fmu.case_parameters(case, dof))
                facts["paper"][cc.run_name(dof, case)] = {k: finite(v) for k, v in summary.items()}
        tight = {(dof, case): fmu.simulate(case, dof, tolerance=1e-10) for dof in cc.DOFS for case in cc.CASE_NAMES}
    facts["dof2_minus_dof1_p1_max_abs_Pa"] = {
        case: float(np.max(np.abs(tight[(2, case)]["p1"] - tight[(1, case)]["p1"]))) for case in cc.CASE_NAMES}
    written += [
        plot_cases(results, ["x_conv", "v_conv", "a_conv"], "paper_kinematics.png",
                   "Paper Fig. 12: kinematics of the conveyor, one pass, four load cases (1-DOF)"),
        plot_cases(results, ["p1", "p2"], "paper_pressures.png",
                   "Paper Fig. 15: input and output pressure of the motor (1-DOF)"),
        plot_cases(results, ["omega1", "Q1", "M_M"], "paper_motor.png",
                   "Paper Figs. 13, 14, 16: motor speed, input flow and torque (1-DOF)"),
        plot_dof2(results, tight),
    ]
    cycle = loading_cycle.run(fmu_path)
    written.append(plot_loading(cycle))
    d = cycle["data"]
    facts["loading_cycle"] = {
        "phases": [[label, t0, t1] for label, t0, t1 in cycle["phases"]],
        "x_end_m": float(d["x_conv"][-1]),
        "passes_end": int(d["passes"][-1]),
    }
    # Every 10th point of the kinematics: the test compares them with the FMU's outputs.
    facts["cross_kinematics"] = {k: [float(x) for x in kinematics[k][::10]]
                                 for k in ("theta", "phi1", "engaged", "beta", "i3", "di3_dalpha")}

    render_svg(DOCS / "diagram.svg", DOCS / "diagram.png", 1060, 550)
    render_svg(ICON / "icon.svg", ICON / "icon.png", 256, 256, transparent=True)
    render_svg(CONTROLLER_ICON / "icon.svg", CONTROLLER_ICON / "icon.png", 256, 256, transparent=True)
    written += [DOCS / "diagram.png", ICON / "icon.png", CONTROLLER_ICON / "icon.png"]

    facts["sha256"] = {str(p.relative_to(REPO)): sha256(p) for p in written}
    MANIFEST.write_text(json.dumps(facts, indent=1) + "\n")
    for p in written:
        print(f"{p.relative_to(REPO)}: {p.stat().st_size / 1024:.0f} kB")
    print(f"wrote {MANIFEST.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
