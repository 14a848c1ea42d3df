"""The native runner's side in Python: a batch of runs handed to the study-runner
binary (scripts/study-runner), which drives the FMU's own library through its
FMI 2.0 C API and reduces each run to the metrics of metrics.py, in Rust.

The binary is a separate process fed the batch on stdin; it writes a line
per run as the run ends. A run that takes the process down (the FMU
crashed) is recorded as failed, and the runs after it go to a new process.
Like the FMU, the binary travels to the workers as bytes and is written to
a temporary file once per worker process.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import platform
import resource
import shutil
import signal
import stat
import subprocess
import tempfile
import time
from pathlib import Path

from .metrics import METRICS
from .runner import (INTEGER_OUTPUTS, REAL_OUTPUTS, alpha_e_of, fmu_error, load_fmu,
                     passes_missing, steps_of, value_of)

BINARY = "study-runner"
# The runner's names of the calls that failed -> how the Python path names them.
CALLS = {
    "setup": lambda values, arg, h: "fmi2SetupExperiment",
    "set": lambda values, arg, h: "setting {} = {!r}".format(*list(values.items())[arg]),
    "enter": lambda values, arg, h: "fmi2EnterInitializationMode",
    "exit": lambda values, arg, h: "fmi2ExitInitializationMode",
    "do_step": lambda values, arg, h: f"fmi2DoStep at t = {arg * h:.6g} s",
    "get_real": lambda values, arg, h: "fmi2GetReal",
    "get_integer": lambda values, arg, h: "fmi2GetInteger",
    "set_command": lambda values, arg, h: "fmi2SetReal(valve_command)",
}


class RunnerMissing(RuntimeError):
    pass


def find_binary() -> Path:
    """The binary cargo built (scripts/build_fmu.sh builds it with the FMU)."""
    target = os.environ.get("CARGO_TARGET_DIR") or Path(__file__).resolve().parents[2] / "target"
    path = Path(target) / "release" / BINARY
    if not path.is_file():
        raise RunnerMissing(f"{path} not found: build it with `cargo build --release -p {BINARY}` "
                            f"(scripts/build_fmu.sh does), or use --runner python")
    return path


def binary_bytes() -> bytes:
    return find_binary().read_bytes()


_installed: dict[str, str] = {}
# The bytes last installed and their path (every task of a study gets the same object).
_last: list = [None, None]


def _install(data: bytes) -> str:
    """The binary from its bytes as an executable file, written at most once per process."""
    if _last[0] is data:
        return _last[1]
    key = hashlib.sha256(data).hexdigest()
    path = _installed.get(key)
    if path is None:
        if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
            raise RunnerMissing(f"the native runner is built for Linux x86-64, this worker is "
                            f"{platform.system()} {platform.machine()}; use --runner python")
        tmpdir = tempfile.mkdtemp(prefix="shell_conveyor_runner_")
        atexit.register(shutil.rmtree, tmpdir, True)
        path = os.path.join(tmpdir, BINARY)
        with open(path, "wb") as fh:
            fh.write(data)
        os.chmod(path, stat.S_IRWXU)
        _installed[key] = path
    _last[:] = [data, path]
    return path


def _unescape(text: str) -> str:
    out, i = [], 0
    while i < len(text):
        c = text[i]
        if c == "\\" and i + 1 < len(text):
            out.append({"t": "\t", "n": "\n", "r": "\r"}.get(text[i + 1], text[i + 1]))
            i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _header(fmu, scenario: dict, instance: str) -> list[str]:
    md = fmu.model_description
    variables = {v.name: v for v in md.modelVariables}
    library = Path(fmu.unzipdir, "binaries", "linux64", md.coSimulation.modelIdentifier + ".so")
    de = md.defaultExperiment
    tolerance = scenario.get("tolerance") or (
        float(de.tolerance) if de is not None and de.tolerance else 1e-6)
    h, n_steps, schedule = steps_of(scenario)
    lines = [f"library\t{library}", f"guid\t{md.guid}",
             f"resources\t{Path(fmu.unzipdir, 'resources').as_uri()}",
             f"instance\t{instance}", f"tolerance\t{float(tolerance)!r}"]
    if schedule is None:
        lines.append(f"paper\t{h!r}\t{n_steps}")
    else:
        lines.append(f"stop_and_go\t{h!r}\t{n_steps}\t{schedule[0]}\t{schedule[1]}")
    vrs = [variables[n].valueReference for n in REAL_OUTPUTS + INTEGER_OUTPUTS + ("valve_command",)]
    lines.append("outputs\t" + "\t".join(map(str, vrs)))
    return lines


def _run_line(variables: dict, index: int, values: dict) -> str:
    fields = ["run", str(index), repr(alpha_e_of(variables, values)),
              repr(value_of(variables, "p0", values)),
              repr(float(values.get("valve_command", 1.0)))]
    for name, value in values.items():
        v = variables[name]
        if v.type == "Real":
            fields += ["R", str(v.valueReference), repr(float(value))]
        elif v.type in ("Integer", "Enumeration"):
            fields += ["I", str(v.valueReference), str(int(value))]
        else:  # Boolean (spec.py admits no other types)
            fields += ["B", str(v.valueReference), str(int(bool(value)))]
    return "\t".join(fields)


def _row(fields: list[str], values: dict, scenario: dict) -> dict:
    if fields[1] == "ok":
        return dict(zip(METRICS, map(float, fields[2:])), ok=True, error="")
    call, arg, status = fields[2], int(fields[3]), int(fields[4])
    messages = [(int(fields[i]), _unescape(fields[i + 1])) for i in range(5, len(fields) - 1, 2)]
    if call == "passes":
        error = passes_missing(arg, scenario)
    elif call == "instantiate":
        error = fmu_error("fmi2Instantiate", None, messages)
    else:
        error = fmu_error(CALLS[call](values, arg, float(scenario["step"])), status, messages)
    return dict(dict.fromkeys(METRICS, float("nan")), ok=False, error=str(error))


def _died(result: subprocess.CompletedProcess) -> str:
    code = result.returncode
    how = (f"signal {signal.Signals(-code).name}" if code < 0 else f"exit status {code}")
    detail = result.stderr.decode("utf-8", "replace").strip()
    return f"the runner process ended during this run ({how})" + (f": {detail}" if detail else "")


def run_batch_native(fmu_data: bytes, runner_data: bytes, runs: list[tuple[int, dict]],
                     scenario: dict) -> dict:
    """Runs (run index, values) in the study-runner binary; the shape of runner.run_batch's."""
    fmu = load_fmu(fmu_data)
    exe = _install(runner_data)
    variables = {v.name: v for v in fmu.model_description.modelVariables}
    header = _header(fmu, scenario, f"study-{os.getpid()}")
    rows, timing = [], {"in_fmi": 0.0, "runner": 0.0, "cpu": 0.0, "total": 0.0, "runs": 0}
    t0 = time.perf_counter()
    todo = list(runs)
    while todo:
        text = "\n".join(header + [_run_line(variables, i, v) for i, v in todo]) + "\n"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        # Rows go to a file, not a pipe: a reader woken by every row would take
        # the core from the runner on a busy machine. (A runner whose worker was
        # killed then ends its batch before it exits.)
        with tempfile.TemporaryFile() as stdout:
            result = subprocess.run([exe], input=text.encode(), stdout=stdout,
                                    stderr=subprocess.PIPE, check=False)
            stdout.seek(0)
            output = stdout.read().decode("utf-8", "replace")
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        # The runner's CPU time: what a worker costs with a core to itself.
        timing["cpu"] += (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        got = {}
        for line in output.splitlines():
            fields = line.split("\t")
            if fields[0] == "time":
                timing["in_fmi"] += int(fields[1]) * 1e-9
                timing["runner"] += int(fields[2]) * 1e-9
                timing["runs"] += int(fields[3])
            elif len(fields) > 1:
                got[int(fields[0])] = fields
        done = 0
        for index, values in todo:
            if index not in got:
                break
            rows.append({"run": index, **_row(got[index], values, scenario)})
            done += 1
        if done < len(todo):
            if result.returncode == 2 and not got:  # refused its input or the library
                raise RuntimeError(result.stderr.decode("utf-8", "replace").strip())
            if result.returncode == 0:
                raise RuntimeError(f"the runner returned no row for run {todo[done][0]}")
            # The run it was on when it ended: failed; the rest in a new process.
            index = todo[done][0]
            rows.append({"run": index, **dict.fromkeys(METRICS, float("nan")), "ok": False,
                         "error": _died(result)})
            done += 1
        todo = todo[done:]
    timing["total"] = time.perf_counter() - t0
    return {"rows": rows, "timing": timing, "pid": os.getpid()}
