#!/usr/bin/env bash
# Runs every test: formatting and lints, the Rust model and C-API tests (FMI 2.0
# and 3.0), the C-API lifecycle under valgrind, the fmpy tests against both
# packed FMUs (dist/ShellConveyor.fmu, dist/ShellConveyor-fmi3.fmu), Model
# Exchange in a CVODE loop like fmusim's, the
# same FMU run by two independent importers (fmi-sim, fmi-rs), and the
# Windows x86-64 and Linux aarch64 binaries under wine and qemu-user
# (tests/python/test_cross_platform.py; skipped with --host-only or
# SHELL_CONVEYOR_HOST_ONLY=1).
set -euo pipefail
cd "$(dirname "$0")/.."
for arg in "$@"; do
  case $arg in
    --host-only) export SHELL_CONVEYOR_HOST_ONLY=1 ;;
    *) echo "usage: test.sh [--host-only]" >&2; exit 2 ;;
  esac
done
bash scripts/setup.sh

echo "== cargo fmt, clippy"
cargo fmt --all --check
cargo clippy --all-targets --locked -q -- -D warnings
cargo clippy -p fmu-shell -p valve_controller -p fmu-package -p study-runner --all-targets --locked -q -- -D warnings

echo "== Rust tests (model, solver, C API)"
# The C-API tests load the cdylib, which cargo test does not rebuild.
cargo build --release --locked -p shell_conveyor
cargo test --release --locked
# The FMI shell against a mock model, and the controller on it.
cargo test --release --locked -p fmu-shell -p valve_controller

echo "== C API under valgrind (one lifecycle per model, saved states, leaks; Model Exchange bad calls; FMI 3.0 early return)"
test_binary() {
  cargo test --release --locked --test "$1" --no-run --message-format=json 2>/dev/null |
    .venv/bin/python -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == sys.argv[1] and m.get("executable"):
        print(m["executable"])' "$1"
}
memcheck() {
  valgrind -q --error-exitcode=1 --leak-check=full --show-possibly-lost=no --errors-for-leak-kinds=definite,indirect \
    "$(test_binary "$1")" --exact "$2" --test-threads 1
}
memcheck c_api full_lifecycle_of_both_models
memcheck model_exchange model_exchange_bad_calls_answer_error_with_a_reason
memcheck fmi3 early_return_stops_at_every_event_and_event_mode_takes_the_valve_command
memcheck fmi3 states_round_trip_and_fmi2_states_are_refused

echo "== FMU package (all platforms), fmpy tests, wine and qemu-user tests"
bash scripts/build_fmu.sh
.venv/bin/fmpy validate dist/ShellConveyor.fmu
.venv/bin/fmpy validate dist/ShellConveyor-fmi3.fmu
.venv/bin/fmpy validate dist/ValveController.fmu
.venv/bin/fmpy validate dist/ValveController-fmi3.fmu
.venv/bin/python -m pytest tests/python -q --ignore=tests/python/test_importers.py

echo "== Model Exchange in fmusim's CVODE loop (tests/importers/cvode_me) against Co-Simulation"
# SUNDIALS is built from sundials-sys's bundled sources (cmake), once per
# machine into the importers' cache (cold: 2-5 minutes on 2 cores; the run: about 1 s).
importers_dir=${XDG_CACHE_HOME:-$HOME/.cache}/shell-conveyor-importers
cargo build --release --locked --quiet -p cvode-me --target-dir "$importers_dir"
# Linted where SUNDIALS is built (the same profile reuses its build).
cargo clippy --release --locked -q -p cvode-me -p cvode-bench --all-targets --target-dir "$importers_dir" -- -D warnings
"$importers_dir/release/cvode-me" target/release/libshell_conveyor.so modelDescription/modelDescription.xml scripts/ssp

echo "== Second importers: fmi-sim and fmi-rs against fmpy"
bash scripts/importers.sh
