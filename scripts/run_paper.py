#!/usr/bin/env python3
"""Run the paper's scenario on the ShellConveyor FMU and draw the paper's figures.

Valve command 1 from t = 0, 0..4 s, output (= communication) interval 1 ms,
the four load cases of model documentation §5 and both models (dof = 1, 2): 8 runs.

Writes into the output directory
  dof<1|2>_<case>.csv   all outputs of the FMU, one column each, header line
  fig12..fig17_*.png    1-DOF model, the four load cases (paper Figs. 12-17)
  fig19..fig22_*.png    2-DOF against 1-DOF (paper Figs. 19-22)
  summary.csv           characteristic values of each run
and prints the summary as a table.

Usage: .venv/bin/python scripts/run_paper.py [--fmu PATH] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display needed
import matplotlib.pyplot as plt  # noqa: E402

import conveyor_cases as cc  # noqa: E402

# Engineers' units for the plots: name -> (label, unit, factor from SI)
SIGNALS = {
    "x_conv": ("conveyor displacement $x_{conv}$", "mm", 1e3),
    "v_conv": ("conveyor velocity $v_{conv}$", "m/s", 1.0),
    "a_conv": ("conveyor acceleration $a_{conv}$", "m/s²", 1.0),
    "omega1": ("motor speed $\\omega_1$", "rpm", 60.0 / (2.0 * math.pi)),
    "Q1": ("input flow $Q_1$", "L/min", 6e4),
    "p1": ("input pressure $p_1$", "MPa", 1e-6),
    "p2": ("output pressure $p_2$", "MPa", 1e-6),
    "M_M": ("motor torque $M_M$", "N·m", 1.0),
    "dir": ("inertia-variation torque $dir$", "N·m", 1.0),
    "P_M": ("motor power $P_M$", "kW", 1e-3),
}

CASE_STYLE = {
    "empty_clean": {"color": "tab:blue", "label": "empty, clean (F_f = 100 N)"},
    "empty_dirty": {"color": "tab:green", "label": "empty, dirty (F_f = 1063 N)"},
    "full_clean": {"color": "tab:orange", "label": "full, clean (F_f = 400 N)"},
    "full_dirty": {"color": "tab:red", "label": "full, dirty (F_f = 4250 N)"},
}


def ylabel(name: str) -> str:
    label, unit, _ = SIGNALS[name]
    return f"{label} [{unit}]"


def scaled(result, name: str):
    return result[name] * SIGNALS[name][2]


def plot_dof1(results: dict, out: Path) -> list[Path]:
    """Paper Figs. 12-17: the four load cases of the 1-DOF model."""
    figures = [
        ("fig12_kinematics.png", "Fig. 12 - Kinematics of the conveyor", ["x_conv", "v_conv", "a_conv"]),
        ("fig13_omega1.png", "Fig. 13 - Angular velocity of the hydraulic motor", ["omega1"]),
        ("fig14_Q1.png", "Fig. 14 - Input flow of the hydraulic motor", ["Q1"]),
        ("fig15_pressures.png", "Fig. 15 - Input and output pressure", ["p1", "p2"]),
        ("fig16_M_M.png", "Fig. 16 - Torque of the hydraulic motor", ["M_M"]),
        ("fig17_dir.png", "Fig. 17 - Member with the derivative of the inertia", ["dir"]),
    ]
    written = []
    for filename, title, names in figures:
        fig, axes = plt.subplots(len(names), 1, sharex=True, squeeze=False,
                                 figsize=(8, 2.2 + 2.3 * len(names)))
        for ax, name in zip(axes[:, 0], names):
            for case in cc.CASE_NAMES:
                r = results[(1, case)]
                ax.plot(r["time"], scaled(r, name), lw=1.2, **CASE_STYLE[case])
            ax.set_ylabel(ylabel(name))
            ax.grid(True, alpha=0.3)
        axes[0, 0].legend(fontsize=8, loc="best")
        axes[-1, 0].set_xlabel("time [s]")
        axes[-1, 0].set_xlim(0, cc.STOP_TIME)
        fig.suptitle(f"{title} (1-DOF model)")
        fig.tight_layout()
        path = out / filename
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def plot_dof2(results: dict, tight: dict, out: Path) -> list[Path]:
    """Paper Figs. 19-22: 2-DOF (solid) against 1-DOF (dashed), and their difference.

    With Table I's shaft the two models differ by ~1e-5 relative, invisible
    on the top row; the bottom row shows the difference itself, from runs at
    tolerance 1e-10 so that it is the models' difference and not the
    integrators' error (~1e-6 at the default tolerance).
    """
    figures = [
        ("fig19_Q1_dof2.png", "Fig. 19 - Input flow", ["Q1"]),
        ("fig20_pressures_dof2.png", "Fig. 20 - Input and output pressure", ["p1", "p2"]),
        ("fig21_M_M_dof2.png", "Fig. 21 - Torque of the hydraulic motor", ["M_M"]),
        ("fig22_P_M_dof2.png", "Fig. 22 - Power of the hydraulic motor", ["P_M"]),
    ]
    written = []
    for filename, title, names in figures:
        fig, axes = plt.subplots(2, len(names), sharex=True, squeeze=False,
                                 figsize=(7 * len(names), 6.5))
        for col, name in enumerate(names):
            top, bottom = axes[0, col], axes[1, col]
            unit = SIGNALS[name][1]
            for case in cc.CASE_NAMES:
                r1, r2 = results[(1, case)], results[(2, case)]
                style = CASE_STYLE[case]
                top.plot(r2["time"], scaled(r2, name), lw=1.4, color=style["color"],
                         label=f"2-DOF, {style['label']}")
                top.plot(r1["time"], scaled(r1, name), lw=0.8, ls="--", color="k")
                t1, t2 = tight[(1, case)], tight[(2, case)]
                bottom.plot(t2["time"], scaled(t2, name) - scaled(t1, name), lw=1.0,
                            color=style["color"])
            top.plot([], [], lw=0.8, ls="--", color="k", label="1-DOF (each case)")
            top.set_ylabel(ylabel(name))
            bottom.set_ylabel(f"2-DOF − 1-DOF [{unit}], tolerance 1e-10")
            bottom.set_xlabel("time [s]")
            bottom.set_xlim(0, cc.STOP_TIME)
            for ax in (top, bottom):
                ax.grid(True, alpha=0.3)
        axes[0, 0].legend(fontsize=7, loc="best")
        fig.suptitle(f"{title}: 2-DOF (flexible shaft) against 1-DOF model")
        fig.tight_layout()
        path = out / filename
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def write_summary(rows: list[dict], path: Path) -> None:
    fields = ["run", "dof", "case", "F_f_N"] + [f[0] for f in cc.SUMMARY_FIELDS]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def print_table(rows: list[dict]) -> None:
    headers = ["run"] + [f[1] for f in cc.SUMMARY_FIELDS]
    table = [[row["run"]] + [fmt.format(row[key] * factor) for key, _, fmt, factor in cc.SUMMARY_FIELDS]
             for row in rows]
    widths = [max(len(h), *(len(line[i]) for line in table)) for i, h in enumerate(headers)]
    print("  ".join(h.rjust(w) for h, w in zip(headers, widths)))
    for line in table:
        print("  ".join(c.rjust(w) for c, w in zip(line, widths)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmu", default=str(cc.DEFAULT_FMU),
                        help="FMU to simulate (default: dist/ShellConveyor.fmu)")
    parser.add_argument("--out", default=str(cc.REPO_ROOT / "out"),
                        help="output directory (default: out)")
    args = parser.parse_args(argv)

    fmu_path, out = Path(args.fmu), Path(args.out)
    if not fmu_path.is_file():
        print(f"error: FMU not found: {fmu_path} (build it with scripts/build_fmu.sh)", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)

    t_start = time.perf_counter()
    results, rows = {}, []
    with cc.ConveyorFMU(fmu_path) as fmu:
        for dof in cc.DOFS:
            for case in cc.CASE_NAMES:
                name = cc.run_name(dof, case)
                result = fmu.simulate(case, dof)
                results[(dof, case)] = result
                cc.write_csv(out / f"{name}.csv", result)
                summary = cc.summarize(result, fmu.case_parameters(case, dof))
                rows.append({"run": name, "dof": dof, "case": case,
                             "F_f_N": cc.friction_force(case), **summary})
        tight = {(dof, case): fmu.simulate(case, dof, tolerance=1e-10)
                 for dof in cc.DOFS for case in cc.CASE_NAMES}
    t_sim = time.perf_counter() - t_start

    pngs = plot_dof1(results, out) + plot_dof2(results, tight, out)
    write_summary(rows, out / "summary.csv")

    print_table(rows)
    print(f"\nwrote {len(results)} CSVs, {len(pngs)} PNGs and summary.csv to {out}")
    print(f"runtime: simulation {t_sim:.1f} s, total {time.perf_counter() - t_start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
