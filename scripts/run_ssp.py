#!/usr/bin/env python3
"""Run dist/ShellConveyor.ssp or dist/LoadingCycle.ssp in an SSP engine: libcosim, Ecos or fmpy.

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

Every run steps at a fixed h from 0 to the SSD's DefaultExperiment
stopTime (or --stop-time) and samples the SSD's output connectors after
each step (t = h, 2h, ..., stop); a connector's column is its name, or
<component>.<name> where two components have one of that name.
`--set NAME=VALUE` sets a parameter of the conveyor on top of the case
(e.g. dof=2), `--set COMPONENT.NAME=VALUE` one of another component.

With a controller in the archive (LoadingCycle.ssp), `--compare-python`
runs the same program on the archive's conveyor FMU through the
event-exact Python controller (scripts/valve_controller.py: each stop
located to 1e-6 s) and plots both; it prints the pass ends of both.

Usage: .venv/bin/python scripts/run_ssp.py [--engine libcosim|ecos|fmpy]
           [--case CASE ...] [--stop-time 4] [--step 1e-3] [--set dof=2]
           [--ssp dist/ShellConveyor.ssp | dist/LoadingCycle.ssp]
           [--compare-python] [--out out/ssp]
Writes out/ssp/<engine>_<case>.csv and out/ssp/<engine>.png (for another
archive than ShellConveyor.ssp, <archive>_<engine>_<case>.csv and
<archive>_<engine>.png).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import zipfile
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Output:
    """An output connector of a component, and its column in the results."""
    component: str
    name: str
    type: str
    column: str


def output_connectors(ssd: bytes) -> list:
    """The components' output connectors, in the SSD's order."""
    root = make_ssp.ET.fromstring(ssd)
    found = []
    for comp in root.iterfind("ssd:System/ssd:Elements/ssd:Component", make_ssp.NS):
        for c in comp.iterfind("ssd:Connectors/ssd:Connector", make_ssp.NS):
            if c.get("kind") == "output":
                found.append((comp.get("name"), c.get("name"), next(iter(c)).tag.split("}")[-1]))
    names = [name for _, name, _ in found]
    return [Output(comp, name, typ, name if names.count(name) == 1 else f"{comp}.{name}")
            for comp, name, typ in found]


def default_stop_time(ssp: Path) -> float:
    with zipfile.ZipFile(ssp) as z:
        de = make_ssp.ET.fromstring(z.read(make_ssp.DEFAULT_SSD)).find("ssd:DefaultExperiment", make_ssp.NS)
    return float(de.get("stopTime"))


def split_overrides(overrides: dict) -> dict:
    """component -> {variable: value}; a name without a component is the conveyor's."""
    out: dict = {}
    for name, value in overrides.items():
        comp, _, var = name.rpartition(".")
        out.setdefault(comp or make_ssp.COMPONENT, {})[var] = value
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
    components = {o.component for o in outputs} | set(split_overrides(overrides))
    index = {comp: ex.slave_index_from_instance_name(comp) for comp in components}
    variables = {comp: {v.name.decode(): v for v in ex.slave_variables(i)} for comp, i in index.items()}
    for comp, values in split_overrides(overrides).items():
        for name, value in values.items():
            v = variables[comp][name]
            if v.type == CosimVariableType.INTEGER.value:
                ex.integer_initial_value(index[comp], v.reference, int(value))
            else:
                ex.real_initial_value(index[comp], v.reference, float(value))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    get = {"Real": obs.last_real_values, "Integer": obs.last_integer_values, "Boolean": obs.last_boolean_values}
    refs = [(get[o.type], index[o.component], [variables[o.component][o.name].reference]) for o in outputs]
    rows = []
    for _ in range(n):
        if not ex.step():
            raise RuntimeError(f"libcosim: {get_last_error_message()}")
        rows.append([read(i, ref)[0] for read, i, ref in refs])
    return rows


