#!/usr/bin/env bash
# Benchmark through the C API (in-process) and through fmpy, and the
# work-precision comparison with SUNDIALS CVODE (diagrams into out/); prints
# Markdown.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >&2
cargo build --release --locked -q -p shell_conveyor
bash scripts/build_fmu.sh >&2
echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo
cargo bench --locked -q --bench doStep 2>/dev/null
echo
echo "## Work-precision against CVODE (SUNDIALS 7.1.1, static, optimised)"
echo
mkdir -p out
cargo build --release --locked -q -p cvode-bench
target/release/cvode-bench out/work_precision.csv
.venv/bin/python scripts/plot_work_precision.py out/work_precision.csv out/work_precision.png >&2
echo
.venv/bin/python - <<'PY'
import time
from fmpy import simulate_fmu, read_model_description, extract
fmu = "dist/ShellConveyor.fmu"
md = read_model_description(fmu)
unzipped = extract(fmu)
case = {"m_conveyor": 591, "F_N": 5886, "f": 4250 / 5886}
print("| fmpy simulate_fmu, 4 s, h = 1e-3 | total [ms] | of which in the FMU (C API, doStep) |")
print("|---|---|---|")
for dof in (1, 2):
    samples = []
    for _ in range(5):
        start = time.perf_counter()
        simulate_fmu(unzipped, model_description=md, stop_time=4, output_interval=1e-3,
                     start_values=dict(case, dof=dof))
        samples.append(time.perf_counter() - start)
    print(f"| dof {dof} | {sorted(samples)[2] * 1e3:.0f} | see the table above |")
print()
print("| fmpy, full_dirty, 4 s, output every 1e-3 s | Co-Simulation [ms] | Model Exchange, CVODE rtol 1e-7 [ms] |")
print("|---|---|---|")
for dof in (1, 2):
    medians = []
    for kind, tolerance in (("CoSimulation", None), ("ModelExchange", 1e-7)):
        samples = []
        for _ in range(5):
            start = time.perf_counter()
            simulate_fmu(unzipped, model_description=md, fmi_type=kind, stop_time=4, output_interval=1e-3,
                         relative_tolerance=tolerance, start_values=dict(case, dof=dof))
            samples.append(time.perf_counter() - start)
        medians.append(sorted(samples)[2] * 1e3)
    print(f"| dof {dof} | {medians[0]:.0f} | {medians[1]:.0f} |")
PY
echo
echo "Design studies on Dask, the native runner against the FMU's own time per run (scripts/sweep.py --bench):"
echo
.venv/bin/python scripts/sweep.py --bench
