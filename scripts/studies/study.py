"""Running a study on Dask: batches of runs as tasks, results written as they arrive.

Each finished batch is written at once to DIR/parts/ (one Arrow IPC file per
batch, written to a temporary name and renamed, so a part is whole or
absent); DIR/sweep.parquet is assembled from the parts at the end. A rerun
with resume=True reads the parts, checks that they belong to the same study
(fingerprint of the FMU and the runs) and submits only the missing runs. A
worker that dies takes its running task with it; the scheduler gives the
task to another worker, so every row arrives.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import os
import shutil
import sys
import tempfile
import time
import uuid
import zipfile
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from .metrics import METRICS
from .runner import run_batch
from .spec import Study, StudyError

PARTS = "parts"
# A part is an Arrow IPC file: written and read back in a fraction of a
# millisecond, where a Parquet file took 1 and 3.5 ms (8 parts in a study of
# 4096 runs on two workers). Parts of another format (an earlier version's
# .parquet) are not taken as done; a fresh start removes them.
PART_GLOB = "part-*.arrow"
STUDY_FILE = "study.json"
TABLE = "sweep.parquet"


class FMUFile:
    """The FMU the study runs: its bytes (shipped to the workers) and identity."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.is_file():
            raise StudyError(f"FMU not found: {self.path} (build it with scripts/build_fmu.sh)")
        self.data = self.path.read_bytes()
        from .runner import load_fmu
        self.loaded = load_fmu(self.data)
        md = self.loaded.model_description
        self.model_description = md
        self.guid = md.guid
        self.version = md.version or ""
        self.sha256 = self.loaded.sha256


def _arrow_type(variable):
    return {"Real": pa.float64(), "Integer": pa.int64(), "Enumeration": pa.int64(),
            "Boolean": pa.bool_()}[variable.type]


def table_schema(study: Study, fmu: FMUFile) -> pa.Schema:
    variables = {v.name: v for v in fmu.model_description.modelVariables}
    fields = [pa.field("run", pa.int64())]
    for name in study.columns:
        v = variables[name]
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
        fields.append(pa.field(name, _arrow_type(v),
                               metadata={"unit": unit, "description": v.description or ""}))
    for name, (description, unit) in METRICS.items():
        fields.append(pa.field(name, pa.float64(), metadata={"unit": unit, "description": description}))
    fields += [pa.field("ok", pa.bool_()), pa.field("error", pa.string()),
               pa.field("fmu_guid", pa.string()), pa.field("fmu_version", pa.string())]
    meta = {"scenario": json.dumps(study.scenario), "kind": study.kind,
            "seed": json.dumps(study.seed), "fmu_sha256": fmu.sha256,
            "fmu_model_name": fmu.model_description.modelName or ""}
    return pa.schema(fields, metadata=meta)


def csv_header(schema: pa.Schema) -> list[str]:
    """Column names with their units, `m_conveyor [kg]` (the CSV has no column metadata)."""
    names = []
    for f in schema:
        unit = (f.metadata or {}).get(b"unit", b"").decode()
        names.append(f"{f.name} [{unit}]" if unit else f.name)
    return names


def rows_to_table(rows: list[dict], study: Study, fmu: FMUFile, schema: pa.Schema) -> pa.Table:
    """The rows a task returned (run, metrics, ok, error), with the run's inputs and the FMU's identity."""
    constant = {"fmu_guid": fmu.guid, "fmu_version": fmu.version}
    inputs = [study.runs[row["run"]] for row in rows]
    columns = {}
    for name in schema.names:
        if name in constant:
            columns[name] = [constant[name]] * len(rows)
        elif name in METRICS or name in ("run", "ok", "error"):
            columns[name] = [row[name] for row in rows]
        else:
            columns[name] = [values[name] for values in inputs]
    return pa.table({n: pa.array(columns[n], type=schema.field(n).type) for n in schema.names},
                    schema=schema)


# --- parts on disk -------------------------------------------------------------

def _write_atomic(table: pa.Table, path: Path, write=pq.write_table) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    write(table, tmp)
    os.replace(tmp, path)


def _write_ipc(table: pa.Table, path: Path) -> None:
    with pa.OSFile(str(path), "wb") as sink, pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)


