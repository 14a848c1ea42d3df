#!/usr/bin/env python3
"""A loading cycle of the ShellConveyor FMU, driven through fmpy's FMU2Slave.

The crew brings shells to the rammer: the conveyor runs forwards two beds
(valve_command 1), back one bed (valve_command -1), rests for a pause with
the valve centred, and then - hydraulics off (valve centred, source flow
limit Q_G_max = 0) - one bed forwards by the emergency hand crank
(M_hand = 40 N m), cranked a little on into the dwell and let go. Every stop is located
to 1e-6 s by rollback and bisection (scripts/valve_controller.py).

Writes <out>/loading_cycle.csv and loading_cycle.png (x, omega1, p1 and p2,
Q_G, the crank torque and speed, and the valve over time) and prints the
duration of each phase, the backward pass and the hand pass with the mean
crank power.

Usage:
  .venv/bin/python scripts/loading_cycle.py [--fmu PATH] [--dof 1|2]
      [--load-case full_dirty] [--hand-torque 40] [--pause 2] [--step 1e-3] [--out out/]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import conveyor_cases as cc  # noqa: E402
import valve_controller as vc  # noqa: E402

COLUMNS = ("time", "x_conv", "v_conv", "omega1", "p1", "p2", "Q_G", "M_hand", "omega_hand", "P_hand",
           "valve_command", "valve_opening", "Q_G_max", "passes", "engaged")


def run(fmu_path=vc.DEFAULT_FMU, dof: int = 1, load_case: str = "full_dirty", hand_torque: float = 40.0,
        pause: float = 2.0, step: float = 1e-3, coast: float = 1.0) -> dict:
    """Runs the cycle; returns the samples (name -> array) and the phases."""
    slave = vc.ConveyorSlave(fmu_path, instance_name="loading_cycle")
    rows = []
    phases = []
    try:
        slave.start(vc.case_parameters(load_case, dof), valve_command=0.0)
        x_step = slave.get("x_step")

        def record(t):
            rows.append([t] + [slave.get(n) for n in COLUMNS[1:-2]] + [slave.passes(), slave.get("engaged")])

        def hold(t, duration):
            t_end = t + duration
            while t < t_end - 1e-12:
                h = min(step, t_end - t)
                slave.do_step(t, h)
                t += h
                record(t)
            return t

        record(0.0)
        t = 0.0
        for label, bed, torque in (("forward two beds", 2, None), ("back one bed", 1, None)):
            t0 = t
            t, _ = vc.select_bed(slave, t, bed, step, record)
            phases.append((label, t0, t))
        t0, t = t, hold(t, pause)
        phases.append(("pause", t0, t))
        slave.set("Q_G_max", 0.0)  # the source is off
        t0 = t
        # Cranked 0.25 s on into the dwell (see select_bed) before letting go.
        t, _ = vc.select_bed(slave, t, 2, step, record, hand_torque=hand_torque, overrun=0.25)
        phases.append((f"one bed by hand, {hand_torque:g} N m", t0, t))
        t0, t = t, hold(t, coast)
        phases.append(("crank let go", t0, t))
        slave.stop()
    finally:
        slave.close()
    data = {name: np.array([r[i] for r in rows], dtype=float) for i, name in enumerate(COLUMNS)}
    # Rollbacks record bisection points out of order: keep the last sample of each time, in order.
    order = np.argsort(data["time"], kind="stable")
    t_sorted = data["time"][order]
    keep = order[np.append(t_sorted[1:] != t_sorted[:-1], True)]
    data = {k: v[keep] for k, v in data.items()}
    return {"data": data, "phases": phases, "x_step": x_step, "dof": dof, "load_case": load_case,
            "hand_torque": hand_torque}


def engaged_intervals(d: dict, t0: float, t1: float) -> list:
    t, e = d["time"], d["engaged"] > 0.5
    inside = (t >= t0) & (t <= t1)
    out, start = [], None
    for i in np.flatnonzero(inside):
        if e[i] and start is None:
            start = t[i]
        if not e[i] and start is not None:
            out.append((start, t[i]))
            start = None
    return out


def summary(res: dict) -> list:
    d = res["data"]
    lines = [f"ShellConveyor loading cycle: dof {res['dof']}, load case {res['load_case']}, "
             f"x_step {res['x_step']:.6f} m"]
    for label, t0, t1 in res["phases"]:
        i1 = int(np.searchsorted(d["time"], t1 - 1e-12))
        lines.append(f"  {label:<28} {t0:8.3f} -> {t1:8.3f} s ({t1 - t0:7.3f} s), "
                     f"x {d['x_conv'][i1]:.6f} m, passes {int(d['passes'][i1])}")
        for a, b in engaged_intervals(d, t0, t1):
            m = (d["time"] >= a) & (d["time"] <= b)
            lines.append(f"      pass {a:8.3f} -> {b:8.3f} s ({b - a:.3f} s), omega1 "
                         f"{d['omega1'][m].min():.2f}..{d['omega1'][m].max():.2f} rad/s, "
                         f"max p1 {d['p1'][m].max() * 1e-6:.3f} MPa, max p2 {d['p2'][m].max() * 1e-6:.3f} MPa")
    label, t0, t1 = res["phases"][3]
    m = (d["time"] > t0) & (d["time"] <= t1)
    t = d["time"][m]
    power = np.trapezoid(d["P_hand"][m], t) / (t[-1] - t[0])
    lines.append(f"  hand pass: crank speed {d['omega_hand'][m].min():.2f}..{d['omega_hand'][m].max():.2f} "
                 f"rad/s (mean {np.trapezoid(d['omega_hand'][m], t) / (t[-1] - t[0]):.2f}), "
                 f"mean crank power {power:.0f} W, p1 min {d['p1'][m].min() * 1e-3:.1f} kPa")
    return lines


def figure(res: dict, compact: bool = False):
    """The cycle over time: x, omega1, pressures, Q_G, crank torque and speed,
    valve; `compact` (the documentation's figure) keeps x, omega1, pressures
    and the valve with the crank torque."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = res["data"]
    t = d["time"]
    fig, ax = plt.subplots(4 if compact else 7, 1, figsize=(9, 7.6) if compact else (11, 14), sharex=True)
    ax[0].plot(t, d["x_conv"] * 1e3, color="tab:blue")
    for k in range(-1, 4):
        ax[0].axhline(k * res["x_step"] * 1e3, color="0.8", lw=0.8, zorder=0)
    ax[0].set_ylabel("$x_{conv}$ [mm]")
    ax[1].plot(t, d["omega1"], color="tab:red")
    ax[1].set_ylabel("$\\omega_1$ [rad/s]")
    ax[2].plot(t, d["p1"] * 1e-6, label="$p_1$")
    ax[2].plot(t, d["p2"] * 1e-6, label="$p_2$")
    ax[2].set_ylabel("pressure [MPa]")
    ax[2].legend(loc="upper right")
    if not compact:
        ax[3].plot(t, d["Q_G"] * 6e4, color="tab:purple")
        ax[3].set_ylabel("$Q_G$ [L/min]")
        ax[4].plot(t, d["M_hand"], color="tab:brown")
        ax[4].set_ylabel("$M_{hand}$ [N m]")
        ax[5].plot(t, d["omega_hand"], color="tab:olive")
        ax[5].set_ylabel("crank $\\omega_{hand}$ [rad/s]")
    valve = ax[-1]
    valve.plot(t, d["valve_opening"], color="tab:green", label="spool opening $u$")
    valve.step(t, d["valve_command"], where="post", color="k", lw=0.8, ls="--", label="valve_command")
    if compact:
        valve.plot(t, d["M_hand"] / res["hand_torque"], color="tab:brown", lw=1.0,
                   label=f"M_hand / {res['hand_torque']:g} N m")
    valve.set_ylabel("valve [1]")
    valve.set_xlabel("time [s]")
    valve.legend(loc="lower right" if compact else "upper right", fontsize=8 if compact else None)
    shades = ("#eef5ff", "#fff1e6", "#f2f2f2", "#eefbea", "#ffffff")
    for (label, t0, t1), colour in zip(res["phases"], shades):
        for a in ax:
            a.axvspan(t0, t1, color=colour, zorder=-2)
        ax[0].text(0.5 * (t0 + t1), ax[0].get_ylim()[1], label, ha="center", va="top", fontsize=7 if compact else 8)
    for a in ax:
        a.grid(True, lw=0.3)
    if compact:
        fig.suptitle(f"Loading cycle, {res['load_case']}, dof {res['dof']}: two beds forwards, one back, "
                     f"pause, one bed by hand")
    else:
        fig.suptitle(f"ShellConveyor loading cycle: dof {res['dof']}, {res['load_case']}\nforwards two beds, "
                     f"back one, pause, one bed by hand ({res['hand_torque']:g} N m) with the hydraulics off\n"
                     f"(the crank turns with the drive: omega_hand = omega1/i_hand)")
    fig.tight_layout()
    return fig


def plot(path: Path, res: dict) -> None:
    import matplotlib.pyplot as plt

    fig = figure(res)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", default=str(vc.DEFAULT_FMU))
    ap.add_argument("--dof", type=int, choices=(1, 2), default=1)
    ap.add_argument("--load-case", default="full_dirty", choices=cc.CASE_NAMES)
    ap.add_argument("--hand-torque", type=float, default=40.0, help="crank torque [N m] (default 40)")
    ap.add_argument("--pause", type=float, default=2.0, help="pause with the valve centred [s]")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--out", default=str(vc.REPO_ROOT / "out"))
    args = ap.parse_args(argv)
    res = run(args.fmu, dof=args.dof, load_case=args.load_case, hand_torque=args.hand_torque,
              pause=args.pause, step=args.step)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    d = res["data"]
    np.savetxt(out / "loading_cycle.csv", np.column_stack([d[c] for c in COLUMNS]), delimiter=",",
               header=",".join(COLUMNS), comments="", fmt="%.12g")
    plot(out / "loading_cycle.png", res)
    print("\n".join(summary(res)))
    print(f"wrote {out / 'loading_cycle.csv'} and {out / 'loading_cycle.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
