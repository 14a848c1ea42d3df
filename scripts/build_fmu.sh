#!/usr/bin/env bash
# Builds the release library and packs it into dist/ShellConveyor.fmu (FMI 2.0)
# and dist/ShellConveyor-fmi3.fmu (FMI 3.0, with the model description build.rs
# generates from the same declaration).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked -p shell_conveyor
cargo run --release --locked -q -p fmu-package -- \
  target/release/libshell_conveyor.so modelDescription dist/ShellConveyor.fmu
fmi3_description=$(cargo build --release --locked -p shell_conveyor --message-format=json 2>/dev/null |
  .venv/bin/python -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "build-script-executed" and "#shell_conveyor@" in m["package_id"]:
        print(m["out_dir"] + "/fmi3/modelDescription.xml")')
cargo run --release --locked -q -p fmu-package -- --description "$fmi3_description" \
  target/release/libshell_conveyor.so modelDescription dist/ShellConveyor-fmi3.fmu