def read_part(path: Path) -> pa.Table:
    with pa.OSFile(str(path)) as source:
        return pa.ipc.open_file(source).read_all()


def _prepare_parts(out: Path, fingerprint: str, resume: bool) -> tuple[Path, set]:
    """The parts directory and the runs it already holds (resume) or none (fresh start)."""
    parts = out / PARTS
    marker = parts / STUDY_FILE
    if parts.is_dir() and resume:
        if not marker.is_file() or json.loads(marker.read_text()).get("fingerprint") != fingerprint:
            raise StudyError(f"--resume: {parts} holds the parts of a different study "
                             f"(other runs, scenario or FMU); start without --resume")
        done = set()
        for f in sorted(parts.glob(PART_GLOB)):
            done.update(read_part(f).column("run").to_pylist())
        return parts, done
    if parts.is_dir():
        for f in parts.glob("part-*"):
            f.unlink()
    parts.mkdir(parents=True, exist_ok=True)
    marker.write_text(json.dumps({"fingerprint": fingerprint}))
    return parts, set()


def assemble(out: Path, schema: pa.Schema, n_runs: int, csv: bool = False) -> pa.Table:
    """DIR/sweep.parquet from the parts: one row per run, ordered by run."""
    files = sorted((out / PARTS).glob(PART_GLOB))
    tables = [read_part(f).cast(schema) for f in files]
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    table = table.sort_by("run")
    runs = table.column("run").to_pylist()
    if runs != list(range(n_runs)):
        missing = sorted(set(range(n_runs)) - set(runs))
        raise RuntimeError(f"the parts hold {len(runs)} rows for {n_runs} runs "
                           f"(missing {missing[:10]}{'...' if len(missing) > 10 else ''})")
    table = table.replace_schema_metadata(schema.metadata)
    _write_atomic(table, out / TABLE)
    if csv:
        pacsv.write_csv(table.rename_columns(csv_header(schema)), out / "sweep.csv")
    return table


# --- progress ------------------------------------------------------------------

class Progress:
    """A one-line progress bar on stderr (a line per 10 % when not a terminal)."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True, stream=None):
        self.total, self.done, self.enabled = total, done, enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.perf_counter()
        self.start_done = done
        self.failed = 0
        self._last_decile = -1
        self._show()

    def update(self, n: int, failed: int = 0) -> None:
        self.done += n
        self.failed += failed
        self._show()

    def _show(self) -> None:
        if not self.enabled or self.total == 0:
            return
        frac = self.done / self.total
        elapsed = time.perf_counter() - self.start
        rate = (self.done - self.start_done) / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        bar = "#" * int(frac * width) + "." * (width - int(frac * width))
        line = (f"[{bar}] {self.done}/{self.total} runs, {rate:.1f} runs/s"
                + (f", ETA {eta:.0f} s" if math.isfinite(eta) and self.done < self.total else "")
                + (f", {self.failed} failed" if self.failed else ""))
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done >= self.total else ""))
            self.stream.flush()
        elif int(frac * 10) != self._last_decile:
            self._last_decile = int(frac * 10)
            self.stream.write(line + "\n")
            self.stream.flush()


# --- cluster -------------------------------------------------------------------

def package_zip() -> Path:
    """This package as a zip, for workers of an existing cluster that lack it."""
    here = Path(__file__).resolve().parent
    path = Path(tempfile.mkdtemp(prefix="study_pkg_")) / "studies.zip"
    with zipfile.ZipFile(path, "w") as z:
        for f in sorted(here.glob("*.py")):
            z.write(f, f"{here.name}/{f.name}")
    return path


# Dask's own periodic work, which a study does not need, at rates that cost
# (almost) nothing: with one worker per core every CPU-second the scheduler
# and the workers spend is taken from the runs. Measured idle, 2 workers:
# 0.10 CPU-s per second of the defaults (a profiler sampling every thread
# each 10 ms, the event-loop tick each 20 ms, the memory monitor each 100 ms,
# the system monitor, work stealing, the active memory manager) against 0.02.
QUIET = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.system-monitor.gil.enabled": False,
    # A task goes to a worker when it is free, not ahead (by default a
    # single-threaded worker holds a second task): the shrinking tasks then
    # land where they balance (default_batch_sizes), and with no task
    # waiting on a busy worker there is nothing to steal. Held ahead, a
    # 256-run task kept one worker busy 0.2-0.3 s after the other ran dry.
    "distributed.scheduler.worker-saturation": 1.0,
    "distributed.scheduler.work-stealing": False,
    "distributed.scheduler.active-memory-manager.start": False,
    "distributed.deploy.cluster-repr-interval": "10s",
}


def local_cluster(workers: int | None = None):
    """A LocalCluster on loopback: one single-threaded worker process per core,
    with Dask's own periodic work slowed down (QUIET)."""
    import dask
    from dask.distributed import LocalCluster
    n = workers or os.cpu_count() or 1
    # The scheduler reads these when it starts; each worker process gets them
    # from its nanny.
    with dask.config.set(QUIET):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)


