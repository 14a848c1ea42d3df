#!/usr/bin/env bash
# The main job: builds both FMUs (FMI 2.0 and 3.0) and runs the paper's
# scenarios and a loading cycle (both directions, a pause, one bed by hand)
# through fmpy, writing CSV results and PNG plots into out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build_fmu.sh
.venv/bin/python scripts/run_paper.py --fmu dist/ShellConveyor.fmu --out out
.venv/bin/python scripts/loading_cycle.py --fmu dist/ShellConveyor.fmu --out out
