"""One process's side of a study: load the FMU, run batches of runs, reduce each to metrics.

A batch instantiates the FMU once and resets it between runs, so that a run
costs what the FMU costs plus a thin loop: the loop calls fmi2DoStep and
fmi2GetReal/fmi2GetInteger directly (ctypes functions with prepared
arguments, writing into one numpy buffer) instead of through fmpy's
per-call wrappers, which build new ctypes arrays on every call.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import itertools
import math
import os
import shutil
import tempfile
import time
import weakref
from ctypes import c_double, c_int, c_size_t, c_void_p

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from .metrics import METRICS, metrics_of

# Outputs the metrics need, read at every communication point.
REAL_OUTPUTS = ("p1", "p2", "v_conv", "M_M", "Q1", "Q2", "alpha")
INTEGER_OUTPUTS = ("passes",)

FMI2_OK, FMI2_WARNING = 0, 1
STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")

_loaded: dict[str, "LoadedFMU"] = {}


class LoadedFMU:
    """An FMU unpacked once per process: its directory and model description."""

    def __init__(self, data: bytes):
        self.sha256 = hashlib.sha256(data).hexdigest()
        self.tmpdir = tempfile.mkdtemp(prefix="shell_conveyor_study_")
        path = os.path.join(self.tmpdir, "model.fmu")
        with open(path, "wb") as fh:
            fh.write(data)
        self.model_description = read_model_description(path)
        self.unzipdir = extract(path, unzipdir=os.path.join(self.tmpdir, "unzipped"))

    def close(self) -> None:
        shutil.rmtree(self.tmpdir, ignore_errors=True)


# The bytes last asked for and their FMU: a worker hands every task of a
# study the same scattered object, which then is not hashed again per task.
_last: list = [None, None]


def load_fmu(data: bytes) -> LoadedFMU:
    """The FMU from its bytes, unpacked at most once in this process."""
    if _last[0] is data:
        return _last[1]
    key = hashlib.sha256(data).hexdigest()
    fmu = _loaded.get(key)
    if fmu is None:
        fmu = _loaded[key] = LoadedFMU(data)
        atexit.register(fmu.close)
    _last[:] = [data, fmu]
    return fmu


class RunFailed(Exception):
    """A run the FMU refused or could not finish; the message is the FMU's."""


def fmu_error(call: str, status: int | None, messages: list[tuple[int, str]]) -> RunFailed:
    """The failure of `call` with the FMU's errors (or, if it logged none, all its messages)."""
    errors = [m for s, m in messages if s >= 2] or [m for _, m in messages]
    what = f"{call} returned {STATUS_NAMES[status]}" if status is not None else f"{call} failed"
    return RunFailed(f"{what}: {' | '.join(errors)}" if errors else what)


def value_of(variables: dict, name: str, values: dict) -> float:
    """A parameter's value in a run: set by the study, else its start value."""
    if name in values:
        return float(values[name])
    return float(variables[name].start)


def alpha_e_of(variables: dict, values: dict) -> float:
    """Half angle of engagement, pi/2 - pi/n_slots, for locating the pass end."""
    return math.pi / 2.0 - math.pi / value_of(variables, "n_slots", values)


def steps_of(scenario: dict) -> tuple[float, int, tuple[int, int] | None]:
    """(communication step, number of steps, stop-and-go's (passes, pause steps) or None)."""
    h = float(scenario["step"])
    kind = scenario["kind"]
    if kind == "paper":
        return h, int(round(float(scenario["stop_time"]) / h)), None
    if kind == "stop_and_go":
        pause_steps = max(1, int(round(float(scenario["pause"]) / h)))
        return h, int(round(float(scenario["t_max"]) / h)), (int(scenario["passes"]), pause_steps)
    raise ValueError(f"unknown scenario {kind!r}")


