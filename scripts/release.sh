#!/usr/bin/env bash
# Builds the FMUs for every platform and the SSP files, and writes
# dist/release/: ShellConveyor-<version>.fmu (FMI 2.0),
# ShellConveyor-fmi3-<version>.fmu (FMI 3.0), <name>-<version>.ssp for each
# dist/*.ssp (at least ShellConveyor.ssp and LoadingCycle.ssp),
# ValveController-<its version>.fmu, and SHA256SUMS (sha256sum format; check
# with `sha256sum -c SHA256SUMS` in that folder). <version> is Cargo.toml's,
# which build.rs makes both conveyor model descriptions carry; the
# controller's is crates/valve-controller/Cargo.toml's, which its build.rs
# makes its description carry. The release refuses FMUs that name another
# version or lack a platform.
#   --no-build   release what DIST already holds (default dist/)
#   --dist DIR   where the FMUs and .ssp files are (default dist/)
#   --out DIR    where the release goes (default DIST/release/)
set -euo pipefail
cd "$(dirname "$0")/.."
build=1 dist=dist out=
while [ $# -gt 0 ]; do
  case $1 in
    --no-build) build=0 ;;
    --dist) dist=$2; shift ;;
    --out) out=$2; shift ;;
    *) echo "usage: release.sh [--no-build] [--dist DIR] [--out DIR]" >&2; exit 2 ;;
  esac
  shift
done
out=${out:-$dist/release}
crate_version() { sed -n 's/^version = "\(.*\)"$/\1/p' "$1" | head -n 1; }
version=$(crate_version Cargo.toml)
controller_version=$(crate_version crates/valve-controller/Cargo.toml)
if [ "$build" = 1 ]; then
  # A release has every platform, whatever the shell asks for.
  SHELL_CONVEYOR_HOST_ONLY=0 bash scripts/build_fmu.sh
  .venv/bin/python scripts/make_ssp.py
fi
python=$(command -v .venv/bin/python || command -v python3)
check() { # FMU VERSION, binaries it must hold...
  local fmu=$1 version=$2; shift 2
  "$python" - "$fmu" "$version" "$@" <<'PY'
import re, sys, zipfile
fmu, version, *binaries = sys.argv[1:]
with zipfile.ZipFile(fmu) as z:
    names = set(z.namelist())
    head = z.read("modelDescription.xml").decode("utf-8")
found = re.search(r'<fmiModelDescription[^>]*\sversion="([^"]*)"', head)
problems = [] if found and found.group(1) == version else [f"version {found and found.group(1)!r}, its Cargo.toml has {version!r}"]
problems += [f"no {b}" for b in binaries + ["documentation/licenses/LICENSE.txt"] if b not in names]
if problems:
    sys.exit(f"release.sh: {fmu}: " + "; ".join(problems))
PY
}
check "$dist/ShellConveyor.fmu" "$version" binaries/linux64/ShellConveyor.so binaries/win64/ShellConveyor.dll
check "$dist/ShellConveyor-fmi3.fmu" "$version" binaries/x86_64-linux/ShellConveyor.so \
  binaries/x86_64-windows/ShellConveyor.dll binaries/aarch64-linux/ShellConveyor.so
check "$dist/ValveController.fmu" "$controller_version" binaries/linux64/ValveController.so \
  binaries/win64/ValveController.dll
shopt -s nullglob
for system in ShellConveyor LoadingCycle; do
  if [ ! -f "$dist/$system.ssp" ]; then
    echo "release.sh: no $system.ssp in $dist (scripts/make_ssp.py writes it)" >&2
    exit 1
  fi
done
ssps=("$dist"/*.ssp)
rm -rf "$out"
mkdir -p "$out"
cp "$dist/ShellConveyor.fmu" "$out/ShellConveyor-$version.fmu"
cp "$dist/ShellConveyor-fmi3.fmu" "$out/ShellConveyor-fmi3-$version.fmu"
cp "$dist/ValveController.fmu" "$out/ValveController-$controller_version.fmu"
for ssp in "${ssps[@]}"; do
  cp "$ssp" "$out/$(basename "$ssp" .ssp)-$version.ssp"
done
(cd "$out" && sha256sum -- *.fmu *.ssp > SHA256SUMS)
echo "release $version in $out:"
cat "$out/SHA256SUMS"
