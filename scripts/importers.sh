#!/usr/bin/env bash
# Runs the FMU through two Rust importers and compares them with fmpy
# (tests/python/test_importers.py):
#   - fmi-sim 0.7.0 (CLI from crates.io, written independently of fmpy),
#     installed into the user's cache only when that binary is missing
#     or is another version (cold: 5-9 min on 2 cores);
#   - tests/importers/fmi_rs_probe, a small runner on the fmi-rs 0.3.4 library,
#     built (release, --locked) into the same cache (cold: ~2 min).
# Idempotent; warm it takes seconds. Uses dist/ShellConveyor.fmu (or
# $SHELL_CONVEYOR_FMU) and builds it only when it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh # .venv, and libclang for fmi-sys's bindgen step in fmi-sim

fmu=${SHELL_CONVEYOR_FMU:-dist/ShellConveyor.fmu}
if [ ! -f "$fmu" ]; then
  echo "importers: $fmu is missing, building it"
  bash scripts/build_fmu.sh
fi

# Built once per machine, outside the work tree, so that fresh clones (CI) reuse them.
importers_dir=${XDG_CACHE_HOME:-$HOME/.cache}/shell-conveyor-importers
fmi_sim_version=0.7.0
fmi_sim_root=$importers_dir/fmi-sim
fmi_sim=$fmi_sim_root/bin/fmi-sim
installed=""
# fmi-sim 0.7.0 answers --version with "Error: fmi-sim 0.7.0" and exit code 1.
if [ -x "$fmi_sim" ]; then
  installed=$(RUST_BACKTRACE=0 RUST_LIB_BACKTRACE=0 "$fmi_sim" --version 2>&1 || true)
fi
if [ "${installed#Error: }" != "fmi-sim $fmi_sim_version" ]; then
  echo "importers: installing fmi-sim $fmi_sim_version into $fmi_sim_root (cargo install, 5-9 min)"
  cargo install fmi-sim --version "$fmi_sim_version" --locked --force --quiet --root "$fmi_sim_root"
fi

probe_manifest=tests/importers/fmi_rs_probe/Cargo.toml
echo "importers: building fmi-rs-probe (fmi-rs 0.3.4) into $importers_dir"
cargo build --release --locked --quiet --manifest-path "$probe_manifest" --target-dir "$importers_dir"
fmi_rs_probe=$importers_dir/release/fmi-rs-probe

echo "importers: running tests/python/test_importers.py (fmi-sim, fmi-rs-probe, fmpy)"
SHELL_CONVEYOR_FMI_SIM=$fmi_sim SHELL_CONVEYOR_FMI_RS_PROBE=$fmi_rs_probe \
  .venv/bin/python -m pytest tests/python/test_importers.py -q
