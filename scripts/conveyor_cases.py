"""Shared helpers for running the ShellConveyor FMU through fmpy.

Used by scripts/run_paper.py and by the pytest suite in tests/python: the load
cases of model documentation §5, running one case, writing and reading result CSVs, and
the characteristic values of a run (pass end, pressure peak, ...).
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FMU = REPO_ROOT / "dist" / "ShellConveyor.fmu"
FMU_ENV_VAR = "SHELL_CONVEYOR_FMU"

# The paper's scenario: valve command 1 from t = 0, 0..4 s.
STOP_TIME = 4.0
OUTPUT_INTERVAL = 1e-3
VALVE_COMMAND = 1.0
DOFS = (1, 2)

# model documentation §5. Inputs of the study, not results: only F_f = f*F_N and the
# conveyor mass enter the model; f is given as F_f/F_N so F_f is exact.
LOAD_CASES = {
    "empty_clean": {"m_conveyor": 147.75, "F_N": 1471.5, "f": 100.0 / 1471.5},
    "empty_dirty": {"m_conveyor": 147.75, "F_N": 1471.5, "f": 1063.0 / 1471.5},
    "full_clean": {"m_conveyor": 591.0, "F_N": 5886.0, "f": 400.0 / 5886.0},
    "full_dirty": {"m_conveyor": 591.0, "F_N": 5886.0, "f": 4250.0 / 5886.0},
}
CASE_NAMES = tuple(LOAD_CASES)

# Skip the start transient (spool opening, pressure build-up) for min omega1.
START_TRANSIENT_END = 0.5


def friction_force(case: str) -> float:
    """F_f = f*F_N of a load case [N]."""
    c = LOAD_CASES[case]
    return c["f"] * c["F_N"]


def run_name(dof: int, case: str) -> str:
    return f"dof{dof}_{case}"


def find_fmu(path: str | os.PathLike | None = None) -> Path:
    """The FMU to use: the given path, else $SHELL_CONVEYOR_FMU, else dist/."""
    if path is None:
        path = os.environ.get(FMU_ENV_VAR) or DEFAULT_FMU
    return Path(path)


class ConveyorFMU:
    """The FMU extracted once, with its model description.

    simulate_fmu would unzip the archive again for every run; with a few
    dozen short runs that overhead dominates, so extract once and reuse.
    Use as a context manager (or call close()) to remove the extracted copy.
    """

    def __init__(self, fmu_path: str | os.PathLike):
        self.fmu_path = Path(fmu_path)
        if not self.fmu_path.is_file():
            raise FileNotFoundError(f"FMU not found: {self.fmu_path}")
        self.model_description = read_model_description(str(self.fmu_path))
        self.unzipdir = extract(str(self.fmu_path))
        variables = self.model_description.modelVariables
        self.output_names = [v.name for v in variables if v.causality == "output"]
        # Start values of the parameters: the values every run uses unless a
        # load case overrides them.
        self.parameters = {
            v.name: _parse_start(v) for v in variables
            if v.causality == "parameter" and v.start is not None
        }

    def close(self) -> None:
        if self.unzipdir is not None:
            shutil.rmtree(self.unzipdir, ignore_errors=True)
            self.unzipdir = None

    def __enter__(self) -> "ConveyorFMU":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def case_parameters(self, case: str, dof: int) -> dict:
        """All parameter values of a run (model defaults + load case + dof)."""
        params = dict(self.parameters)
        params.update(LOAD_CASES[case])
        params["dof"] = dof
        return params

    def simulate(self, case: str, dof: int, output_interval: float = OUTPUT_INTERVAL,
                 stop_time: float = STOP_TIME, start_values: dict | None = None,
                 tolerance: float | None = None, **fmpy_options) -> np.ndarray:
        """Run one load case; returns fmpy's structured array (time + all outputs).

        For co-simulation fmpy uses output_interval as the communication step;
        step_size is passed as well so the intent is explicit. `tolerance`
        (fmi2SetupExperiment) defaults to the FMU's DefaultExperiment.
        Further options go to simulate_fmu, e.g. fmi_type='ModelExchange'
        and solver='Euler' with step_size.
        """
        values = {"dof": dof, "valve_command": VALVE_COMMAND, **LOAD_CASES[case]}
        if start_values:
            values.update(start_values)
        return simulate_fmu(
            self.unzipdir,
            model_description=self.model_description,
            start_time=0.0,
            stop_time=stop_time,
            output_interval=output_interval,
            start_values=values,
            output=self.output_names,
            relative_tolerance=tolerance,
            **{"step_size": output_interval, **fmpy_options},
        )


def _parse_start(variable):
    if variable.type in ("Real", "Float64"):
        return float(variable.start)
    if variable.type in ("Integer", "Int32", "Enumeration"):
        return int(variable.start)
    if variable.type == "Boolean":
        return variable.start in ("true", "1")
    return variable.start


# --- geometry from the parameters (model documentation §2.1) ------------------------------

def x_step(params: dict) -> float:
    """Conveyor travel per roller pass: (i_const/i13)*2*pi/n, i_const = i13*i_out*r10."""
    i_const = params["i13"] * params["i_out"] * params["r10"]
    return i_const / params["i13"] * 2.0 * math.pi / params["n_slots"]


def engagement_half_angle(params: dict) -> float:
    """alpha_e = pi/2 - pi/n: a roller is in its slot while |alpha| <= alpha_e."""
    return math.pi / 2.0 - math.pi / params["n_slots"]


# --- CSV ---------------------------------------------------------------------

def write_csv(path: str | os.PathLike, result: np.ndarray) -> None:
    """One column per field of the result, header line with the names."""
    names = result.dtype.names
    columns = []
    fmts = []
    for name in names:
        col = result[name]
        if col.dtype.kind in "biu":
            columns.append(col.astype(np.int64))
            fmts.append("%d")
        else:
            columns.append(col.astype(np.float64))
            fmts.append("%.17g")
    table = np.column_stack(columns).astype(object)
    np.savetxt(path, table, fmt=fmts, delimiter=",", header=",".join(names), comments="")


def read_csv(path: str | os.PathLike) -> np.ndarray:
    """Read a CSV written by write_csv into a structured array (all float)."""
    return np.genfromtxt(path, delimiter=",", names=True, dtype=np.float64, deletechars="")


# --- characteristic values of a run ------------------------------------------

def _refine_extremum(t: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """Vertex of the parabola through samples i-1, i, i+1.

    The output grid (1 ms) is coarse against the 70 ms start peak; the
    parabola recovers the peak value and time to well below a sample.
    """
    if i == 0 or i == len(y) - 1:
        return float(t[i]), float(y[i])
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    denom = y0 - 2.0 * y1 + y2
    if denom == 0.0:
        return float(t[i]), float(y1)
    s = 0.5 * (y0 - y2) / denom  # vertex offset in samples, |s| <= 0.5
    h = t[i + 1] - t[i]
    return float(t[i] + s * h), float(y1 - 0.25 * (y0 - y2) * s)


def peak(t: np.ndarray, y: np.ndarray, mask: np.ndarray | None = None,
         kind: str = "max") -> tuple[float, float]:
    """(time, value) of the max (or min) of y over mask, refined between samples."""
    y = np.asarray(y, dtype=float)
    if mask is None:
        mask = np.ones(len(y), dtype=bool)
    idx = np.flatnonzero(mask)
    sel = y[idx]
    j = idx[np.argmax(sel) if kind == "max" else np.argmin(sel)]
    return _refine_extremum(np.asarray(t, dtype=float), y, int(j))


def pass_end_time(result, params: dict) -> float:
    """Time the first pass ends: engaged turns false.

    The sample where `engaged` drops brackets the edge; alpha is continuous
    there (it only wraps at +-pi/z), so interpolating alpha = alpha_e locates
    the edge within the sample.
    """
    t = np.asarray(result["time"], dtype=float)
    engaged = np.asarray(result["engaged"]).astype(bool)
    drops = np.flatnonzero(engaged[:-1] & ~engaged[1:])
    if len(drops) == 0:
        return math.nan
    i = int(drops[0])
    a0, a1 = float(result["alpha"][i]), float(result["alpha"][i + 1])
    ae = engagement_half_angle(params)
    if a0 <= ae <= a1 and a1 > a0:
        return float(t[i] + (ae - a0) / (a1 - a0) * (t[i + 1] - t[i]))
    return float(t[i + 1])


def mid_pass_time(result) -> float:
    """Time of the middle of the first pass: alpha crosses 0 while engaged."""
    t = np.asarray(result["time"], dtype=float)
    a = np.asarray(result["alpha"], dtype=float)
    engaged = np.asarray(result["engaged"]).astype(bool)
    ups = np.flatnonzero(engaged[:-1] & engaged[1:] & (a[:-1] < 0.0) & (a[1:] >= 0.0))
    if len(ups) == 0:
        return math.nan
    i = int(ups[0])
    return float(t[i] + (0.0 - a[i]) / (a[i + 1] - a[i]) * (t[i + 1] - t[i]))


def value_at(result, name: str, time: float) -> float:
    """Linear interpolation of one signal at a time."""
    return float(np.interp(time, np.asarray(result["time"], dtype=float),
                           np.asarray(result[name], dtype=float)))


# name, header for the printed table, format, unit factor for printing
SUMMARY_FIELDS = (
    ("p1_end_Pa", "p1(4s) [MPa]", "{:.5f}", 1e-6),
    ("p1_max_Pa", "max p1 [MPa]", "{:.5f}", 1e-6),
    ("t_p1_max_s", "t(max p1) [s]", "{:.4f}", 1.0),
    ("t_pass_end_s", "pass end [s]", "{:.4f}", 1.0),
    ("v_max_m_s", "max v [m/s]", "{:.5f}", 1.0),
    ("omega1_min_rad_s", "min w1 [rad/s]", "{:.3f}", 1.0),
    ("x_end_m", "x(4s) [m]", "{:.6f}", 1.0),
    ("p1_mid_pass_Pa", "p1 mid-pass [MPa]", "{:.5f}", 1e-6),
)


def summarize(result, params: dict) -> dict:
    """Characteristic values of one run in SI units (keys of SUMMARY_FIELDS)."""
    t = np.asarray(result["time"], dtype=float)
    t_pmax, p_max = peak(t, result["p1"])
    _, w_min = peak(t, result["omega1"], mask=t > START_TRANSIENT_END, kind="min")
    _, v_max = peak(t, result["v_conv"])
    t_mid = mid_pass_time(result)
    return {
        "p1_end_Pa": float(result["p1"][-1]),
        "p1_max_Pa": p_max,
        "t_p1_max_s": t_pmax,
        "t_pass_end_s": pass_end_time(result, params),
        "v_max_m_s": v_max,
        "omega1_min_rad_s": w_min,
        "x_end_m": float(result["x_conv"][-1]),
        "p1_mid_pass_Pa": value_at(result, "p1", t_mid) if math.isfinite(t_mid) else math.nan,
    }
