"""The ShellConveyor FMU in two more importers, against fmpy.

- fmi-sim 0.7.0 (crates.io, an FMI simulator written independently of fmpy),
  through its command line;
- fmi-rs 0.3.4 (the Rust library of the fmpy authors), through the small
  runner in tests/importers/fmi_rs_probe, which also validates the model
  description with fmi-rs.

Both binaries are built by `bash scripts/importers.sh`, which runs this file
with their paths in $SHELL_CONVEYOR_FMI_SIM and $SHELL_CONVEYOR_FMI_RS_PROBE.
Without them the tests fail; they do not skip.

One load case per model, 0..4 s, communication step 1 ms, valve command 1:
every Real output of both importers must agree with fmpy at every
communication point to 1e-5 of the signal's range in fmpy's result. fmi-sim
also runs the Model Exchange interface, with its forward Euler, against
fmpy's Euler at the same step. (The fmi-rs probe drives Co-Simulation only.)
"""

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import conveyor_cases as cc

FMI_SIM_ENV = "SHELL_CONVEYOR_FMI_SIM"
FMI_RS_PROBE_ENV = "SHELL_CONVEYOR_FMI_RS_PROBE"

RUNS = [(1, "empty_clean"), (2, "full_dirty")]
RUN_IDS = [cc.run_name(dof, case) for dof, case in RUNS]
IMPORTERS = ("fmi-sim", "fmi-rs")

STEP = cc.OUTPUT_INTERVAL
STOP = cc.STOP_TIME
# Largest |importer - fmpy| allowed, relative to the range of fmpy's signal.
REL_TOL = 1e-5

# fmi-sim: no Rust backtraces on errors, and the FMU's log messages (which it
# logs through the `log` crate) at level warn and above on stderr.
FMI_SIM_ENVIRONMENT = {"RUST_BACKTRACE": "0", "RUST_LIB_BACKTRACE": "0", "RUST_LOG": "warn"}


def importer_binary(env_var: str, what: str) -> Path:
    path = os.environ.get(env_var)
    if not path:
        pytest.fail(
            f"${env_var} is not set: run `bash scripts/importers.sh`, which builds {what} "
            f"and runs these tests with it",
            pytrace=False,
        )
    if not os.access(path, os.X_OK):
        pytest.fail(f"${env_var}={path} is not an executable: run `bash scripts/importers.sh`", pytrace=False)
    return Path(path)


@pytest.fixture(scope="session")
def fmi_sim() -> Path:
    return importer_binary(FMI_SIM_ENV, "fmi-sim 0.7.0")


@pytest.fixture(scope="session")
def fmi_rs_probe() -> Path:
    return importer_binary(FMI_RS_PROBE_ENV, "the fmi-rs probe")


def start_values(dof: int, case: str) -> dict:
    """The same start values fmpy gets from ConveyorFMU.simulate."""
    return {"dof": dof, "valve_command": cc.VALVE_COMMAND, **cc.LOAD_CASES[case]}


def literal(value) -> str:
    """A start value on a command line: repr of a float round-trips exactly."""
    return repr(float(value)) if isinstance(value, float) else str(value)


def run_fmi_sim(binary: Path, fmu: Path, out: Path, values: dict) -> subprocess.CompletedProcess:
    # --output-interval is fmi-sim's communication step (its --step is not used
    # for co-simulation); stdout has one line per recorded step, not kept.
    cmd = [str(binary), "--model", str(fmu), "-o", str(out), "co-simulation",
           "-s", "0", "-f", literal(STOP), "--output-interval", literal(STEP)]
    for name, value in values.items():
        cmd += ["--init-values", f"{name}={literal(value)}"]
    return subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env={**os.environ, **FMI_SIM_ENVIRONMENT}, timeout=300)


