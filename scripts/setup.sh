#!/usr/bin/env bash
# Installs what building and testing need, idempotently: libclang (for the
# bindgen step of fmi-sys) and valgrind through apt when missing, clippy and
# rustfmt through rustup, and a Python venv in .venv with fmpy, numpy,
# matplotlib, pytest, Dask and pyarrow (scripts/requirements.txt). Unless
# SHELL_CONVEYOR_HOST_ONLY=1, also what the Windows x86-64 and Linux aarch64
# builds and their tests need: the mingw-w64 and aarch64 cross compilers,
# wine64 and qemu-user, and, where rustup has not the two targets, Debian's
# rustc-web with its std sources.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
ldconfig -p 2>/dev/null | grep -q 'libclang.*\.so' || need_apt+=(libclang-dev)
command -v valgrind >/dev/null || need_apt+=(valgrind)
python3 -c 'import ensurepip, venv' 2>/dev/null || need_apt+=(python3-venv)
need_dpkg() { # adds each package that dpkg does not list as installed
  for package in "$@"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q 'ok installed' || need_apt+=("$package")
  done
}
if [ "${SHELL_CONVEYOR_HOST_ONLY:-0}" != 1 ]; then
  need_dpkg gcc-mingw-w64-x86-64 gcc-aarch64-linux-gnu libc6-dev-arm64-cross wine64 qemu-user
  installed_targets=$(rustup target list --installed 2>/dev/null || true)
  for target in x86_64-pc-windows-gnu aarch64-unknown-linux-gnu; do
    if ! grep -qx "$target" <<<"$installed_targets"; then
      need_dpkg rustc-web cargo-web rust-web-src libstd-rust-web-dev
      break
    fi
  done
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
