#!/usr/bin/env python3
"""External valve controller for the ShellConveyor FMU: an fmpy master loop.

The controller drives the input `valve_command` of the co-simulation FMU
through fmpy's FMU2Slave:

  open (command 1) -> a roller pass completes (output `bed` increments as
  the cross locks on the next bed) -> close (command 0) at that instant -> keep closed for a loading pause
  -> reopen -> ... until N passes are done; after the last pass the valve
  stays closed for one more pause and the run ends.

Event-exact switching by rollback. At the start of every communication step
the controller saves the FMU state (fmi2GetFMUstate). When `passes` has
changed at the end of a step, the pass ended somewhere inside it: the
controller restores the saved state and bisects the step (restore, doStep
to the midpoint, look at `bed`) until the bracket [lo, hi] is at most
1e-6 s wide, then steps exactly to hi (the first time known to lie after the
end of the pass) and closes the valve there. States it no longer needs are
freed at once. doStep is called with noSetFMUStatePriorToCurrentPoint =
false because the controller may go back.

Communication points: the grid k*step, plus the switching times (close at
the located pass end, reopen at close + pause), which are stepped to
exactly; after a switch the master returns to the grid.

Bed selection (`select_bed`, `--bed K`): the distributor is reversible
(valve_command in [-1, 1]), so the controller can bring bed K to the rammer
the shortest way - forwards or backwards, on a chain of `--beds N` beds
(without --beds the chain is treated as open: straight to K) - and stop
there. A bed is reached when the FMU's output `locked` is true and `bed`
equals its number (`bed` changes only when the cross locks, forwards and
backwards alike); that moment is located by the same rollback and
bisection. `select_bed` can
also drive by hand (valve centred, a crank torque on `M_hand`).

Event-exact switching by early return (--fmi3). The FMI 3.0 FMU
(dist/ShellConveyor-fmi3.fmu), instantiated through fmpy's FMU3Slave with
eventModeUsed and earlyReturnAllowed, ends fmi3DoStep at every zone edge and
spool rest on the way (earlyReturn, lastSuccessfulTime = the event time,
eventHandlingNeeded). The controller enters Event Mode there, closes the
valve if a pass has just ended, and goes on in Step Mode: no saved states,
no rollback, no bisection. --compare runs both and prints the differences.

Usage:
  .venv/bin/python scripts/valve_controller.py [--fmu PATH] [--dof 1|2]
      [--step 1e-3] [--passes 3] [--pause 2.0] [--load-case empty_clean]
      [--out out/] [--fmi3 | --compare]
  .venv/bin/python scripts/valve_controller.py --bed K [--beds N] ...

Writes <out>/valve_controller_dof<d>_<case>.csv (one row per communication
point) and .png (x_conv, omega1, p1 and p2, valve_opening vs time) and
prints a summary: switching times, rest positions, final displacement, and
the behaviour after each close that model documentation §8.3 describes (swing-back,
outlet pressure peak, net motor angle, creep).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)
from fmpy.fmi3 import FMU3Slave

sys.path.insert(0, str(Path(__file__).resolve().parent))
import conveyor_cases as cc  # noqa: E402  (load-case table, model documentation §5)
from studies.runner import fmu_message  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FMU = REPO_ROOT / "dist" / "ShellConveyor.fmu"
DEFAULT_FMU3 = REPO_ROOT / "dist" / "ShellConveyor-fmi3.fmu"

# Bisection stops when the bracket of the pass end is this narrow [s].
SWITCH_TOLERANCE = 1e-6

# Outputs recorded at every accepted communication point.
REAL_OUTPUTS = ("x_conv", "v_conv", "phi1", "omega1", "alpha", "p1", "p2",
                "valve_opening", "M_M", "Q1", "Q2")
DISCRETE_OUTPUTS = (("engaged", np.bool_), ("passes", np.int64), ("locked", np.bool_), ("bed", np.int64))
COLUMNS = ("time", "valve_command") + REAL_OUTPUTS + tuple(n for n, _ in DISCRETE_OUTPUTS)
DTYPE = [(c, np.float64) for c in COLUMNS[:-len(DISCRETE_OUTPUTS)]] + list(DISCRETE_OUTPUTS)


class _Slave:
    """What both controllers' FMU wrappers share: lookup, life cycle, clean-up."""

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def passes(self) -> int:
        return self.get("passes")

    def bed(self) -> int:
        return self.get("bed")

    def locked(self) -> bool:
        return self.get("locked")

    def outputs(self) -> tuple:
        """(real outputs..., engaged, passes, locked, bed), in the order of COLUMNS."""
        return tuple(self.reals(self._real_vrs)) + tuple(self.get(n) for n, _ in DISCRETE_OUTPUTS)

    def default_tolerance(self) -> float:
        de = self.model_description.defaultExperiment
        return float(de.tolerance) if de is not None and de.tolerance else 1e-6

    def stop(self) -> None:
        if self.instantiated:
            self.slave.terminate()
            self.slave.freeInstance()
            self.instantiated = False

    def close(self) -> None:
        self.stop()
        if self._owns_unzipdir and self.unzipdir is not None:
            shutil.rmtree(self.unzipdir, ignore_errors=True)
            self.unzipdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ConveyorSlave(_Slave):
    """The FMU as an FMU2Slave, addressed by variable name.

    Extracting the archive once and instantiating several times (the tests
    do) is cheap; pass `unzipdir` and `model_description` to reuse them.
    """

    def __init__(self, fmu_path=DEFAULT_FMU, unzipdir=None, model_description=None,
                 instance_name="valve_controller", log_events=False):
        self.fmu_path = Path(fmu_path)
        self.model_description = model_description or read_model_description(str(self.fmu_path))
        self._owns_unzipdir = unzipdir is None
        self.unzipdir = unzipdir or extract(str(self.fmu_path))
        md = self.model_description
        self.variables = {v.name: v for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        self._real_vrs = [self.vr(n) for n in REAL_OUTPUTS]
        self._vr_command = self.vr("valve_command")
        self.reals = self.slave.getReal
        self.instantiated = False
        # Bookkeeping of FMU states, so that leaks show.
        self.states_live = 0
        self.states_max = 0
        # log_events: collect the FMU's logEvents messages in self.log.
        self.log_events = log_events
        self.log: list[str] = []
        self._callbacks = None


    # --- life cycle ---------------------------------------------------------

    def start(self, parameters: dict, start_time: float = 0.0, tolerance: float | None = None,
              valve_command: float = 1.0) -> None:
        """instantiate, set parameters, setupExperiment, initialise."""
        s = self.slave
        if self.log_events:
            # Called directly, not through fmpy's native proxy, whose one slot
            # per process the last instance (or simulate_fmu) would take.
            def logger(env, instance, status, category, message):
                self.log.append(fmu_message(message))
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(logger)
            cb.allocateMemory = defaultCallbacks.allocateMemory
            cb.freeMemory = defaultCallbacks.freeMemory
            self._callbacks = cb  # keep alive as long as the instance
            s.instantiate(callbacks=cb, loggingOn=False)
            # This FMU starts with every category flagged on and
            # fmi2SetDebugLogging(true, [c]) only adds c to them: switch all
            # off first, then logEvents on (else solver statistics flood in).
            s.setDebugLogging(False, [])
            s.setDebugLogging(True, ["logEvents"])
        else:
            s.instantiate()
        self.instantiated = True
        s.setupExperiment(tolerance=tolerance if tolerance is not None else self.default_tolerance(),
                          startTime=start_time)
        for name, value in parameters.items():
            self.set(name, value)
        self.set("valve_command", valve_command)
        s.enterInitializationMode()
        s.exitInitializationMode()


    # --- values -------------------------------------------------------------

    def set(self, name: str, value) -> None:
        v = self.variables[name]
        if v.type == "Real":
            self.slave.setReal([v.valueReference], [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            self.slave.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean([v.valueReference], [bool(value)])
        else:
            raise TypeError(f"{name}: unsupported type {v.type}")

    def get(self, name: str):
        v = self.variables[name]
        if v.type == "Real":
            return self.slave.getReal([v.valueReference])[0]
        if v.type in ("Integer", "Enumeration"):
            return self.slave.getInteger([v.valueReference])[0]
        if v.type == "Boolean":
            return bool(self.slave.getBoolean([v.valueReference])[0])
        raise TypeError(f"{name}: unsupported type {v.type}")

    def set_command(self, command: float) -> None:
        self.slave.setReal([self._vr_command], [float(command)])

    # --- stepping -----------------------------------------------------------

    def do_step(self, t: float, h: float) -> None:
        # The master may restore an earlier state: tell the FMU so.
        self.slave.doStep(t, h, noSetFMUStatePriorToCurrentPoint=False)

    def get_state(self):
        state = self.slave.getFMUstate()
        self.states_live += 1
        self.states_max = max(self.states_max, self.states_live)
        return state

    def set_state(self, state) -> None:
        self.slave.setFMUstate(state)

    def free_state(self, state) -> None:
        self.slave.freeFMUstate(state)
        self.states_live -= 1


class ConveyorSlave3(_Slave):
    """The FMI 3.0 FMU as an FMU3Slave with Event Mode and early return."""

    def __init__(self, fmu_path=DEFAULT_FMU3, instance_name="valve_controller_fmi3",
                 event_mode=True, log_events=False):
        self.fmu_path = Path(fmu_path)
        self.model_description = read_model_description(str(self.fmu_path))
        self._owns_unzipdir = True
        self.unzipdir = extract(str(self.fmu_path))
        md = self.model_description
        self.variables = {v.name: v for v in md.modelVariables}
        self.slave = FMU3Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        self.event_mode = event_mode
        self.log_events = log_events
        self.log: list[str] = []
        self._real_vrs = [self.vr(n) for n in REAL_OUTPUTS]
        self.reals = self.slave.getFloat64
        self.instantiated = False


    def start(self, parameters: dict, start_time: float = 0.0, tolerance: float | None = None,
              valve_command: float = 1.0) -> None:
        def log_message(env, status, category, message):
            if self.log_events:
                self.log.append(message.decode("utf-8", "replace"))
            elif status >= 1:
                print(message.decode("utf-8", "replace"), file=sys.stderr)
        s = self.slave
        s.instantiate(loggingOn=self.log_events, eventModeUsed=self.event_mode,
                      earlyReturnAllowed=self.event_mode, logMessage=log_message)
        self.instantiated = True
        if self.log_events:
            s.setDebugLogging(False, [])
            s.setDebugLogging(True, ["logEvents"])
        for name, value in parameters.items():
            self.set(name, value)
        self.set("valve_command", valve_command)
        s.enterInitializationMode(tolerance=tolerance if tolerance is not None else self.default_tolerance(),
                                  startTime=start_time)
        s.exitInitializationMode()
        if self.event_mode:  # co-simulation with Event Mode starts in it
            s.updateDiscreteStates()
            s.enterStepMode()


    def set(self, name: str, value) -> None:
        v = self.variables[name]
        if v.type == "Float64":
            self.slave.setFloat64([v.valueReference], [float(value)])
        elif v.type == "Int32":
            self.slave.setInt32([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean([v.valueReference], [bool(value)])
        else:
            raise TypeError(f"{name}: unsupported type {v.type}")

    def get(self, name: str):
        v = self.variables[name]
        if v.type == "Float64":
            return self.slave.getFloat64([v.valueReference])[0]
        if v.type == "Int32":
            return self.slave.getInt32([v.valueReference])[0]
        if v.type == "Boolean":
            return bool(self.slave.getBoolean([v.valueReference])[0])
        raise TypeError(f"{name}: unsupported type {v.type}")

    def do_step(self, t: float, h: float):
        """(eventHandlingNeeded, time reached)."""
        event, terminate, early, t_last = self.slave.doStep(t, h)
        if terminate:
            raise RuntimeError(f"the FMU asked to terminate at {t_last} s")
        return event, (t_last if early else t + h)


@dataclass
class Cycle:
    """One pass and the closed period after it."""
    index: int                 # pass number, 1..N
    t_open: float              # time the valve was (re)opened before this pass
    t_engage: float            # first communication point with engaged true after t_open
    t_close: float             # located end of the pass: valve closed here
    bracket: float             # width of the final bisection bracket [s]
    t_reopen: float            # end of the pause (reopened here unless it is the last pass)
    x_close: float             # x_conv at t_close
    x_rest: float              # x_conv at the end of the pause
    x_rest_dev: float          # max |x_conv - k*x_step| while closed
    omega_swing_min: float     # min omega1 while closed (swing-back)
    t_swing_min: float
    p2_peak: float             # max p2 while closed
    t_p2_peak: float
    p1_min_closed: float
    p2_min_closed: float
    phi_net: float             # phi1(t_reopen) - phi1(t_close)
    omega_end: float           # omega1 at the end of the pause
    creep: float               # mean omega1 over the last 20 % of the pause
    swing_backs: int           # negative omega1 lobes with min below -1 rad/s
    engaged_while_closed: bool
    passes_changed_while_closed: bool


@dataclass
class ControllerResult:
    dof: int
    step: float
    pause: float
    load_case: str
    n_passes: int
    tolerance: float
    x_step: float
    data: np.ndarray                      # structured array, COLUMNS
    cycles: list = field(default_factory=list)
    doStep_calls: int = 0
    rollbacks: int = 0
    early_returns: int = 0
    wall_time: float = 0.0

    @property
    def switch_times(self) -> list:
        return [c.t_close for c in self.cycles]

    @property
    def reopen_times(self) -> list:
        return [c.t_reopen for c in self.cycles[:-1]]

    @property
    def final_x(self) -> float:
        return float(self.data["x_conv"][-1])


def case_parameters(load_case: str, dof: int) -> dict:
    params = {"dof": int(dof)}
    params.update(cc.LOAD_CASES[load_case])
    return params


def _grid_after(t: float, h: float) -> float:
    """The first grid point k*h strictly after t (beyond rounding)."""
    k = math.floor(t / h + 1e-9) + 1
    return k * h


def run(fmu_path=DEFAULT_FMU, dof: int = 1, step: float = 1e-3, passes: int = 3,
        pause: float = 2.0, load_case: str = "empty_clean", tolerance: float | None = None,
        t_max: float | None = None, slave: ConveyorSlave | None = None) -> ControllerResult:
    """Run the open/close cycle on the FMU; returns all communication points.

    `slave` (a ConveyorSlave not yet started) lets callers reuse one
    extraction of the FMU; otherwise the FMU is extracted and removed here.
    """
    if not (step > 0 and passes >= 1 and pause > 0):
        raise ValueError("need step > 0, passes >= 1, pause > 0")
    own = slave is None
    if own:
        slave = ConveyorSlave(fmu_path)
    wall0 = _time.perf_counter()
    try:
        tol = tolerance if tolerance is not None else slave.default_tolerance()
        slave.start(case_parameters(load_case, dof), tolerance=tol, valve_command=1.0)
        x_step = slave.get("x_step")
        if t_max is None:
            t_max = passes * (15.0 + pause) + 10.0   # a stalled motor must not loop forever

        rows = []
        command = 1.0

        def record(t):
            rows.append((t, command) + slave.outputs())

        t = 0.0
        record(t)
        n_calls = 0
        n_rollbacks = 0
        done = 0                  # passes completed
        t_open = 0.0
        t_reopen_due = None       # scheduled reopen (or end of run after the last pass)
        closes = []               # (t_close, bracket, t_open)
        bed_seen = slave.bed()
        state = None
        try:
            while True:
                # Next communication point: the grid, or a scheduled switch.
                t_next = _grid_after(t, step)
                if t_reopen_due is not None and t_reopen_due <= t_next + 1e-12:
                    t_next = t_reopen_due
                if t_next > t_max:
                    raise RuntimeError(f"t_max = {t_max} s reached after {done} passes")

                state = slave.get_state()
                slave.do_step(t, t_next - t)
                n_calls += 1
                b_new = slave.bed()

                if b_new != bed_seen and command > 0.0:
                    if b_new != bed_seen + 1:
                        raise RuntimeError(f"bed jumped from {bed_seen} to {b_new} "
                                           f"in one step ending at {t_next}")
                    # The pass ended inside (t, t_next]: roll back and bisect.
                    n_rollbacks += 1
                    lo, hi = t, t_next
                    lo_state = state
                    state = None
                    while hi - lo > SWITCH_TOLERANCE:
                        mid = 0.5 * (lo + hi)
                        slave.set_state(lo_state)
                        slave.do_step(lo, mid - lo)
                        n_calls += 1
                        if slave.bed() == bed_seen:
                            # Still before the end: mid is the new lower bound.
                            slave.free_state(lo_state)
                            lo_state = slave.get_state()
                            lo = mid
                            record(lo)
                        else:
                            hi = mid
                    # Step exactly to hi (pass completed there) and close.
                    slave.set_state(lo_state)
                    slave.do_step(lo, hi - lo)
                    n_calls += 1
                    slave.free_state(lo_state)
                    lo_state = None
                    if slave.bed() != b_new:
                        raise RuntimeError(f"re-stepping to {hi} did not reproduce the pass end")
                    t = hi
                    command = 0.0
                    slave.set_command(command)
                    record(t)
                    bed_seen = b_new
                    done += 1
                    closes.append((t, hi - lo, t_open))
                    t_reopen_due = t + pause
                    continue

                slave.free_state(state)
                state = None
                t = t_next
                bed_seen = b_new
                if t_reopen_due is not None and t == t_reopen_due:
                    if done >= passes:
                        record(t)
                        break
                    command = 1.0
                    slave.set_command(command)
                    t_open = t
                    t_reopen_due = None
                record(t)
        finally:
            if state is not None:
                slave.free_state(state)
        slave.stop()
    finally:
        if own:
            slave.close()

    data = np.array(rows, dtype=DTYPE)
    result = ControllerResult(dof=dof, step=step, pause=pause, load_case=load_case,
                              n_passes=passes, tolerance=tol, x_step=x_step, data=data,
                              doStep_calls=n_calls, rollbacks=n_rollbacks,
                              wall_time=_time.perf_counter() - wall0)
    result.cycles = [_analyse_cycle(data, k + 1, tc, br, to, pause, x_step)
                     for k, (tc, br, to) in enumerate(closes)]
    return result


def run_fmi3(fmu_path=DEFAULT_FMU3, dof: int = 1, step: float = 1e-3, passes: int = 3,
             pause: float = 2.0, load_case: str = "empty_clean", tolerance: float | None = None,
             t_max: float | None = None) -> ControllerResult:
    """The same open/close cycle, switched at the FMU's early returns."""
    if not (step > 0 and passes >= 1 and pause > 0):
        raise ValueError("need step > 0, passes >= 1, pause > 0")
    slave = ConveyorSlave3(fmu_path)
    wall0 = _time.perf_counter()
    try:
        tol = tolerance if tolerance is not None else slave.default_tolerance()
        slave.start(case_parameters(load_case, dof), tolerance=tol, valve_command=1.0)
        x_step = slave.get("x_step")
        if t_max is None:
            t_max = passes * (15.0 + pause) + 10.0
        rows = []
        command = 1.0

        def record(t):
            rows.append((t, command) + slave.outputs())

        t = 0.0
        record(t)
        n_calls = n_early = done = 0
        t_open = 0.0
        t_reopen_due = None
        closes = []
        bed_seen = slave.bed()
        while True:
            t_next = _grid_after(t, step)
            if t_reopen_due is not None and t_reopen_due <= t_next + 1e-12:
                t_next = t_reopen_due
            if t_next > t_max:
                raise RuntimeError(f"t_max = {t_max} s reached after {done} passes")
            event, t_reached = slave.do_step(t, t_next - t)
            n_calls += 1
            if event:
                # A zone edge or spool rest at t_reached: react in Event Mode.
                n_early += t_reached < t_next
                slave.slave.enterEventMode()
                b_new = slave.bed()
                if b_new != bed_seen and command > 0.0:
                    command = 0.0
                    slave.set("valve_command", command)
                    done += 1
                    closes.append((t_reached, 0.0, t_open))
                    t_reopen_due = t_reached + pause
                bed_seen = b_new
                slave.slave.updateDiscreteStates()
                slave.slave.enterStepMode()
                t = t_reached
                if t < t_next:
                    record(t)
                    continue
            t = t_next
            bed_seen = slave.bed()
            if t_reopen_due is not None and t == t_reopen_due:
                if done >= passes:
                    record(t)
                    break
                command = 1.0
                slave.set("valve_command", command)
                t_open = t
                t_reopen_due = None
            record(t)
        slave.stop()
    finally:
        slave.close()
    data = np.array(rows, dtype=DTYPE)
    result = ControllerResult(dof=dof, step=step, pause=pause, load_case=load_case,
                              n_passes=passes, tolerance=tol, x_step=x_step, data=data,
                              doStep_calls=n_calls, early_returns=n_early,
                              wall_time=_time.perf_counter() - wall0)
    result.cycles = [_analyse_cycle(data, k + 1, tc, br, to, pause, x_step)
                     for k, (tc, br, to) in enumerate(closes)]
    return result


def _analyse_cycle(d, k, t_close, bracket, t_open, pause, x_step) -> Cycle:
    t = d["time"]
    t_reopen = t_close + pause
    i_close = int(np.flatnonzero(t == t_close)[-1])
    i_reopen = int(np.flatnonzero(np.isclose(t, t_reopen, rtol=0, atol=1e-12))[0])
    closed = slice(i_close, i_reopen + 1)
    tc, w, x = t[closed], d["omega1"][closed], d["x_conv"][closed]
    p1, p2 = d["p1"][closed], d["p2"][closed]
    after_open = np.flatnonzero((t >= t_open) & d["engaged"] & (t <= t_close))
    t_engage = float(t[after_open[0]]) if len(after_open) else math.nan
    i_w = int(np.argmin(w))
    i_p = int(np.argmax(p2))
    tail = tc >= t_reopen - 0.2 * pause
    # Negative lobes of omega1 deeper than -1 rad/s: the swing-backs.
    neg = w < -1.0
    lobes = int(np.count_nonzero(neg[1:] & ~neg[:-1]) + (1 if neg[0] else 0))
    return Cycle(
        index=k, t_open=t_open, t_engage=t_engage, t_close=t_close, bracket=bracket,
        t_reopen=t_reopen, x_close=float(x[0]), x_rest=float(x[-1]),
        x_rest_dev=float(np.max(np.abs(x - k * x_step))),
        omega_swing_min=float(w[i_w]), t_swing_min=float(tc[i_w]),
        p2_peak=float(p2[i_p]), t_p2_peak=float(tc[i_p]),
        p1_min_closed=float(p1.min()), p2_min_closed=float(p2.min()),
        phi_net=float(d["phi1"][closed][-1] - d["phi1"][closed][0]),
        omega_end=float(w[-1]), creep=float(np.mean(w[tail])), swing_backs=lobes,
        engaged_while_closed=bool(d["engaged"][closed].any()),
        passes_changed_while_closed=bool(np.any(d["passes"][closed] != k)),
    )


# --- output -----------------------------------------------------------------

def write_csv(path: Path, data: np.ndarray) -> None:
    fmts = ["%d" if data.dtype[n].kind in "biu" else "%.17g" for n in data.dtype.names]
    cols = [data[n].astype(np.int64) if data.dtype[n].kind in "biu" else data[n]
            for n in data.dtype.names]
    np.savetxt(path, np.column_stack(cols).astype(object), fmt=fmts, delimiter=",",
               header=",".join(data.dtype.names), comments="")


def plot(path: Path, res: ControllerResult) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = res.data
    t = d["time"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    ax[0].plot(t, d["x_conv"] * 1e3, color="tab:blue")
    for k in range(res.n_passes + 1):
        ax[0].axhline(k * res.x_step * 1e3, color="0.8", lw=0.8, zorder=0)
    ax[0].set_ylabel("$x_{conv}$ [mm]")
    ax[1].plot(t, d["omega1"], color="tab:red")
    ax[1].axhline(0.0, color="0.6", lw=0.8)
    ax[1].set_ylabel("$\\omega_1$ [rad/s]")
    ax[2].plot(t, d["p1"] * 1e-6, label="$p_1$ (inlet)")
    ax[2].plot(t, d["p2"] * 1e-6, label="$p_2$ (outlet)")
    ax[2].set_ylabel("pressure [MPa]")
    ax[2].legend(loc="upper right")
    ax[3].plot(t, d["valve_opening"], label="spool opening $u$", color="tab:green")
    ax[3].step(t, d["valve_command"], where="post", label="valve_command", color="k", lw=0.8, ls="--")
    ax[3].set_ylabel("valve [1]")
    ax[3].set_xlabel("time [s]")
    ax[3].legend(loc="upper right")
    for c in res.cycles:
        for a in ax:
            a.axvspan(c.t_close, c.t_reopen, color="0.93", zorder=-1)
    fig.suptitle(f"ShellConveyor, external valve controller: dof {res.dof}, {res.load_case}, "
                 f"step {res.step:g} s, pause {res.pause:g} s (grey: valve closed)")
    for a in ax:
        a.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def print_summary(res: ControllerResult, file=None) -> None:
    file = sys.stdout if file is None else file
    p = lambda *a: print(*a, file=file)  # noqa: E731
    p(f"ShellConveyor valve controller: dof {res.dof}, load case {res.load_case}, "
      f"communication step {res.step:g} s, pause {res.pause:g} s, tolerance {res.tolerance:g}")
    p(f"x_step = {res.x_step:.9f} m; {res.doStep_calls} doStep calls, "
      f"{res.rollbacks} rollbacks, {res.early_returns} early returns, {res.wall_time:.2f} s wall")
    p(f"{'pass':>4} {'opened [s]':>12} {'engaged [s]':>12} {'closed [s]':>14} {'bracket':>9} "
      f"{'x rest [m]':>12} {'|x-k*xs|max':>11} {'min w1':>8} {'max p2':>8} "
      f"{'net phi1':>9} {'w1 end':>10} {'creep':>10}")
    for c in res.cycles:
        p(f"{c.index:>4} {c.t_open:>12.6f} {c.t_engage:>12.6f} {c.t_close:>14.9f} "
          f"{c.bracket:>9.2e} {c.x_rest:>12.9f} {c.x_rest_dev:>11.2e} {c.omega_swing_min:>8.3f} "
          f"{c.p2_peak * 1e-6:>8.4f} {c.phi_net:>9.4f} {c.omega_end:>10.3e} {c.creep:>10.3e}")
    p("  (min w1 [rad/s] = swing-back after closing at t_swing; max p2 [MPa] while closed;")
    p("   net phi1 [rad] over the pause; w1 end [rad/s] at the end of the pause; creep = mean w1 over")
    p("   its last 20 %)")
    for c in res.cycles:
        p(f"  pass {c.index}: swing-back min at {c.t_swing_min:.4f} s, p2 peak at {c.t_p2_peak:.4f} s, "
          f"{c.swing_backs} swing-back lobe(s), min p1/p2 while closed "
          f"{c.p1_min_closed * 1e-6:.4f}/{c.p2_min_closed * 1e-6:.4f} MPa, "
          f"engaged while closed: {c.engaged_while_closed}")
    p(f"switching (close) times [s]: " + ", ".join(f"{t:.9f}" for t in res.switch_times))
    p(f"reopen times [s]:            " + ", ".join(f"{t:.9f}" for t in res.reopen_times))
    p(f"final displacement: {res.final_x:.9f} m = {res.final_x / res.x_step:.9f} x_step "
      f"(expected {res.n_passes} x_step = {res.n_passes * res.x_step:.9f} m)")


# --- bed selection ------------------------------------------------------------

def bed_target(current: int, bed: int, beds: int | None = None) -> int:
    """The value of the output `bed` at which bed `bed` is at the rammer, reached the
    shortest way from `current`: on a chain of `beds` beds the nearer way
    round (forwards on a tie), on an open chain straight there."""
    if beds is None:
        return bed
    if beds < 1:
        raise ValueError("beds must be >= 1")
    ahead = (bed - current) % beds
    return current + ahead if ahead <= beds - ahead else current - (beds - ahead)


def drive_until(slave: ConveyorSlave, t: float, step: float, arrived, record, t_max: float) -> tuple:
    """Steps on the grid of `step` until `arrived()` holds, then locates the
    first time it holds to SWITCH_TOLERANCE by rollback and bisection and
    ends exactly there. Returns (t, doStep calls)."""
    calls = 0
    while True:
        t_next = _grid_after(t, step)
        if t_next > t_max:
            raise RuntimeError(f"t_max = {t_max} s reached before arriving")
        state = slave.get_state()
        slave.do_step(t, t_next - t)
        calls += 1
        if not arrived():
            slave.free_state(state)
            t = t_next
            record(t)
            continue
        lo, hi = t, t_next
        while hi - lo > SWITCH_TOLERANCE:
            mid = 0.5 * (lo + hi)
            slave.set_state(state)
            slave.do_step(lo, mid - lo)
            calls += 1
            if arrived():
                hi = mid
            else:
                slave.free_state(state)
                state = slave.get_state()
                lo = mid
                record(lo)
        slave.set_state(state)
        slave.do_step(lo, hi - lo)
        calls += 1
        slave.free_state(state)
        if not arrived():
            raise RuntimeError(f"re-stepping to {hi} did not reproduce the arrival")
        record(hi)
        return hi, calls


def select_bed(slave: ConveyorSlave, t: float, bed: int, step: float, record, beds: int | None = None,
               hand_torque: float | None = None, overrun: float = 0.0, t_max: float = 1e4) -> tuple:
    """Brings bed `bed` to the rammer and stops: with the valve (command +-1,
    then 0) or, with `hand_torque` [N m], by the crank with the valve centred
    (torque +-hand_torque, then 0). `overrun` [s] keeps driving that long
    into the dwell before letting go: released right at the slot's edge,
    the oil compressed by the crank pushes the roller back into the slot.
    Returns (t, doStep calls)."""
    current = slave.bed()
    target = bed_target(current, bed, beds)
    if target == current and slave.locked():
        return t, 0
    # In a pass `bed` is the bed the conveyor left: on to the next or back to it.
    direction = 1.0 if target > current or (target == current and slave.get("v_conv") < 0) else -1.0

    def arrived():
        return slave.locked() and slave.bed() == target

    if hand_torque is None:
        slave.set_command(direction)
    else:
        slave.set_command(0.0)
        slave.set("M_hand", direction * hand_torque)
    record(t)
    t, calls = drive_until(slave, t, step, arrived, record, t_max)
    t_release = t + overrun
    while t < t_release - 1e-12:
        h = min(step, t_release - t)
        slave.do_step(t, h)
        calls += 1
        t += h
        record(t)
    if hand_torque is None:
        slave.set_command(0.0)
    else:
        slave.set("M_hand", 0.0)
    record(t)
    return t, calls


def run_to_bed(fmu_path=DEFAULT_FMU, dof: int = 1, step: float = 1e-3, bed: int = 1,
               beds: int | None = None, pause: float = 2.0, load_case: str = "empty_clean",
               tolerance: float | None = None) -> ControllerResult:
    """Selects one bed from the start, then waits `pause` with the valve closed."""
    slave = ConveyorSlave(fmu_path)
    wall0 = _time.perf_counter()
    rows = []
    try:
        tol = tolerance if tolerance is not None else slave.default_tolerance()
        slave.start(case_parameters(load_case, dof), tolerance=tol, valve_command=0.0)
        x_step = slave.get("x_step")
        record = lambda t: rows.append((t, slave.get("valve_command")) + slave.outputs())  # noqa: E731
        record(0.0)
        t, calls = select_bed(slave, 0.0, bed, step, record, beds=beds)
        t_end = t + pause
        while t < t_end - 1e-12:
            h = min(step, t_end - t)
            slave.do_step(t, h)
            calls += 1
            t += h
            record(t)
        slave.stop()
    finally:
        slave.close()
    data = np.array(rows, dtype=DTYPE)
    return ControllerResult(dof=dof, step=step, pause=pause, load_case=load_case, n_passes=abs(bed),
                            tolerance=tol, x_step=x_step, data=data, doStep_calls=calls,
                            wall_time=_time.perf_counter() - wall0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu", default=str(DEFAULT_FMU), help="FMU file (default dist/ShellConveyor.fmu)")
    ap.add_argument("--dof", type=int, choices=(1, 2), default=1, help="model variant (default 1)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 1e-3)")
    ap.add_argument("--passes", type=int, default=3, help="number of passes (default 3)")
    ap.add_argument("--pause", type=float, default=2.0, help="loading pause, valve closed [s] (default 2)")
    ap.add_argument("--load-case", default="empty_clean", choices=cc.CASE_NAMES,
                    help="load case of model documentation §5 (default empty_clean)")
    ap.add_argument("--tolerance", type=float, default=None,
                    help="FMU tolerance for setupExperiment (default: the FMU's DefaultExperiment)")
    ap.add_argument("--out", default=str(REPO_ROOT / "out"), help="output directory (default out/)")
    ap.add_argument("--bed", type=int, default=None,
                    help="select this bed (the value of the output bed there) the shortest way and stop")
    ap.add_argument("--beds", type=int, default=None, help="beds on the chain loop (default: open chain)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--fmi3", action="store_true",
                      help="switch at the early returns of the FMI 3.0 FMU (default dist/ShellConveyor-fmi3.fmu)")
    mode.add_argument("--compare", action="store_true",
                      help="run the FMI 2.0 rollback and the FMI 3.0 early-return controller, print both")
    ap.add_argument("--fmu3", default=str(DEFAULT_FMU3), help="FMI 3.0 FMU for --compare")
    args = ap.parse_args(argv)

    if args.bed is not None:
        res = run_to_bed(args.fmu, dof=args.dof, step=args.step, bed=args.bed, beds=args.beds,
                         pause=args.pause, load_case=args.load_case, tolerance=args.tolerance)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        stem = out / f"select_bed{args.bed}_dof{args.dof}_{args.load_case}"
        write_csv(stem.with_suffix(".csv"), res.data)
        d = res.data
        print(f"bed {args.bed}: bed {d['bed'][-1]}, locked {d['locked'][-1]}, x_conv {d['x_conv'][-1]:.9f} m "
              f"= {d['x_conv'][-1] / res.x_step:.9f} x_step, {res.doStep_calls} doStep calls")
        print(f"wrote {stem.with_suffix('.csv')}")
        return 0

    kwargs = dict(dof=args.dof, step=args.step, passes=args.passes, pause=args.pause,
                  load_case=args.load_case, tolerance=args.tolerance)
    if args.compare:
        res2 = run(args.fmu, **kwargs)
        res3 = run_fmi3(args.fmu3, **kwargs)
        print("== FMI 2.0, rollback and bisection")
        print_summary(res2)
        print("== FMI 3.0, early return")
        print_summary(res3)
        dt = max(abs(a - b) for a, b in zip(res2.switch_times, res3.switch_times))
        dx = max(abs(a.x_rest - b.x_rest) for a, b in zip(res2.cycles, res3.cycles))
        print(f"largest difference of the switching times: {dt:.3e} s; of the rest positions: {dx:.3e} m")
        print(f"doStep calls: {res2.doStep_calls} (FMI 2.0) vs {res3.doStep_calls} (FMI 3.0); "
              f"wall time {res2.wall_time:.3f} s vs {res3.wall_time:.3f} s")
        return 0
    fmu3 = args.fmi3
    res = run_fmi3(args.fmu if args.fmu != str(DEFAULT_FMU) else args.fmu3, **kwargs) if fmu3 \
        else run(args.fmu, **kwargs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"valve_controller{'_fmi3' if fmu3 else ''}_dof{args.dof}_{args.load_case}"
    write_csv(stem.with_suffix(".csv"), res.data)
    plot(stem.with_suffix(".png"), res)
    print_summary(res)
    print(f"wrote {stem.with_suffix('.csv')} and {stem.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