def run_ecos(ssp: Path, case: str, outputs: list, n: int, step: float, overrides: dict, workdir: Path):
    from ecospy.EcosSimulation import EcosSimulation

    sim = EcosSimulation(ssp_path=str(case_archive(ssp, case, workdir)), step_size=step)
    try:
        for comp, values in split_overrides(overrides).items():
            for name, value in values.items():
                if isinstance(value, int):
                    sim.set_integer(f"{comp}::{name}", value)
                else:
                    sim.set_real(f"{comp}::{name}", float(value))
        if not sim.init(parameter_set=case):
            raise RuntimeError(f"Ecos: init with parameter set {case!r} failed")
        get = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool}
        idents = [(get[o.type], f"{o.component}::{o.name}") for o in outputs]
        rows = []
        for _ in range(n):
            sim.step()
            rows.append([read(ident) for read, ident in idents])
        sim.terminate()
    finally:
        sim.free()
    return rows


def run_fmpy(ssp: Path, case: str, outputs: list, n: int, step: float, overrides: dict, workdir: Path):
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd
    from fmpy.ssp.simulation import simulate_ssp

    archive = case_archive(ssp, case, workdir)
    # simulate_ssp takes hierarchical names: <component>.<variable>
    values = {f"{comp.name}.{p.name}": p.value for comp in read_ssd(str(archive)).system.elements
              for b in comp.parameterBindings for ps in b.parameterValues for p in ps.parameters}
    values.update({f"{comp}.{name}": str(v) for comp, vs in split_overrides(overrides).items()
                   for name, v in vs.items()})
    pset = ParameterSet(name=case)
    for name, value in values.items():
        pset.parameters.append(Parameter(name=name, value=value))
    # A step ends a hair short of stop_time * (1 - 1e-12): fmpy adds h to a float each step.
    r = simulate_ssp(str(archive), stop_time=(n - 0.5) * step, step_size=step, parameter_set=pset)
    # fmpy labels each row with the step's start time; its values are those after the step.
    return [[row[f"{o.component}.{o.name}"] for o in outputs] for row in r]


RUNNERS = {"libcosim": run_libcosim, "ecos": run_ecos, "fmpy": run_fmpy}


def run(engine: str, ssp: Path, case: str, stop_time: float | None = None, step: float = 1e-3,
        overrides: dict | None = None) -> dict:
    """column -> array over t = h..stop_time of every output connector, plus "time".
    stop_time defaults to the SSD's DefaultExperiment."""
    n = _steps(default_stop_time(ssp) if stop_time is None else stop_time, step)
    outputs = outputs_of(ssp)
    with tempfile.TemporaryDirectory() as tmp:
        rows = RUNNERS[engine](ssp, case, outputs, n, step, dict(overrides or {}), Path(tmp))
    if len(rows) != n:
        raise RuntimeError(f"{engine}: {len(rows)} steps, expected {n}")
    result = {"time": step * np.arange(1, n + 1)}
    for i, o in enumerate(outputs):
        result[o.column] = np.array([row[i] for row in rows],
                                    dtype={"Real": float, "Integer": int, "Boolean": bool}[o.type])
    return result


def pass_ends(result: dict) -> np.ndarray:
    """The communication points at which a forward pass had ended (passes went
    up in the step before; the conveyor starts at passes 0)."""
    p = result["passes"]
    return result["time"][p > np.r_[0, p[:-1]]]


def command_switches(time: np.ndarray, command: np.ndarray) -> list:
    """(t, new command) wherever the command changes."""
    i = np.flatnonzero(np.diff(command) != 0) + 1
    return [(float(time[k]), float(command[k])) for k in i]


def has_controller(ssp: Path) -> bool:
    return any(o.component == make_ssp.CONTROLLER for o in outputs_of(ssp))


def outputs_of(ssp: Path) -> list:
    with zipfile.ZipFile(ssp) as z:
        return output_connectors(z.read(make_ssp.DEFAULT_SSD))


