#!/usr/bin/env bash
# Builds the release library for Linux x86-64 (the tests' in target/release,
# the FMU's against glibc 2.17 by scripts/build_cross.sh) and, unless
# --host-only or SHELL_CONVEYOR_HOST_ONLY=1, for Windows x86-64 and Linux
# aarch64 (scripts/build_cross.sh), and packs dist/ShellConveyor.fmu (FMI 2.0:
# binaries/linux64 and binaries/win64) and dist/ShellConveyor-fmi3.fmu
# (FMI 3.0: x86_64-linux, x86_64-windows, aarch64-linux; with the model
# description build.rs generates from the same declaration), and
# dist/ValveController.fmu and dist/ValveController-fmi3.fmu (FMI 2.0 and 3.0
# Co-Simulation, the loading program on the same FMI shell; Linux x86-64, from
# target/release). Every binary is
# also kept in dist/binaries/<FMI 3.0 platform>/. Also builds the native runner
# of design studies, target/release/study-runner (scripts/sweep.py).
set -euo pipefail
cd "$(dirname "$0")/.."
for arg in "$@"; do
  case $arg in
    --host-only) export SHELL_CONVEYOR_HOST_ONLY=1 ;;
    *) echo "usage: build_fmu.sh [--host-only]" >&2; exit 2 ;;
  esac
done
bash scripts/setup.sh
# The tests' host library (target/release), linked against this machine's glibc.
cargo build --release --locked -p shell_conveyor
# The native runner of design studies (scripts/sweep.py), for this host.
cargo build --release --locked -p study-runner
# The FMU's: Linux x86-64 against glibc 2.17, like the other platforms'.
binaries=(x86_64-linux=dist/binaries/x86_64-linux/ShellConveyor.so)
if [ "${SHELL_CONVEYOR_HOST_ONLY:-0}" != 1 ]; then
  bash scripts/build_cross.sh
  binaries+=(x86_64-windows=dist/binaries/x86_64-windows/ShellConveyor.dll
    aarch64-linux=dist/binaries/aarch64-linux/ShellConveyor.so)
else
  bash scripts/build_cross.sh x86_64-linux
fi
cargo run --release --locked -q -p fmu-package -- modelDescription dist/ShellConveyor.fmu "${binaries[@]}"
# The FMI 3.0 model description the build script of package $1 generated.
fmi3_description() {
  cargo build --release --locked -p "$1" --message-format=json 2>/dev/null |
    .venv/bin/python -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "build-script-executed" and "#" + sys.argv[1] + "@" in m["package_id"]:
        print(m["out_dir"] + "/fmi3/modelDescription.xml")' "$1"
}
cargo run --release --locked -q -p fmu-package -- --description "$(fmi3_description shell_conveyor)" \
  modelDescription dist/ShellConveyor-fmi3.fmu "${binaries[@]}"
# The loading program's controller, on the same shell (crates/valve-controller).
cargo build --release --locked -p valve_controller
cargo run --release --locked -q -p fmu-package -- crates/valve-controller/modelDescription dist/ValveController.fmu \
  x86_64-linux=target/release/libvalve_controller.so
# Its FMI 3.0 variant: the same library, the description its build script generates.
cargo run --release --locked -q -p fmu-package -- --description "$(fmi3_description valve_controller)" \
  crates/valve-controller/modelDescription dist/ValveController-fmi3.fmu \
  x86_64-linux=target/release/libvalve_controller.so
