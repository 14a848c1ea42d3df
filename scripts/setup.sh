#!/usr/bin/env bash
# Installs what building and testing need, idempotently, and only what is
# missing. Each requirement is detected the way its consumer looks for it:
#   - libclang for the bindgen step of fmi-sys: the C library that clang-sys
#     loads (LIBCLANG_PATH, or libclang.so, libclang-N.so, libclang.so.N,
#     libclang-N.so.N in the linker's cache), and clang's own headers
#     (stddef.h in its resource directory); else apt's libclang-dev;
#   - valgrind that runs; a python3 whose venv module makes a venv with pip
#     (else apt's python3-venv); clippy and rustfmt (rustup components);
#   - libtbb.so.12 in the linker's cache, which ecospy's library links (else
#     apt's libtbb12);
#   - the venv .venv with scripts/requirements.txt (fmpy, numpy, matplotlib,
#     pytest, Dask, pyarrow, and the SSP engines libcosimpy and ecospy).
# Unless SHELL_CONVEYOR_HOST_ONLY=1, also the other platforms: the commands
# of the mingw-w64 and aarch64 cross compilers, the aarch64 C library, wine
# and qemu-aarch64; and the Rust targets x86_64-pc-windows-gnu and
# aarch64-unknown-linux-gnu, by `rustup target add` first, and only where that
# cannot be done by Debian's rustc-web with its std sources (-Zbuild-std).
#
# --dry-run changes nothing: it prints the apt packages it would install
# ("setup: would install: ...") and stops.
set -euo pipefail
cd "$(dirname "$0")/.."
host_only=${SHELL_CONVEYOR_HOST_ONLY:-0}
dry_run=0
for arg in "$@"; do
  case $arg in
    --dry-run) dry_run=1 ;;
    *) echo "usage: setup.sh [--dry-run]" >&2; exit 2 ;;
  esac
done

need_apt=()
need_dpkg() { # adds each package that dpkg does not list as installed
  for package in "$@"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q 'ok installed' || need_apt+=("$package")
  done
}
need_command() { # need_command COMMAND PACKAGE: the package when the command is not on PATH
  command -v "$1" >/dev/null || need_apt+=("$2")
}

# Whether a library in the linker's cache has a name matching the regex $1.
# The list is read whole first: `grep -q` in a pipe stops reading early, and
# with pipefail the writer's SIGPIPE would turn a match into a miss.
linker_cache_has() {
  local names
  names=$(ldconfig -p 2>/dev/null | awk '{print $1}')
  grep -Eq "$1" <<<"$names"
}
# clang-sys's names for the C library (not libclang-cpp, the C++ interface).
libclang_pattern='^libclang(-[0-9.]+)?\.so(\.[0-9.]+)?$'
has_libclang() {
  if [ -n "${LIBCLANG_PATH:-}" ]; then
    local names
    names=$(find "$LIBCLANG_PATH" -maxdepth 1 -printf '%f\n' 2>/dev/null)
    grep -Eq "$libclang_pattern" <<<"$names"
    return
  fi
  linker_cache_has "$libclang_pattern"
}
# bindgen parses the FMI headers with clang, which takes stddef.h from its
# resource directory (Debian: libclang-common-N-dev).
has_clang_headers() {
  compgen -G '/usr/lib/llvm-*/lib/clang/*/include/stddef.h' >/dev/null ||
    compgen -G '/usr/lib/clang/*/include/stddef.h' >/dev/null
}
{ has_libclang && has_clang_headers; } || need_apt+=(libclang-dev)
valgrind --version >/dev/null 2>&1 || need_apt+=(valgrind)
# SUNDIALS (CVODE for the Model Exchange loop and the benchmark) is built from
# sundials-sys's bundled sources with cmake.
need_command cmake cmake
need_command chromium chromium # the documentation's browser test and figure script run `chromium`

# What `python3 -m venv` needs: venv itself, and ensurepip with its wheels.
venv_works() {
  local probe
  probe=$(mktemp -d)
  python3 -m venv "$probe/venv" >/dev/null 2>&1 && "$probe/venv/bin/python" -m pip --version >/dev/null 2>&1
  local status=$?
  rm -rf "$probe"
  return $status
}
[ -x .venv/bin/python ] || venv_works || need_apt+=(python3-venv)
# ecospy's libecosc.so links libtbb.so.12 (oneTBB), which its wheel does not ship.
linker_cache_has '^libtbb\.so\.12$' || need_apt+=(libtbb12)

cross_targets=(x86_64-pc-windows-gnu aarch64-unknown-linux-gnu)
has_rustup_target() {
  command -v rustup >/dev/null && rustup target list --installed 2>/dev/null | grep -qx "$1"
}
if [ "$host_only" != 1 ]; then
  need_command x86_64-w64-mingw32-gcc gcc-mingw-w64-x86-64
  need_command aarch64-linux-gnu-gcc gcc-aarch64-linux-gnu
  [ -f /usr/aarch64-linux-gnu/lib/libc.so.6 ] || need_dpkg libc6-dev-arm64-cross
  # Where the cross tests look for wine: Debian's wine64 keeps its loader outside PATH.
  [ -x /usr/lib/wine/wine64 ] || command -v wine64 >/dev/null || command -v wine >/dev/null || need_apt+=(wine64)
  need_command qemu-aarch64 qemu-user
  # The light route: rustup's prebuilt std (seconds to a minute), bounded in time.
  route=rustup
  for target in "${cross_targets[@]}"; do
    has_rustup_target "$target" && continue
    if [ "$dry_run" = 1 ] && command -v rustup >/dev/null; then
      echo "setup: would add the Rust target $target with rustup"
      continue
    fi
    if command -v rustup >/dev/null; then
      echo "setup: adding the Rust target $target with rustup"
      timeout 300 rustup target add "$target" >/dev/null 2>&1 || true
    fi
    has_rustup_target "$target" || route=debian
  done
  if [ "$route" = rustup ]; then
    echo "setup: cross targets: rustup's ${cross_targets[*]}"
  else
    # The heavy route (about 2.5 GB): Debian's rustc builds std for the target.
    echo "setup: cross targets: rustup cannot add them; Debian's rustc-web with -Zbuild-std"
    need_dpkg rustc-web cargo-web rust-web-src libstd-rust-web-dev
  fi
fi

if [ "$dry_run" = 1 ]; then
  echo "setup: would install: ${need_apt[*]}"
  exit 0
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  echo "setup: installing ${need_apt[*]} with apt"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
fi

for component in clippy rustfmt; do
  if ! cargo "${component/rustfmt/fmt}" --version >/dev/null 2>&1 && command -v rustup >/dev/null; then
    echo "setup: adding the Rust component $component"
    rustup component add "$component"
  fi
done

stamp=.venv/.requirements
if [ ! -x .venv/bin/python ] || ! cmp -s scripts/requirements.txt "$stamp"; then
  echo "setup: creating the Python venv in .venv"
  python3 -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check -r scripts/requirements.txt
  cp scripts/requirements.txt "$stamp"
fi
