"""What a study runs: the axes of a grid or the distributions of a Monte Carlo sample,
checked against the FMU's model description (and the FMU itself) before anything runs.

Any variable with causality parameter or input (and not constant) can be
varied; the names and types come from the model description, so the study
follows the FMU as its interface grows.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field

import numpy as np

SETTABLE_CAUSALITIES = ("parameter", "input")
SETTABLE_TYPES = ("Real", "Integer", "Enumeration", "Boolean")
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "triangular", "choice")


class StudyError(ValueError):
    """A study that cannot run as given; raised before any run starts."""


def settable_variables(model_description) -> dict:
    """name -> ScalarVariable of everything a study may set (parameters and inputs)."""
    return {v.name: v for v in model_description.modelVariables
            if v.causality in SETTABLE_CAUSALITIES and v.variability != "constant"
            and v.type in SETTABLE_TYPES}


def _unknown(name: str, known: dict) -> StudyError:
    close = difflib.get_close_matches(name, known, n=3)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    return StudyError(f"{name!r} is not a parameter or input of the FMU{hint}; "
                      f"settable: {', '.join(known)}")


def _convert(variable, text: str):
    """A value as the variable's type, or StudyError."""
    name, kind = variable.name, variable.type
    text = text.strip()
    try:
        if kind == "Real":
            value = float(text)
            if not math.isfinite(value):
                raise ValueError
            return value
        if kind in ("Integer", "Enumeration"):
            f = float(text)
            if f != int(f):
                raise ValueError
            return int(f)
        if kind == "Boolean":
            return {"true": True, "1": True, "false": False, "0": False}[text.lower()]
    except (ValueError, KeyError, OverflowError):
        pass
    raise StudyError(f"{name} = {text!r} is not a finite {kind} value")


def _check_bounds(variable, value) -> None:
    """The model description's min/max, so that a refusal names its reason."""
    if variable.type == "Boolean":
        return
    low = getattr(variable, "min", None)
    high = getattr(variable, "max", None)
    if low is not None and value < float(low):
        raise StudyError(f"{variable.name} = {value!r} is below its minimum {low}")
    if high is not None and value > float(high):
        raise StudyError(f"{variable.name} = {value!r} is above its maximum {high}")


def _split(assignment: str, what: str) -> tuple[str, str]:
    name, sep, spec = assignment.partition("=")
    if not sep or not name.strip():
        raise StudyError(f"{what} {assignment!r}: expected NAME=SPEC")
    if not spec.strip():
        raise StudyError(f"{what} {name.strip()}: no values given (empty axis)")
    return name.strip(), spec.strip()


def parse_axis(assignment: str, known: dict) -> tuple[tuple, list]:
    """One grid axis -> (names, points), each point a tuple of values.

    `name=lo:hi:n` (n evenly spaced values), `name=v1,v2,...`, or a joint
    axis of several variables that move together,
    `m_conveyor+F_N=147.75/1471.5,591/5886` (a load: mass and normal force).
    """
    name, spec = _split(assignment, "grid axis")
    names = tuple(n.strip() for n in name.split("+"))
    for n in names:
        if n not in known:
            raise _unknown(n, known)
    if len(names) > 1:
        points = []
        for part in (p for p in spec.split(",") if p.strip()):
            fields = part.split("/")
            if len(fields) != len(names):
                raise StudyError(f"grid axis {name}: point {part!r} needs {len(names)} values "
                                 f"separated by '/'")
            points.append(tuple(_convert(known[n], f) for n, f in zip(names, fields)))
    elif ":" in spec:
        variable = known[name]
        parts = spec.split(":")
        if len(parts) != 3:
            raise StudyError(f"grid axis {name}={spec}: a range is lo:hi:n")
        lo, hi = _convert(variable, parts[0]), _convert(variable, parts[1])
        try:
            n = int(parts[2])
        except ValueError:
            raise StudyError(f"grid axis {name}={spec}: n = {parts[2]!r} is not an integer") from None
        if n < 1:
            raise StudyError(f"grid axis {name}={spec}: n = {n} gives an empty axis")
        if variable.type != "Real":
            points = [(v,) for v in sorted({int(round(x)) for x in np.linspace(lo, hi, n)})]
        else:
            points = [(float(x),) for x in np.linspace(lo, hi, n)]
    else:
        points = [(_convert(known[name], part),) for part in spec.split(",") if part.strip()]
    if not points:
        raise StudyError(f"grid axis {name}: no values given (empty axis)")
    if len(set(points)) != len(points):
        raise StudyError(f"grid axis {name}: repeated values")
    for point in points:
        for n, value in zip(names, point):
            _check_bounds(known[n], value)
    return names, points