def passes_missing(done: int, scenario: dict) -> RunFailed:
    return RunFailed(f"stop-and-go: only {done} of {int(scenario['passes'])} passes within "
                     f"t_max = {scenario['t_max']} s")


def _log(env, instance, status, category, message) -> None:
    runner = _logging_runners.get(env or 0)
    if runner is not None:
        runner.messages.append((int(status), fmu_message(message)))


def fmu_message(message: bytes) -> str:
    """The text of a message the FMU logged: its format, whose only conversion is
    '%%' (the FMU doubles every '%'), read as printf reads it."""
    return message.decode("utf-8", "replace").replace("%%", "%")


# Every Runner's instances call this logger directly, which finds the Runner
# by the component environment they were given. Not through fmpy's native
# proxy: it has one slot per process, and whoever registers a logger last
# (simulate_fmu with a logger of its own, a test's fixture) gets every
# proxied instance's messages.
_LOGGER = fmi2CallbackLoggerTYPE(_log)
_logging_runners: "weakref.WeakValueDictionary[int, Runner]" = weakref.WeakValueDictionary()
_runner_keys = itertools.count(1)


class Timing:
    """Seconds spent in the FMU's calls and in the whole run (profile mode splits them)."""

    def __init__(self):
        self.lifecycle = 0.0  # instantiate/reset, setupExperiment, set values, initialization
        self.do_step = 0.0
        self.get = 0.0
        self.total = 0.0
        self.runs = 0

    def as_dict(self) -> dict:
        return dict(vars(self))


