#!/usr/bin/env bash
# The main job: builds both FMUs (FMI 2.0 and 3.0; Linux x86-64, Windows
# x86-64 and Linux aarch64 binaries; --host-only or SHELL_CONVEYOR_HOST_ONLY=1
# for Linux x86-64 alone) and runs the paper's scenarios and a loading cycle
# (both directions, a pause, one bed by hand) through fmpy, writing CSV
# results and PNG plots into out/, the FMI cross-check tree into
# out/cross-check/, and dist/ShellConveyor.ssp with its four load cases, run
# in libcosim (out/ssp/), and dist/LoadingCycle.ssp (the conveyor under the
# valve controller FMU) run in libcosim beside the event-exact Python
# controller, both in one figure (out/ssp/LoadingCycle_libcosim.png).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build_fmu.sh "$@"
.venv/bin/python scripts/run_paper.py --fmu dist/ShellConveyor.fmu --out out
.venv/bin/python scripts/loading_cycle.py --fmu dist/ShellConveyor.fmu --out out
.venv/bin/python scripts/cross_check.py --fmu dist/ShellConveyor.fmu --out out/cross-check
.venv/bin/python scripts/make_ssp.py && .venv/bin/python scripts/run_ssp.py --engine libcosim --out out/ssp
.venv/bin/python scripts/run_ssp.py --engine libcosim --ssp dist/LoadingCycle.ssp --case empty_clean full_dirty \
  --compare-python --out out/ssp
