#!/usr/bin/env bash
# Builds the release library for Linux x86-64 (the tests' in target/release,
# the FMU's against glibc 2.17 by scripts/build_cross.sh) and, unless
# --host-only or SHELL_CONVEYOR_HOST_ONLY=1, for Windows x86-64 and Linux
# aarch64 (scripts/build_cross.sh), and packs dist/ShellConveyor.fmu (FMI 2.0:
# binaries/linux64 and binaries/win64) and dist/ShellConveyor-fmi3.fmu
# (FMI 3.0: x86_64-linux, x86_64-windows, aarch64-linux; with the model
# description build.rs generates from the same declaration), and
# dist/ValveController.fmu (FMI 2.0 Co-Simulation, the loading program on the
# same FMI shell: binaries/linux64 and binaries/win64, built alike; its
# aarch64 library is built and tested too, but FMI 2.0 names no folder for
# it) and dist/ValveController-fmi3.fmu (FMI 3.0 Co-Simulation from the same
# libraries: x86_64-linux, x86_64-windows, aarch64-linux). Every binary is
# also kept in dist/binaries/<FMI 3.0 platform>/. Also builds the native
# runner of design studies, target/release/study-runner (scripts/sweep.py).
set -euo pipefail
cd "$(dirname "$0")/.."
for arg in "$@"; do
  case $arg in
    --host-only) export SHELL_CONVEYOR_HOST_ONLY=1 ;;
    *) echo "usage: build_fmu.sh [--host-only]" >&2; exit 2 ;;
  esac
done
bash scripts/setup.sh
# The tests' host libraries (target/release), linked against this machine's glibc.
cargo build --release --locked -p shell_conveyor
cargo build --release --locked -p valve_controller
# The native runner of design studies (scripts/sweep.py), for this host.
cargo build --release --locked -p study-runner
# The FMUs': Linux x86-64 against glibc 2.17, like the other platforms'.
platforms=(x86_64-linux)
[ "${SHELL_CONVEYOR_HOST_ONLY:-0}" = 1 ] || platforms+=(x86_64-windows aarch64-linux)
bash scripts/build_cross.sh "${platforms[@]}"
# PLATFORM=LIBRARY for the packer: what build_cross.sh wrote for the model.
binaries_of() { # binaries_of MODEL_IDENTIFIER
  local platform
  for platform in "${platforms[@]}"; do
    case $platform in
      *-windows) echo "$platform=dist/binaries/$platform/$1.dll" ;;
      *) echo "$platform=dist/binaries/$platform/$1.so" ;;
    esac
  done
}
mapfile -t binaries < <(binaries_of ShellConveyor)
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
mapfile -t binaries < <(binaries_of ValveController)
cargo run --release --locked -q -p fmu-package -- crates/valve-controller/modelDescription dist/ValveController.fmu \
  "${binaries[@]}"
# Its FMI 3.0 variant: the same libraries, the description its build script generates.
cargo run --release --locked -q -p fmu-package -- --description "$(fmi3_description valve_controller)" \
  crates/valve-controller/modelDescription dist/ValveController-fmi3.fmu "${binaries[@]}"