@dataclass
class Distribution:
    name: str
    kind: str
    args: tuple

    def draw(self, rng: np.random.Generator, n: int) -> list:
        k, a = self.kind, self.args
        if k == "uniform":
            x = rng.uniform(a[0], a[1], n)
        elif k == "loguniform":
            x = np.exp(rng.uniform(math.log(a[0]), math.log(a[1]), n))
        elif k == "normal":
            x = rng.normal(a[0], a[1], n)
        elif k == "triangular":
            x = rng.triangular(a[0], a[1], a[2], n)
        else:  # choice
            return [a[i] for i in rng.integers(0, len(a), n)]
        return [float(v) for v in x]


def parse_distribution(assignment: str, known: dict) -> Distribution:
    """`name=uniform:lo:hi`, `loguniform:lo:hi`, `normal:mean:sd`,
    `triangular:lo:mode:hi` (Real variables) or `choice:v1,v2,...` (any)."""
    name, spec = _split(assignment, "sample")
    if name not in known:
        raise _unknown(name, known)
    variable = known[name]
    kind, _, rest = spec.partition(":")
    if kind not in DISTRIBUTIONS:
        raise StudyError(f"sample {name}={spec}: unknown distribution {kind!r} "
                         f"(one of {', '.join(DISTRIBUTIONS)})")
    if kind == "choice":
        values = tuple(_convert(variable, v) for v in rest.split(",") if v.strip())
        if not values:
            raise StudyError(f"sample {name}: choice of no values")
        for v in values:
            _check_bounds(variable, v)
        return Distribution(name, kind, values)
    if variable.type != "Real":
        raise StudyError(f"sample {name}: {kind} needs a Real variable, {name} is {variable.type} "
                         f"(use choice:...)")
    try:
        args = tuple(float(v) for v in rest.split(":"))
    except ValueError:
        raise StudyError(f"sample {name}={spec}: arguments must be numbers") from None
    need = {"uniform": 2, "loguniform": 2, "normal": 2, "triangular": 3}[kind]
    if len(args) != need or not all(math.isfinite(v) for v in args):
        raise StudyError(f"sample {name}={spec}: {kind} takes {need} finite numbers")
    if kind in ("uniform", "loguniform") and not args[0] < args[1]:
        raise StudyError(f"sample {name}={spec}: need lo < hi")
    if kind == "loguniform" and args[0] <= 0:
        raise StudyError(f"sample {name}={spec}: loguniform needs lo > 0")
    if kind == "normal" and not args[1] > 0:
        raise StudyError(f"sample {name}={spec}: need sd > 0")
    if kind == "triangular" and not args[0] <= args[1] <= args[2] and args[0] < args[2]:
        raise StudyError(f"sample {name}={spec}: need lo <= mode <= hi, lo < hi")
    return Distribution(name, kind, args)


SCENARIOS = ("paper", "stop-and-go")


def scenario_dict(kind: str, step: float = 1e-3, stop_time: float = 4.0, tolerance=None,
                  passes: int = 3, pause: float = 1.0, t_max: float | None = None) -> dict:
    """The scenario as the runner takes it.

    paper: valve command open (1, or the study's valve_command) from t = 0
    for stop_time. stop-and-go: open until a pass ends (seen at the next
    communication point), closed for `pause`, reopened, `passes` times;
    closed for one more pause at the end.
    """
    if not step > 0:
        raise StudyError(f"communication step {step} must be > 0")
    if kind == "paper":
        if not stop_time > 0:
            raise StudyError(f"stop time {stop_time} must be > 0")
        return {"kind": "paper", "step": step, "stop_time": stop_time, "tolerance": tolerance}
    if kind in ("stop-and-go", "stop_and_go"):
        if passes < 1 or not pause > 0:
            raise StudyError("stop-and-go needs passes >= 1 and pause > 0")
        t_max = t_max if t_max is not None else passes * (10.0 + pause) + pause
        return {"kind": "stop_and_go", "step": step, "passes": passes, "pause": pause,
                "t_max": t_max, "tolerance": tolerance}
    raise StudyError(f"unknown scenario {kind!r} (one of {', '.join(SCENARIOS)})")


