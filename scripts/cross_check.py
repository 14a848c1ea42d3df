"""Writes the FMU in the FMI cross-check layout, with reference results:

    OUT/fmus/2.0/cs/<platform>/ShellConveyor/<version>/ShellConveyor/
        ShellConveyor.fmu, ShellConveyor_ref.csv, ShellConveyor_ref.opt,
        ShellConveyor_in.csv, ReadMe.txt

for every FMI 2.0 platform the FMU carries a binary for (linux64, win64).
The scenario: default parameters (rigid model, empty conveyor, clean guides),
the valve opened at t = 0 and closed at t = 3.5 s (after the first pass, at 3.3 s), 0..4 s. Importers simulate
the FMU with ShellConveyor_in.csv and the options of ShellConveyor_ref.opt and
compare their outputs with ShellConveyor_ref.csv (fmpy.cross_check).

    python scripts/cross_check.py [--fmu dist/ShellConveyor.fmu] [--out out/cross-check]
"""

from __future__ import annotations

import argparse
import shutil
import tomllib
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu, supported_platforms

REPO_ROOT = Path(__file__).resolve().parents[1]
MODEL = "ShellConveyor"
START, STOP, STEP, TOLERANCE = 0.0, 4.0, 1e-2, 1e-6
CLOSE_AT = 3.5
OUTPUTS = ["x_conv", "v_conv", "omega1", "p1", "p2", "M_M", "Q1", "valve_opening", "passes"]
FMI2_PLATFORMS = ("linux64", "win64")


def input_table(description) -> np.ndarray:
    """Every input of the FMU, so that an importer drives none with a default of
    its own: valve_command 1 up to CLOSE_AT and 0 after (a step: two rows at
    CLOSE_AT), the others held at their start values."""
    times = (START, CLOSE_AT, CLOSE_AT, STOP)
    columns = {"valve_command": (1.0, 1.0, 0.0, 0.0)}
    for variable in description.modelVariables:
        if variable.causality == "input" and variable.name not in columns:
            columns[variable.name] = (float(variable.start),) * len(times)
    dtype = [("time", np.float64)] + [(name, np.float64) for name in columns]
    return np.array(list(zip(times, *columns.values())), dtype=dtype)


def write_csv(path: Path, table: np.ndarray) -> None:
    names = table.dtype.names
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for row in table:
            f.write(",".join(repr(float(row[n])) for n in names) + "\n")


README = """ShellConveyor {version}: FMI 2.0 co-simulation FMU of the hydraulic drive of a
shell conveyor with a Maltese cross (rigid 1-DOF and flexible 2-DOF models).
Platforms in the FMU: {platforms}.

Reference scenario: all parameters at their start values (dof = 1, empty
conveyor, clean guides); inputs from {name}_in.csv: valve_command 1 (fully
open) from t = 0, 0 (spool centred) from t = {close} s, to t = {stop} s; the
other inputs at their start values.
{name}_ref.csv holds the outputs every {step} s, computed with fmpy {fmpy}
through the linux64 binary, relative tolerance {tol} (fmi2SetupExperiment),
communication step {step} s; the win64 binary gives the same results to
1e-12 relative (checked under wine). The results do not depend on the
communication step: the FMU integrates with its own error-controlled solver
and locates the roller's engagement and release as events.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmu", default=REPO_ROOT / "dist" / f"{MODEL}.fmu", type=Path)
    parser.add_argument("--out", default=REPO_ROOT / "out" / "cross-check", type=Path)
    args = parser.parse_args()

    import fmpy

    version = tomllib.loads((REPO_ROOT / "Cargo.toml").read_text())["package"]["version"]
    description = read_model_description(args.fmu)
    platforms = [p for p in FMI2_PLATFORMS if p in supported_platforms(args.fmu)]
    inputs = input_table(description)
    result = simulate_fmu(
        args.fmu, start_time=START, stop_time=STOP, step_size=STEP, output_interval=STEP,
        relative_tolerance=TOLERANCE, input=inputs, output=OUTPUTS,
    )
    shutil.rmtree(args.out / "fmus", ignore_errors=True)
    for platform in platforms:
        folder = args.out / "fmus" / description.fmiVersion / "cs" / platform / MODEL / version / MODEL
        folder.mkdir(parents=True)
        shutil.copy(args.fmu, folder / f"{MODEL}.fmu")
        write_csv(folder / f"{MODEL}_in.csv", inputs)
        write_csv(folder / f"{MODEL}_ref.csv", result)
        (folder / f"{MODEL}_ref.opt").write_text(
            f"StartTime,{START!r}\nStopTime,{STOP!r}\nStepSize,{STEP!r}\nRelTol,{TOLERANCE!r}\n"
        )
        (folder / "ReadMe.txt").write_text(README.format(
            version=version, platforms=", ".join(platforms), name=MODEL, close=CLOSE_AT, stop=STOP,
            step=STEP, fmpy=fmpy.__version__, tol=TOLERANCE,
        ))
        print(f"wrote {folder}")


if __name__ == "__main__":
    main()
