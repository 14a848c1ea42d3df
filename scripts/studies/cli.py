"""Command line of scripts/sweep.py."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from .spec import SCENARIOS, StudyError, build_study, check_against_fmu, scenario_dict, settable_variables
from .study import RUNNERS, FMUFile, run_study

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_FMU = REPO_ROOT / "dist" / "ShellConveyor.fmu"

EPILOG = """\
grid axes:   NAME=lo:hi:n (n evenly spaced values) or NAME=v1,v2,...
samples:     NAME=uniform:lo:hi | loguniform:lo:hi | normal:mean:sd |
             triangular:lo:mode:hi | choice:v1,v2,...
NAME is any parameter or input of the FMU (--list shows them).

examples:
  sweep.py --grid f=0.02:0.8:9 m_conveyor=147.75,591 pG_mean=3e6:4.6e6:5 --out out/sweep
  sweep.py --sample f=uniform:0.05:0.75 --runs 2000 --seed 1 --dof 2
  sweep.py --grid f=0.1,0.7 --scenario stop-and-go --scheduler tcp://HOST:8786
"""


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="sweep.py", description="Parameter sweeps and Monte Carlo runs of the ShellConveyor "
        "FMU on Dask; writes DIR/sweep.parquet and plots.", epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(DEFAULT_FMU), help="FMU (default dist/ShellConveyor.fmu)")
    ap.add_argument("--out", default=str(REPO_ROOT / "out" / "sweep"), help="output directory (default out/sweep)")
    ap.add_argument("--grid", nargs="+", metavar="NAME=SPEC", help="full-factorial grid axes")
    ap.add_argument("--sample", nargs="+", metavar="NAME=DIST", help="Monte Carlo distributions")
    ap.add_argument("--runs", type=int, help="number of Monte Carlo runs")
    ap.add_argument("--seed", type=int, help="seed of the Monte Carlo sample")
    ap.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE", help="fixed values for every run")
    ap.add_argument("--dof", default="1", help="model: 1, 2 or 1,2 (both, as an axis) (default 1)")
    ap.add_argument("--scenario", choices=SCENARIOS, default="paper",
                    help="paper: valve open from t = 0 for --stop-time; stop-and-go: open until a pass "
                         "ends, closed for --pause, --passes times (default paper)")
    ap.add_argument("--stop-time", type=float, default=4.0, help="paper scenario length [s] (default 4)")
    ap.add_argument("--passes", type=int, default=3, help="stop-and-go: passes (default 3)")
    ap.add_argument("--pause", type=float, default=1.0, help="stop-and-go: closed time [s] (default 1)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 1e-3)")
    ap.add_argument("--tolerance", type=float, default=None,
                    help="FMU tolerance (default: the FMU's DefaultExperiment)")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                    help="run on an existing Dask cluster instead of a local one")
    ap.add_argument("--batch-size", type=int, default=None, help="runs per task (default: about 4 tasks per worker)")
    ap.add_argument("--resume", action="store_true", help="keep the rows already written to DIR/parts")
    ap.add_argument("--csv", action="store_true", help="also write DIR/sweep.csv")
    ap.add_argument("--axes", default=None, metavar="X[,Y]",
                    help="plot over: two inputs (grid: heat maps) or one (line plots; a sample: one "
                         "only) (default: the first two inputs that vary)")
    ap.add_argument("--runner", choices=RUNNERS, default="native",
                    help="native: the study-runner binary drives the FMU's library (default); "
                         "python: the same runs from Python through ctypes")
    ap.add_argument("--no-plots", action="store_true", help="write the table only")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--list", action="store_true", help="list the FMU's settable variables and exit")
    ap.add_argument("--bench", action="store_true",
                    help="benchmark: runs per second, paper scenario, dof 1/2, 1/2 workers (Markdown)")
    return ap


def make_study(args, fmu: FMUFile):
    try:
        dofs = [int(d) for d in str(args.dof).split(",") if d.strip()]
    except ValueError:
        raise StudyError(f"--dof {args.dof!r}: expected 1, 2 or 1,2") from None
    scenario = scenario_dict(args.scenario, step=args.step, stop_time=args.stop_time,
                             tolerance=args.tolerance, passes=args.passes, pause=args.pause)
    study = build_study(fmu.model_description, scenario, grid=args.grid, sample=args.sample,
                        runs=args.runs, seed=args.seed, fixed=args.set, dof=dofs)
    from .runner import Runner
    probe = Runner(fmu.loaded, instance_name="study-check")
    try:
        check_against_fmu(study, probe)
    finally:
        probe.close()
    return study


def list_variables(fmu: FMUFile) -> None:
    for name, v in settable_variables(fmu.model_description).items():
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else "") or ""
        print(f"{name:14s} {v.causality:9s} {v.type:8s} start {v.start!s:>22} {unit:8s} {v.description or ''}")


def summarize(table, study) -> list[str]:
    d = table.to_pydict()
    ok = np.array(d["ok"])
    lines = [f"{table.num_rows} runs, {int(ok.sum())} completed, {int((~ok).sum())} failed"]
    inputs = [n for n in study.columns if len(set(d[n])) > 1]
    for metric, unit, factor in (("pass_end_s", "s", 1.0), ("p1_max_Pa", "MPa", 1e-6),
                                 ("p1_pass_max_Pa", "MPa", 1e-6), ("p_min_Pa", "MPa", 1e-6)):
        values = np.array([v if v is not None else math.nan for v in d[metric]], dtype=float)
        good = ok & np.isfinite(values)
        if not good.any():
            continue
        if study.kind == "monte_carlo":
            q = np.quantile(values[good], (0.05, 0.5, 0.95)) * factor
            lines.append(f"{metric}: 5 % {q[0]:.5g}, median {q[1]:.5g}, 95 % {q[2]:.5g} {unit}")
            continue
        pick = np.argmin if metric == "p_min_Pa" else np.argmax
        idx = np.flatnonzero(good)
        worst = int(idx[pick(values[good])])
        where = ", ".join(f"{n} = {d[n][worst]:.4g}" for n in inputs)
        lines.append(f"{metric}: worst {values[worst] * factor:.5g} {unit} at {where}; range "
                     f"{np.nanmin(values[good]) * factor:.5g} .. {np.nanmax(values[good]) * factor:.5g}")
    stalled = ok & ~np.isfinite(np.array([v if v is not None else math.nan for v in d["pass_end_s"]],
                                         dtype=float))
    if stalled.any():
        lines.append(f"{int(stalled.sum())} runs completed without finishing a pass")
    for row in [i for i in range(table.num_rows) if not d["ok"][i]][:5]:
        lines.append(f"run {d['run'][row]} failed: {d['error'][row]}")
    return lines


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        fmu = FMUFile(args.fmu)
        if args.list:
            list_variables(fmu)
            return 0
        if args.bench:
            from .bench import main as bench_main
            return bench_main(fmu, args)
        study = make_study(args, fmu)
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    axes = tuple(a.strip() for a in args.axes.split(",")) if args.axes else None
    if axes is not None:
        varying = [n for n in study.columns if len({repr(run[n]) for run in study.runs}) > 1]
        most = 1 if study.kind == "monte_carlo" else 2
        if not varying:
            print(f"error: --axes {args.axes}: no input varies in this study", file=sys.stderr)
            return 2
        if (not 1 <= len(axes) <= most or len(set(axes)) != len(axes)
                or any(a not in varying for a in axes)):
            what = "one" if most == 1 else "one or two"
            print(f"error: --axes {args.axes}: {what} of the inputs that vary: "
                  f"{', '.join(varying)}", file=sys.stderr)
            return 2
    out = Path(args.out)
    print(f"{len(study.runs)} runs ({study.kind}, scenario {study.scenario['kind']}) of "
          f"{fmu.path.name} {fmu.version} {fmu.guid} -> {out}", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        table = run_study(study, fmu, out, workers=args.workers, scheduler=args.scheduler,
                          batch_size=args.batch_size, resume=args.resume, csv=args.csv,
                          progress=not args.no_progress, runner=args.runner)
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    written = [out / "sweep.parquet"] + ([out / "sweep.csv"] if args.csv else [])
    note = ""
    if not args.no_plots:
        from . import plots
        drawn, note = plots.plot_study(table, study.kind, axes, out)
        written += drawn
    for line in summarize(table, study):
        print(line)
    if note:
        print(note)
    print(f"wrote {', '.join(str(p) for p in written)} ({wall:.1f} s)")
    return 0