@dataclass
class Study:
    """The runs of a study: one dict of FMU values per run, in a fixed order."""
    runs: list
    columns: list                 # FMU variable names set by the study, in column order
    axes: list                    # grid: (names, points); sample: ((name,), None) per variable
    scenario: dict
    kind: str                     # "grid" or "monte_carlo"
    seed: int | None = None
    fixed: dict = field(default_factory=dict)

    def fingerprint(self, fmu_sha256: str) -> str:
        """Identifies the study's runs and FMU; --resume refuses parts of another study."""
        blob = json.dumps({"fmu": fmu_sha256, "scenario": self.scenario, "columns": self.columns,
                           "runs": self.runs}, sort_keys=True, default=repr)
        return hashlib.sha256(blob.encode()).hexdigest()


def _parse_fixed(assignments, known: dict) -> dict:
    fixed = {}
    for assignment in assignments or ():
        name, spec = _split(assignment, "--set")
        if name not in known:
            raise _unknown(name, known)
        fixed[name] = _convert(known[name], spec)
        _check_bounds(known[name], fixed[name])
    return fixed


def build_study(model_description, scenario: dict, grid=None, sample=None, runs: int | None = None,
                seed: int | None = None, fixed=None, dof=None) -> Study:
    """Parses and checks the study's description against the model description.

    dof: a list of model variants (each becomes a value of the `dof` axis).
    """
    known = settable_variables(model_description)
    fixed_values = _parse_fixed(fixed, known)
    if grid and sample:
        raise StudyError("give either --grid or --sample, not both")
    if not grid and not sample:
        raise StudyError("nothing to vary: give --grid NAME=SPEC ... or --sample NAME=DIST ...")
    dofs = [int(d) for d in (dof or [])]
    if dofs and "dof" not in known:
        raise StudyError("the FMU has no parameter dof")
    for d in dofs:
        _check_bounds(known["dof"], d)

    if grid:
        axes = [parse_axis(a, known) for a in grid]
        if dofs:
            axes.append((("dof",), [(d,) for d in dofs]))
        names = [n for axis_names, _ in axes for n in axis_names]
        repeated = {n for n in names if names.count(n) > 1} | (set(names) & set(fixed_values))
        if repeated:
            raise StudyError(f"set more than once: {', '.join(sorted(repeated))}")
        columns = names + list(fixed_values)
        all_runs = []
        for combo in itertools.product(*(points for _, points in axes)):
            values = {n: v for axis_names, point in zip((a for a, _ in axes), combo)
                      for n, v in zip(axis_names, point)}
            all_runs.append(dict(values, **fixed_values))
        return Study(all_runs, columns, axes, scenario, "grid", fixed=fixed_values)

    if runs is None or runs < 1:
        raise StudyError("--sample needs --runs N with N >= 1")
    if seed is None:
        raise StudyError("--sample needs --seed S so that the sample can be drawn again")
    dists = [parse_distribution(a, known) for a in sample]
    names = [d.name for d in dists] + (["dof"] if dofs else [])
    repeated = {n for n in names if names.count(n) > 1} | (set(names) & set(fixed_values))
    if repeated:
        raise StudyError(f"set more than once: {', '.join(sorted(repeated))}")
    rng = np.random.Generator(np.random.PCG64(seed))
    drawn = {d.name: d.draw(rng, runs) for d in dists}
    if dofs:
        drawn["dof"] = [dofs[i % len(dofs)] for i in range(runs)]
    columns = names + list(fixed_values)
    all_runs = [dict({n: drawn[n][i] for n in names}, **fixed_values) for i in range(runs)]
    return Study(all_runs, columns, [((n,), None) for n in names], scenario, "monte_carlo",
                 seed=seed, fixed=fixed_values)


def probe_values(study: Study) -> list[dict]:
    """The value sets that must pass the FMU's checks before the study starts.

    Each axis's values (for a sample: the smallest and largest drawn value
    of each variable) one at a time, on top of the fixed values, with
    everything else at its start value; and the first run as a whole.
    Combinations that only fail together are recorded as failed runs.
    """
    probes = [dict(study.fixed)]
    for names, points in study.axes:
        if points is None:
            drawn = sorted({run[names[0]] for run in study.runs})
            points = [(drawn[0],), (drawn[-1],)]
        for point in points:
            probes.append(dict(study.fixed, **dict(zip(names, point))))
    probes.append(dict(study.runs[0]))
    unique, seen = [], set()
    for p in probes:
        key = json.dumps(p, sort_keys=True)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def check_against_fmu(study: Study, runner) -> None:
    """Initializes the FMU with each probe; the first refusal stops the study."""
    for values in probe_values(study):
        try:
            runner.check(values, study.scenario)
        except Exception as e:  # RunFailed carries the FMU's message
            shown = ", ".join(f"{k} = {v!r}" for k, v in values.items()) or "the start values"
            raise StudyError(f"the FMU refuses {shown}: {e}") from None
