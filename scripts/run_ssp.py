#!/usr/bin/env python3
"""Run dist/ShellConveyor.ssp in an SSP engine: libcosim, Ecos or fmpy.

Each engine loads the archive itself and applies the load case's parameter
set from it; none of the three supports SSP variants, so each is given the
variant the way it can take it:

  libcosim  loads any .ssd: the extracted archive's <case>.ssd
            (CosimExecution.from_ssp_file), and applies that SSD's binding.
  Ecos      reads SystemStructure.ssd only: an archive whose default is the
            case (make_ssp.select_variant), and applies the binding named
            by the case (EcosSimulation.init(parameter_set=case)).
  fmpy      reads SystemStructure.ssd only and applies no bindings: the
            archive with the case as default, and the binding's parameter
            set read by fmpy's read_ssd passed as simulate_ssp's
            parameter_set.

Every run steps at a fixed h from 0 and samples the SSD's output connectors
after each step (t = h, 2h, ..., stop). `--set NAME=VALUE` sets a parameter
of the FMU on top of the case (e.g. dof=2).

Usage: .venv/bin/python scripts/run_ssp.py [--engine libcosim|ecos|fmpy]
           [--case CASE ...] [--stop-time 4] [--step 1e-3] [--set dof=2]
           [--ssp dist/ShellConveyor.ssp] [--out out/ssp]
Writes out/ssp/<engine>_<case>.csv and out/ssp/<engine>.png.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import make_ssp  # noqa: E402

REPO_ROOT = make_ssp.REPO_ROOT
ENGINES = ("libcosim", "ecos", "fmpy")


def case_archive(ssp: Path, case: str, workdir: Path) -> Path:
    """An archive whose default variant is `case` (the archive itself when it is already)."""
    if make_ssp.variant_names(ssp).get(make_ssp.DEFAULT_SSD) == case:
        return ssp
    return make_ssp.select_variant(ssp, case, workdir / f"{case}.ssp")


def output_connectors(ssd: bytes) -> list:
    """(name, type) of the component's output connectors, in the SSD's order."""
    root = make_ssp.ET.fromstring(ssd)
    out = []
    for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component/ssd:Connectors/ssd:Connector", make_ssp.NS):
        if c.get("kind") == "output":
            out.append((c.get("name"), next(iter(c)).tag.split("}")[-1]))
    return out


def _steps(stop_time: float, step: float) -> int:
    n = round(stop_time / step)
    if abs(n * step - stop_time) > 1e-9 * stop_time:
        raise SystemExit(f"--stop-time {stop_time} is not a multiple of --step {step}")
    return n


def run_libcosim(ssp: Path, case: str, outputs: list, n: int, step: float, overrides: dict, workdir: Path):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message

    log_output_level(CosimLogLevel.ERROR)  # else every FMU log line at trace level
    d = workdir / "libcosim"
    with zipfile.ZipFile(ssp) as z:
        z.extractall(d)
    ssd = {v: k for k, v in make_ssp.variant_names(ssp).items()}[case]
    # FMI Library 2.x (inside libcosim) logs an "error" while parsing: it wants
    # a start value on the independent variable `time`, which FMI 2.0 forbids
    # (modelon-community/fmi-library#21). Quiet while loading; a load that
    # fails is done again with the errors shown.
    log_output_level(CosimLogLevel.FATAL)
    try:
        ex = CosimExecution.from_ssp_file(str(d / ssd), step_size=round(step * 1e9))  # nanoseconds
    except Exception:
        log_output_level(CosimLogLevel.ERROR)
        ex = CosimExecution.from_ssp_file(str(d / ssd), step_size=round(step * 1e9))
    log_output_level(CosimLogLevel.ERROR)
    index = ex.slave_index_from_instance_name(make_ssp.COMPONENT)
    variables = {v.name.decode(): v for v in ex.slave_variables(index)}
    for name, value in overrides.items():
        v = variables[name]
        if v.type == CosimVariableType.INTEGER.value:
            ex.integer_initial_value(index, v.reference, int(value))
        else:
            ex.real_initial_value(index, v.reference, float(value))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    get = {"Real": obs.last_real_values, "Integer": obs.last_integer_values, "Boolean": obs.last_boolean_values}
    rows = []
    for _ in range(n):
        if not ex.step():
            raise RuntimeError(f"libcosim: {get_last_error_message()}")
        rows.append([get[typ](index, [variables[name].reference])[0] for name, typ in outputs])
    return rows


def run_ecos(ssp: Path, case: str, outputs: list, n: int, step: float, overrides: dict, workdir: Path):
    from ecospy.EcosSimulation import EcosSimulation

    sim = EcosSimulation(ssp_path=str(case_archive(ssp, case, workdir)), step_size=step)
    try:
        for name, value in overrides.items():
            ident = f"{make_ssp.COMPONENT}::{name}"
            if isinstance(value, int):
                sim.set_integer(ident, value)
            else:
                sim.set_real(ident, float(value))
        if not sim.init(parameter_set=case):
            raise RuntimeError(f"Ecos: init with parameter set {case!r} failed")
        get = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool}
        rows = []
        for _ in range(n):
            sim.step()
            rows.append([get[typ](f"{make_ssp.COMPONENT}::{name}") for name, typ in outputs])
        sim.terminate()
    finally:
        sim.free()
    return rows


def run_fmpy(ssp: Path, case: str, outputs: list, n: int, step: float, overrides: dict, workdir: Path):
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd
    from fmpy.ssp.simulation import simulate_ssp

    archive = case_archive(ssp, case, workdir)
    (comp,) = read_ssd(str(archive)).system.elements
    # simulate_ssp takes hierarchical names: <component>.<variable>
    values = {p.name: p.value for b in comp.parameterBindings for ps in b.parameterValues for p in ps.parameters}
    values.update({k: str(v) for k, v in overrides.items()})
    pset = ParameterSet(name=case)
    for name, value in values.items():
        pset.parameters.append(Parameter(name=f"{comp.name}.{name}", value=value))
    # A step ends a hair short of stop_time * (1 - 1e-12): fmpy adds h to a float each step.
    r = simulate_ssp(str(archive), stop_time=(n - 0.5) * step, step_size=step, parameter_set=pset)
    # fmpy labels each row with the step's start time; its values are those after the step.
    return [[row[f"{comp.name}.{name}"] for name, _typ in outputs] for row in r]


RUNNERS = {"libcosim": run_libcosim, "ecos": run_ecos, "fmpy": run_fmpy}


def run(engine: str, ssp: Path, case: str, stop_time: float = 4.0, step: float = 1e-3,
        overrides: dict | None = None) -> dict:
    """name -> array over t = h..stop_time of every output connector, plus "time"."""
    n = _steps(stop_time, step)
    with zipfile.ZipFile(ssp) as z:
        outputs = output_connectors(z.read(make_ssp.DEFAULT_SSD))
    with tempfile.TemporaryDirectory() as tmp:
        rows = RUNNERS[engine](ssp, case, outputs, n, step, dict(overrides or {}), Path(tmp))
    if len(rows) != n:
        raise RuntimeError(f"{engine}: {len(rows)} steps, expected {n}")
    result = {"time": step * np.arange(1, n + 1)}
    for i, (name, typ) in enumerate(outputs):
        result[name] = np.array([row[i] for row in rows], dtype={"Real": float, "Integer": int, "Boolean": bool}[typ])
    return result


def parse_set(items) -> dict:
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            out[name] = int(value)
        except ValueError:
            out[name] = float(value)
    return out


def write_csv(path: Path, result: dict) -> None:
    names = list(result)
    data = np.column_stack([np.asarray(result[k], dtype=float) for k in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")


def plot(path: Path, engine: str, results: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    for case, r in results.items():
        axes[0].plot(r["time"], r["x_conv"], label=case)
        axes[1].plot(r["time"], r["omega1"], label=case)
        axes[2].plot(r["time"], r["p1"] / 1e6, label=case)
    for ax, label in zip(axes, ("x_conv [m]", "omega1 [rad/s]", "p1 [MPa]")):
        ax.set_ylabel(label)
        ax.grid(True)
    axes[0].legend()
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"ShellConveyor.ssp in {engine}: valve open, four load cases")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--engine", choices=ENGINES, default="libcosim")
    ap.add_argument("--case", nargs="+", choices=make_ssp.CASES, default=list(make_ssp.CASES))
    ap.add_argument("--ssp", type=Path, default=make_ssp.DEFAULT_OUT)
    ap.add_argument("--stop-time", type=float, default=4.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE")
    ap.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "ssp")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    for case in args.case:
        r = run(args.engine, args.ssp, case, args.stop_time, args.step, parse_set(args.set))
        write_csv(args.out / f"{args.engine}_{case}.csv", r)
        results[case] = r
        print(f"{args.engine} {case}: x_conv = {r['x_conv'][-1]:.6f} m, passes = {r['passes'][-1]}, "
              f"F_f = {r['F_f'][-1]:g} N, max p1 = {r['p1'].max() / 1e6:.3f} MPa")
    plot(args.out / f"{args.engine}.png", args.engine, results)
    print(f"wrote {args.out}/{args.engine}_*.csv and {args.engine}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