def run_fmi_rs_probe(binary: Path, fmu: Path, out: Path, values: dict) -> subprocess.CompletedProcess:
    cmd = [str(binary), str(fmu), "0", literal(STOP), literal(STEP), str(out)]
    cmd += [f"{name}={literal(value)}" for name, value in values.items()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def read_importer_csv(path: Path) -> dict:
    """Columns of a CSV with a header line, as float arrays (Booleans true/false -> 1/0)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]

    def number(s: str) -> float:
        word = s.strip().lower()
        return 1.0 if word == "true" else 0.0 if word == "false" else float(s)

    columns = list(zip(*body)) if body else [()] * len(header)
    return {name: np.array([number(s) for s in col], dtype=float) for name, col in zip(header, columns)}


def grid_index(t: np.ndarray) -> np.ndarray:
    """Index k of the communication point k*STEP of each time; -1 for times off the grid."""
    k = np.rint(np.asarray(t, dtype=float) / STEP).astype(np.int64)
    on_grid = np.abs(t - k * STEP) <= 1e-9 * np.maximum(1.0, np.abs(t))
    return np.where(on_grid, k, -1)


@pytest.fixture(scope="session")
def importer_runs(conveyor, fmu_path, fmi_sim, fmi_rs_probe, tmp_path_factory):
    """Both importers and fmpy on the cases of RUNS, run once.

    Returns {(importer, dof, case): (completed process, columns or None)} and
    {(dof, case): fmpy result} under the key "fmpy".
    """
    out_dir = tmp_path_factory.mktemp("importers")
    runs = {"fmpy": {}}
    for dof, case in RUNS:
        values = start_values(dof, case)
        runs["fmpy"][(dof, case)] = conveyor.simulate(case, dof)
        for importer, run, binary in (("fmi-sim", run_fmi_sim, fmi_sim),
                                      ("fmi-rs", run_fmi_rs_probe, fmi_rs_probe)):
            out = out_dir / f"{importer}_{cc.run_name(dof, case)}.csv"
            proc = run(binary, fmu_path, out, values)
            runs[(importer, dof, case)] = (proc, read_importer_csv(out) if out.is_file() else None)
    return runs


def completed_run(importer_runs, importer, dof, case) -> dict:
    proc, columns = importer_runs[(importer, dof, case)]
    assert proc.returncode == 0 and columns is not None, (
        f"{importer} failed on {cc.run_name(dof, case)} (exit code {proc.returncode}):\n"
        f"{proc.stdout or ''}{proc.stderr}")
    return columns


# --- the runs ------------------------------------------------------------------

@pytest.mark.parametrize("dof, case", RUNS, ids=RUN_IDS)
def test_fmi_rs_validation_reports_no_problem(importer_runs, dof, case):
    proc, _ = importer_runs[("fmi-rs", dof, case)]
    # The probe prints "validation problems: N" and one "VALIDATION: ..." line
    # per problem, and exits 1 (after simulating) if there are any.
    problems = [line for line in proc.stdout.splitlines() if line.startswith("VALIDATION:")]
    assert problems == [], "fmi-rs validation found problems:\n" + "\n".join(problems)
    assert "validation problems: 0" in proc.stdout.splitlines(), proc.stdout + proc.stderr
    assert proc.returncode == 0, f"exit code {proc.returncode}:\n{proc.stdout}{proc.stderr}"


@pytest.mark.parametrize("importer", IMPORTERS)
@pytest.mark.parametrize("dof, case", RUNS, ids=RUN_IDS)
def test_agrees_with_fmpy(importer_runs, conveyor, importer, dof, case):
    columns = completed_run(importer_runs, importer, dof, case)
    reference = importer_runs["fmpy"][(dof, case)]

    k_ref = grid_index(reference["time"])
    k_imp = grid_index(columns["time"])
    assert (k_ref >= 0).all() and (k_imp >= 0).all(), "times off the 1 ms communication grid"
    common, i_ref, i_imp = np.intersect1d(k_ref, k_imp, assume_unique=True, return_indices=True)
    # Every communication point of 0..4 s, in both.
    assert len(common) == len(k_ref) == round(STOP / STEP) + 1, (
        f"{len(common)} common times; fmpy has {len(k_ref)}, {importer} {len(k_imp)}")

    md = conveyor.model_description
    real_outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    compared = [name for name in real_outputs if name in columns]
    assert {"x_conv", "v_conv", "p1", "omega1"} <= set(compared), f"{importer} has only {sorted(columns)}"

    errors = {}
    for name in compared:
        ref = np.asarray(reference[name], dtype=float)[i_ref]
        got = columns[name][i_imp]
        span = np.ptp(ref)
        # A constant signal: relative to its magnitude (or absolute if 0).
        scale = span if span > 0 else max(float(np.max(np.abs(ref))), 1.0)
        errors[name] = float(np.max(np.abs(got - ref)) / scale)
    worst = max(errors, key=errors.get)
    print(f"{importer} {cc.run_name(dof, case)}: {len(compared)} Real outputs, "
          f"max error/range {errors[worst]:.3g} ({worst})")
    bad = {name: e for name, e in errors.items() if not e <= REL_TOL}
    assert bad == {}, f"{importer} differs from fmpy by more than {REL_TOL} of the range:\n" + "\n".join(
        f"  {name}: {e:.3g}" for name, e in sorted(bad.items(), key=lambda kv: -kv[1]))


@pytest.mark.parametrize("importer", IMPORTERS)
@pytest.mark.parametrize("dof, case", RUNS, ids=RUN_IDS)
def test_one_pitch_in_4_s(importer_runs, conveyor, importer, dof, case):
    columns = completed_run(importer_runs, importer, dof, case)
    assert abs(columns["time"][-1] - STOP) <= 1e-9, f"last time {columns['time'][-1]}"
    expected = cc.x_step(conveyor.case_parameters(case, dof))
    x_end = columns["x_conv"][-1]
    assert abs(x_end - expected) <= 1e-6, f"x_conv(4 s) = {x_end:.9f} m, x_step = {expected:.9f} m"


# --- a bad start value -----------------------------------------------------------

def test_fmi_sim_does_not_accept_dof_3_silently(fmi_sim, fmu_path, tmp_path):
    # fmi-sim 0.7.0 ignores the status of the setters for --init-values:
    # src/sim/fmi2/cs.rs, SimApplyStartValues::apply_start_values, line 47:
    #     self.inst.set_array(&[*vr], ary);
    # (the Result is dropped inside a for_each). It fails here only because
    # our FMU enters the Error state on the rejected fmi2SetInteger and then
    # refuses fmi2SetupExperiment; an FMU that just returned fmi2Error from
    # the setter would be simulated with its default dof. So check what the
    # FMU logged, which fmi-sim prints at RUST_LOG=warn, as well as the exit code.
    values = {**start_values(2, "full_dirty"), "dof": 3}
    proc = run_fmi_sim(fmi_sim, fmu_path, tmp_path / "dof3.csv", values)
    assert "dof = 3 must be 1 or 2" in proc.stderr, f"no error about dof = 3 in the log:\n{proc.stderr}"
    assert proc.returncode != 0, f"fmi-sim exited 0 with dof = 3:\n{proc.stderr}"


# --- Model Exchange --------------------------------------------------------------

EULER_STEP = 1e-4


def run_fmi_sim_model_exchange(binary: Path, fmu: Path, out: Path, values: dict) -> subprocess.CompletedProcess:
    # fmi-sim integrates Model Exchange FMUs with forward Euler at --step.
    cmd = [str(binary), "--model", str(fmu), "-o", str(out), "model-exchange",
           "-s", "0", "-f", literal(STOP), "--step", literal(EULER_STEP), "--output-interval", literal(STEP)]
    for name, value in values.items():
        cmd += ["--init-values", f"{name}={literal(value)}"]
    return subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env={**os.environ, **FMI_SIM_ENVIRONMENT}, timeout=300)


def test_fmi_sim_model_exchange_agrees_with_fmpy_euler(fmi_sim, fmu_path, conveyor, tmp_path):
    """Both importers' forward Euler at the same step: the same sequence of
    model evaluations and events, so the same result; and the pass complete."""
    dof, case = 1, "empty_clean"
    out = tmp_path / "fmi-sim-me.csv"
    proc = run_fmi_sim_model_exchange(fmi_sim, fmu_path, out, start_values(dof, case))
    assert proc.returncode == 0 and out.is_file(), proc.stderr
    columns = read_importer_csv(out)
    reference = conveyor.simulate(case, dof, fmi_type="ModelExchange", solver="Euler", step_size=EULER_STEP)
    # Compare at the output points; both also write samples at events (fmi-sim
    # the value before and after): keep the last sample of each output point.
    t, t_ref = columns["time"], np.asarray(reference["time"], dtype=float)
    last = np.append(t[1:] != t[:-1], True) & (grid_index(t) >= 0)
    last_ref = np.append(t_ref[1:] != t_ref[:-1], True) & (grid_index(t_ref) >= 0)
    assert np.array_equal(t[last], t_ref[last_ref]), "the same output points"
    for name in ("x_conv", "v_conv", "omega1", "p1", "p2"):
        got = columns[name][last]
        ref = np.asarray(reference[name], dtype=float)[last_ref]
        error = float(np.max(np.abs(got - ref)) / np.ptp(ref))
        print(f"fmi-sim model-exchange vs fmpy Euler, {name}: {error:.3g} of the range")
        assert error <= 1e-9, f"{name}: {error:.3g}"
    assert columns["passes"][-1] == 1
    assert abs(columns["x_conv"][-1] - cc.x_step(conveyor.case_parameters(case, dof))) <= 1e-12
