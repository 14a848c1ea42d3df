#!/usr/bin/env bash
# Builds the release library and packs it into dist/ShellConveyor.fmu.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked -p shell_conveyor
cargo run --release --locked -q -p fmu-package -- \
  target/release/libshell_conveyor.so modelDescription dist/ShellConveyor.fmu