def run_python(ssp: Path, case: str, step: float = 1e-3, overrides: dict | None = None):
    """The archive's program run by the event-exact controller of
    scripts/valve_controller.py on the archive's conveyor FMU: n_passes and
    pause are the controller FMU's start values (or overrides)."""
    import valve_controller as vc

    by_component = split_overrides(overrides or {})
    conveyor, controller = by_component.pop(make_ssp.COMPONENT, {}), by_component.pop(make_ssp.CONTROLLER, {})
    unknown = [f"{make_ssp.COMPONENT}.{k}" for k in conveyor if k != "dof"] + \
        [f"{make_ssp.CONTROLLER}.{k}" for k in controller if k not in ("n_passes", "pause")] + list(by_component)
    if unknown:
        raise SystemExit(f"the Python controller takes dof, n_passes and pause only, not {unknown}")
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(ssp) as z:
        fmu = Path(z.extract(f"resources/{make_ssp.COMPONENT}.fmu", tmp))
        ctrl = make_ssp.Fmu(Path(z.extract(f"resources/{make_ssp.CONTROLLER}.fmu", tmp)))
        program = {name: controller.get(name, ctrl.start(name)) for name in ("n_passes", "pause")}
        return vc.run(fmu, dof=int(conveyor.get("dof", 1)), step=step, passes=int(program["n_passes"]),
                      pause=float(program["pause"]), load_case=case)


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


PANELS = (("x_conv", "x_conv [m]", 1.0), ("omega1", "omega1 [rad/s]", 1.0), ("p1", "p1 [MPa]", 1e-6),
          ("valve_command", "valve_command [1]", 1.0))


def plot(path: Path, title: str, results: dict, python: dict | None = None) -> None:
    """Each case's run (solid) and, where given, the Python controller's (dashed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    first = next(iter(results.values()))
    panels = [p for p in PANELS if p[0] in first]
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(9, 2.4 * len(panels) + 1))
    for i, (case, r) in enumerate(results.items()):
        colour = f"C{i}"
        for ax, (name, _label, scale) in zip(axes, panels):
            ax.plot(r["time"], r[name] * scale, color=colour, lw=2.5, alpha=0.6, label=case)
            if python and case in python:
                d = python[case].data
                ax.plot(d["time"], d[name] * scale, color="k", ls="--", lw=0.8,
                        label="Python controller, event-exact" if i == 0 else None)
    for ax, (_name, label, _scale) in zip(axes, panels):
        ax.set_ylabel(label)
        ax.grid(True)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--engine", choices=ENGINES, default="libcosim")
    ap.add_argument("--case", nargs="+", choices=make_ssp.CASES, default=list(make_ssp.CASES))
    ap.add_argument("--ssp", type=Path, default=make_ssp.DEFAULT_OUT)
    ap.add_argument("--stop-time", type=float, default=None, help="default: the SSD's DefaultExperiment")
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE")
    ap.add_argument("--compare-python", action="store_true",
                    help="also run the archive's program by the event-exact Python controller and plot both")
    ap.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "ssp")
    args = ap.parse_args(argv)
    controlled = has_controller(args.ssp)
    if args.compare_python and not controlled:
        ap.error(f"--compare-python: {args.ssp} has no {make_ssp.CONTROLLER}")
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.engine if args.ssp.name == make_ssp.DEFAULT_OUT.name else f"{args.ssp.stem}_{args.engine}"
    overrides = parse_set(args.set)
    results, python = {}, {}
    for case in args.case:
        r = run(args.engine, args.ssp, case, args.stop_time, args.step, overrides)
        write_csv(args.out / f"{stem}_{case}.csv", r)
        results[case] = r
        print(f"{args.engine} {case}: x_conv = {r['x_conv'][-1]:.6f} m, passes = {r['passes'][-1]}, "
              f"F_f = {r['F_f'][-1]:g} N, max p1 = {r['p1'].max() / 1e6:.3f} MPa")
        if controlled:
            ends = pass_ends(r)
            print(f"  pass ends [s]: " + ", ".join(f"{t:.3f}" for t in ends))
        if args.compare_python:
            python[case] = run_python(args.ssp, case, args.step, overrides)
            exact = python[case].switch_times
            print(f"  Python event-exact pass ends [s]: " + ", ".join(f"{t:.6f}" for t in exact))
            if len(exact) == len(ends):
                print(f"  largest difference: {max(abs(a - b) for a, b in zip(ends, exact)) * 1e3:.3f} ms")
            else:
                print(f"  {len(ends)} passes in {args.engine}, {len(exact)} in Python")
    title = f"{args.ssp.name} in {args.engine}: " + (
        "ValveController's stop-and-go program" + ("\n(dashed: the Python controller, event-exact)"
                                                    if python else "")
        if controlled else "valve open, four load cases")
    plot(args.out / f"{stem}.png", title, results, python)
    print(f"wrote {args.out}/{stem}_*.csv and {stem}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