RUNNERS = ("native", "python")
# Runs per task at most: a native run takes about 1 ms, a Python one 10-30 ms.
# A native task's fixed cost (the runner process, the library, the Dask round
# trip, the part written) is about 20 ms: up to a second of runs keeps it
# under 2 % (measured, 2 workers, 2048 runs: 256 runs a task 991 runs/s per
# worker, 1024 runs a task 1028).
MAX_BATCH = {"native": 1024, "python": 32}
# The smallest tasks, at the end of a study on several workers: a worker that
# is done idles while another runs its last task, so the last tasks are short
# (a native task of 64 runs about 60 ms), the first ones long.
MIN_BATCH = {"native": 64, "python": 4}


def default_batch_sizes(n_runs: int, n_workers: int, runner: str = "native") -> list[int]:
    """Runs per task, in the order submitted; n_workers: the tasks that run at
    once (the cluster's threads). One worker: about four tasks (room for a
    lost one), at most MAX_BATCH runs each. Several (guided
    self-scheduling): each task a worker's share of the runs still to be
    given out, at most MAX_BATCH, at least MIN_BATCH (or the one-worker size,
    if smaller); the shares halve towards the end, so a worker that took a
    large task meets the others' run of small ones, in about as many tasks as
    equal sizes would take (each costs about 10 ms of CPU in the client and
    the worker). Dask holds tasks back until a worker is free only for a
    group of more than twice the cluster's threads; fewer it places at once,
    by count (512 runs on two workers as 256, 128, 64, 64: one worker got
    320 runs, the other 192), so the smallest size halves until there are
    that many (and they go to Dask in one call, see _run_on)."""
    even = max(1, min(MAX_BATCH[runner], math.ceil(n_runs / (4 * max(1, n_workers)))))
    if n_workers <= 1:
        return [even] * (n_runs // even) + [n_runs % even] * (n_runs % even > 0)
    smallest = min(MIN_BATCH[runner], even)
    while True:
        sizes, left = [], n_runs
        while left > 0:
            size = min(left, max(smallest, min(MAX_BATCH[runner], math.ceil(left / n_workers))))
            sizes.append(size)
            left -= size
        if len(sizes) > 2 * n_workers or smallest == 1:
            return sizes
        smallest //= 2


def batch_task(runner: str, fmu_data: bytes, runner_data: bytes | None):
    """The task function of a runner and its leading arguments."""
    if runner == "native":
        from .native import run_batch_native
        return run_batch_native, (fmu_data, runner_data)
    if runner == "python":
        return run_batch, (fmu_data,)
    raise StudyError(f"unknown runner {runner!r} (one of {', '.join(RUNNERS)})")


def runner_data(runner: str) -> bytes | None:
    """The native runner's binary (shipped to the workers like the FMU), or None."""
    if runner != "native":
        return None
    from .native import RunnerMissing, binary_bytes
    try:
        return binary_bytes()
    except RunnerMissing as e:
        raise StudyError(str(e)) from None


def run_study(study: Study, fmu: FMUFile, out: str | os.PathLike, client=None,
              workers: int | None = None, scheduler: str | None = None,
              batch_size: int | None = None, resume: bool = False, csv: bool = False,
              progress: bool = True, on_part=None, runner: str = "native") -> pa.Table:
    """Runs the study on Dask and returns the assembled table (also in DIR/sweep.parquet).

    client: an existing dask.distributed.Client (the caller closes it);
    else scheduler (address of a running cluster) or a new LocalCluster
    with `workers` processes. on_part(client, n_done) is called after each
    part is written (the tests use it to kill a worker mid-sweep). runner:
    "native" (the study-runner binary) or "python" (runner.py through ctypes).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fingerprint = study.fingerprint(fmu.sha256)
    schema = table_schema(study, fmu)
    parts, done = _prepare_parts(out, fingerprint, resume)
    todo = [i for i in range(len(study.runs)) if i not in done]
    binary = runner_data(runner) if todo else None

    owned = []
    if todo:
        if client is None:
            from dask.distributed import Client
            if scheduler:
                client = Client(scheduler)
                owned.append(client)
                package = package_zip()
                try:
                    client.upload_file(str(package))
                finally:
                    shutil.rmtree(package.parent, ignore_errors=True)
            else:
                cluster = local_cluster(workers)
                client = Client(cluster)
                owned += [client, cluster]
        try:
            _run_on(client, study, fmu, schema, parts, todo, batch_size, progress, len(done),
                    on_part, runner, binary)
        finally:
            for thing in owned:
                thing.close()
    return assemble(out, schema, len(study.runs), csv=csv)


class Runs:
    """A task's runs, (run index, values) pairs, as one opaque argument: Dask
    walks a plain list of up to 1024 pairs and their dicts in search of keys
    of other tasks (most of the client's CPU time per task)."""

    __slots__ = ("runs",)

    def __init__(self, runs: list[tuple[int, dict]]):
        self.runs = runs


def _run_batch_of(task, *args):
    """On the worker: the runner's task function with the runs unwrapped."""
    *leading, runs, scenario = args
    return task(*leading, runs.runs, scenario)


def _run_on(client, study, fmu, schema, parts, todo, batch_size, progress, n_done, on_part,
            runner, binary):
    from dask.distributed import as_completed

    # Tasks that run at once: the cluster's threads.
    workers = client.scheduler_info().get("workers", {}).values()
    n_workers = max(1, sum(w.get("nthreads", 1) for w in workers))
    if batch_size:
        batches = [todo[i:i + batch_size] for i in range(0, len(todo), batch_size)]
    else:
        starts = list(itertools.accumulate(default_batch_sizes(len(todo), n_workers, runner),
                                           initial=0))
        batches = [todo[a:b] for a, b in zip(starts, starts[1:])]
    data = client.scatter(fmu.data, broadcast=True, hash=False)
    exe = client.scatter(binary, broadcast=True, hash=False) if binary is not None else None
    task, args = batch_task(runner, data, exe)
    tag = uuid.uuid4().hex[:8]
    # One graph: Dask queues a group of tasks until a worker is free only
    # when it sees the whole group at once; tasks submitted one by one are
    # each placed ahead on a worker while the group is still small.
    n = len(batches)
    futures = client.map(_run_batch_of, [task] * n, *([a] * n for a in args),
                         [Runs([(i, study.runs[i]) for i in batch]) for batch in batches],
                         [study.scenario] * n, key=[f"study-batch-{tag}-{k}" for k in range(n)],
                         retries=2, pure=False)
    bar = Progress(len(study.runs), n_done, enabled=progress)
    written = 0
    for future in as_completed(futures):
        result = future.result()
        rows = result["rows"]
        table = rows_to_table(rows, study, fmu, schema)
        _write_atomic(table, parts / f"part-{tag}-{future.key.rsplit('-', 1)[1]:0>6}.arrow",
                      _write_ipc)
        written += 1
        bar.update(len(rows), failed=sum(not r["ok"] for r in rows))
        if on_part is not None:
            on_part(client, written)


def serial_rows(study: Study, fmu: FMUFile, fresh_instance: bool = True,
                runner: str = "python") -> list[dict]:
    """All runs in this process (Python) or one runner process (native), one after the
    other: the references the tests compare with."""
    runs = list(enumerate(study.runs))
    if runner == "python":
        return run_batch(fmu.data, runs, study.scenario, fresh_instance=fresh_instance)["rows"]
    task, args = batch_task(runner, fmu.data, runner_data(runner))
    return task(*args, runs, study.scenario)["rows"]