class Runner:
    """One FMU instance that runs one scenario after the other, reset in between."""

    def __init__(self, fmu: LoadedFMU, instance_name: str = "study", profile: bool = False):
        self.fmu = fmu
        md = fmu.model_description
        self.variables = {v.name: v for v in md.modelVariables}
        self.guid = md.guid
        self.profile = profile
        self.timing = Timing()
        self.messages: list[tuple[int, str]] = []
        self.instance_name = instance_name
        self._callbacks = self._make_callbacks()
        self.instantiated = False
        self._new_slave()
        de = md.defaultExperiment
        self.default_tolerance = float(de.tolerance) if de is not None and de.tolerance else 1e-6

    # --- set-up ---------------------------------------------------------------

    def _make_callbacks(self):
        key = next(_runner_keys)
        _logging_runners[key] = self
        cb = fmi2CallbackFunctions()
        cb.logger = _LOGGER
        cb.componentEnvironment = key
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        return cb

    def _new_slave(self) -> None:
        """A new FMU2Slave (loads the library) and the loop's direct calls into it."""
        md = self.fmu.model_description
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.fmu.unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=self.instance_name)
        self._prepare_raw_calls()

    def _prepare_raw_calls(self) -> None:
        dll = self.slave.dll
        # dll[name] gives a fresh function object, so fmpy's own (wrapped) ones stay as they are.
        self._do_step = dll["fmi2DoStep"]
        self._do_step.argtypes = [c_void_p, c_double, c_double, c_int]
        self._do_step.restype = c_int
        self._get_real = dll["fmi2GetReal"]
        self._get_real.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        self._get_real.restype = c_int
        self._get_integer = dll["fmi2GetInteger"]
        self._get_integer.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        self._get_integer.restype = c_int
        self._set_real = dll["fmi2SetReal"]
        self._set_real.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        self._set_real.restype = c_int
        self._real_vrs = (ctypes.c_uint * len(REAL_OUTPUTS))(
            *[self.variables[n].valueReference for n in REAL_OUTPUTS])
        self._int_vrs = (ctypes.c_uint * len(INTEGER_OUTPUTS))(
            *[self.variables[n].valueReference for n in INTEGER_OUTPUTS])
        self._command_vr = (ctypes.c_uint * 1)(self.variables["valve_command"].valueReference)
        self._command_value = (c_double * 1)()

    def close(self) -> None:
        """Frees the instance; fmpy unloads the library with it, so the slave is spent."""
        if self.instantiated:
            try:
                self.slave.terminate()
            except Exception:
                pass  # an instance in the error state cannot terminate; free it all the same
            self.slave.freeInstance()
            self.instantiated = False

    # --- one run --------------------------------------------------------------

    def _fmu_error(self, call: str, status: int | None = None) -> RunFailed:
        return fmu_error(call, status, self.messages)

    def _instantiate(self) -> None:
        self.messages.clear()
        try:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=False)
        except Exception:  # fmpy raises a plain Exception when fmi2Instantiate returns NULL
            raise self._fmu_error("fmi2Instantiate") from None
        self.instantiated = True
        # Only warnings and errors reach the logger; no debug categories.
        self.slave.setDebugLogging(False, [])

    def _start(self, values: dict, tolerance: float | None) -> None:
        """Instantiate (first run) or reset, then set the values and initialize."""
        if not self.instantiated:
            self._instantiate()
        else:
            try:
                self.slave.reset()
            except FMICallException:
                # An instance that cannot be reset is replaced by a new one.
                self.close()
                self._new_slave()
                self._instantiate()
        s = self.slave
        self.messages.clear()
        call = "fmi2SetupExperiment"
        try:
            s.setupExperiment(tolerance=tolerance or self.default_tolerance, startTime=0.0)
            for name, value in values.items():
                call = f"setting {name} = {value!r}"
                self._set(name, value)
            call = "fmi2EnterInitializationMode"
            s.enterInitializationMode()
            call = "fmi2ExitInitializationMode"
            s.exitInitializationMode()
        except FMICallException as e:
            raise self._fmu_error(call, e.status) from None

    def _set(self, name: str, value) -> None:
        v = self.variables[name]
        if v.type == "Real":
            self.slave.setReal([v.valueReference], [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            self.slave.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean([v.valueReference], [bool(value)])
        else:
            raise RunFailed(f"{name}: variables of type {v.type} cannot be set by a study")

    def check(self, values: dict, scenario: dict) -> None:
        """Instantiate or reset and initialize with the values; RunFailed if the FMU refuses."""
        self._start(values, scenario.get("tolerance"))

    def run(self, values: dict, scenario: dict) -> dict:
        """One run: the metrics (and ok/error) as a dict. Never raises for the FMU's errors."""
        t0 = time.perf_counter()
        try:
            trace, _ = self._simulate(values, scenario)
            result = metrics_of(trace, alpha_e_of(self.variables, values),
                                value_of(self.variables, "p0", values))
            result.update(ok=True, error="")
        except (RunFailed, FMICallException) as e:
            result = {name: math.nan for name in METRICS}
            result.update(ok=False, error=str(e))
        self.timing.total += time.perf_counter() - t0
        self.timing.runs += 1
        return result

    def _simulate(self, values: dict, scenario: dict):
        """Runs the scenario; returns (trace dict of arrays, communication step)."""
        tl = time.perf_counter()
        self._start(values, scenario.get("tolerance"))
        self.timing.lifecycle += time.perf_counter() - tl

        h, n_steps, schedule = steps_of(scenario)

        n_real = len(REAL_OUTPUTS)
        reals = np.empty((n_steps + 1, n_real))
        ints = np.empty((n_steps + 1, len(INTEGER_OUTPUTS)), dtype=np.int32)
        command = np.empty(n_steps + 1)
        comp = self.slave.component
        do_step, get_real, get_integer = self._do_step, self._get_real, self._get_integer
        rvr, ivr = ctypes.addressof(self._real_vrs), ctypes.addressof(self._int_vrs)
        rbase, rstride = reals.ctypes.data, reals.strides[0]
        ibase, istride = ints.ctypes.data, ints.strides[0]
        open_command = float(values.get("valve_command", 1.0))
        u = open_command
        profile = self.profile
        clock = time.perf_counter
        t_get = t_step = 0.0

        def get(k):
            if get_real(comp, rvr, n_real, rbase + k * rstride) > FMI2_WARNING:
                raise self._fmu_error("fmi2GetReal", 3)
            if get_integer(comp, ivr, 1, ibase + k * istride) > FMI2_WARNING:
                raise self._fmu_error("fmi2GetInteger", 3)

        get(0)
        command[0] = u
        passes0 = int(ints[0, 0])
        done, reopen_at, end_at = 0, -1, n_steps
        k = 0
        while k < end_at:
            t = k * h
            if profile:
                c0 = clock()
                status = do_step(comp, t, (k + 1) * h - t, 1)
                c1 = clock()
                get(k + 1)
                c2 = clock()
                t_step += c1 - c0
                t_get += c2 - c1
            else:
                status = do_step(comp, t, (k + 1) * h - t, 1)
                get(k + 1)
            if status > FMI2_WARNING:
                raise self._fmu_error(f"fmi2DoStep at t = {t:.6g} s", status)
            k += 1
            if schedule is not None:
                if u != 0.0 and int(ints[k, 0]) != passes0 + done:
                    # The pass ended within the last step: close the valve for the pause.
                    done += 1
                    u = 0.0
                    self._set_command(u)
                    if done >= schedule[0]:
                        end_at = min(n_steps, k + schedule[1])
                    else:
                        reopen_at = k + schedule[1]
                elif u == 0.0 and k == reopen_at:
                    u = open_command
                    self._set_command(u)
            command[k] = u
        if schedule is not None and done < schedule[0]:
            raise passes_missing(done, scenario)
        self.timing.do_step += t_step
        self.timing.get += t_get
        n = k + 1
        trace = {name: reals[:n, j] for j, name in enumerate(REAL_OUTPUTS)}
        trace["passes"] = ints[:n, 0] - passes0
        trace["valve_command"] = command[:n]
        trace["time"] = np.arange(n) * h
        return trace, h

    def _set_command(self, u: float) -> None:
        self._command_value[0] = u
        status = self._set_real(self.slave.component, ctypes.addressof(self._command_vr), 1,
                                ctypes.addressof(self._command_value))
        if status > FMI2_WARNING:
            raise self._fmu_error("fmi2SetReal(valve_command)", status)


_runners: dict[tuple, Runner] = {}


def runner_for(data: bytes, profile: bool = False) -> Runner:
    """This process's runner for the FMU (one instance per process, reused across batches)."""
    fmu = load_fmu(data)
    key = (fmu.sha256, profile)
    r = _runners.get(key)
    if r is None:
        r = _runners[key] = Runner(fmu, instance_name=f"study-{os.getpid()}", profile=profile)
    return r


def run_batch(data: bytes, runs: list[tuple[int, dict]], scenario: dict,
              profile: bool = False, fresh_instance: bool = False) -> dict:
    """Runs (run index, values) one after the other in this process.

    Returns {"rows": [{run, metrics...}], "timing": {...}, "pid": ...}. With
    fresh_instance every run gets a new instance (the serial reference the
    tests compare the reset-between-runs path against).
    """
    if fresh_instance:
        rows = []
        timing = Timing()
        for index, values in runs:
            r = Runner(load_fmu(data), instance_name=f"fresh-{index}", profile=profile)
            try:
                rows.append({"run": index, **r.run(values, scenario)})
            finally:
                r.close()
            for key, value in r.timing.as_dict().items():
                setattr(timing, key, getattr(timing, key) + value)
        return {"rows": rows, "timing": timing.as_dict(), "pid": os.getpid()}
    r = runner_for(data, profile)
    timing_before = r.timing.as_dict()
    rows = [{"run": index, **r.run(values, scenario)} for index, values in runs]
    after = r.timing.as_dict()
    return {"rows": rows, "timing": {k: after[k] - timing_before[k] for k in after},
            "pid": os.getpid()}
