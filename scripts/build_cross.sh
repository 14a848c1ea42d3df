#!/usr/bin/env bash
# Builds the FMUs' binaries that are not the tests' host libraries, for each
# model (package -> modelIdentifier: shell_conveyor -> ShellConveyor,
# valve_controller -> ValveController):
#   x86_64-linux    Rust target x86_64-unknown-linux-gnu, glibc 2.17  -> dist/binaries/x86_64-linux/<model>.so
#   aarch64-linux   Rust target aarch64-unknown-linux-gnu, glibc 2.17 -> dist/binaries/aarch64-linux/<model>.so
#   x86_64-windows  Rust target x86_64-pc-windows-gnu                 -> dist/binaries/x86_64-windows/<model>.dll
# and, for the tests, the conveyor's each with the test export of the
# feature panic-probe (target/cross/panic-probe/<platform>/).
# Arguments name the platforms to build (default: all three).
#
# The Linux libraries link with cargo-zigbuild against zig's glibc 2.17
# stubs (the manylinux2014 baseline: RHEL 7 and later), so they load on
# older hosts than the build machine's glibc; cargo-zigbuild and zig come
# pinned from PyPI into the venv (scripts/requirements.txt). rustc compiles
# the same code either way: the linker alone differs, the results do not.
#
# Where the Rust toolchain on PATH has the target installed (rustup), it is
# used as it is. Otherwise Debian's rustc-web builds std for the target from
# rust-web-src (-Zbuild-std, allowed by RUSTC_BOOTSTRAP=1), with /usr/bin
# first on PATH so that the rustup proxies do not take over. The cargo target
# directory lives in ~/.cache/shell-conveyor/cross-target and zig's cache in
# ~/.cache/shell-conveyor/zig, so std, the dependencies and zig's libc stubs
# are built once per machine; the models' own crates are rebuilt from this
# tree's sources by cargo as usual.
set -euo pipefail
cd "$(dirname "$0")/.."
cache=${XDG_CACHE_HOME:-$HOME/.cache}/shell-conveyor
export CARGO_TARGET_DIR=$cache/cross-target
export ZIG_GLOBAL_CACHE_DIR=$cache/zig
# Every checkout on the machine shares that target directory, and a cdylib's
# file name there carries no hash of its checkout: between one checkout's
# build and its copy, another's clean or build would take or replace the
# library. One build_cross.sh at a time holds the lock.
mkdir -p "$cache"
exec {lock}>"$cache/cross-target.lock"
flock -n "$lock" || { echo "build_cross: waiting for another checkout's cross build"; flock "$lock"; }
PATH="$PWD/.venv/bin:$PATH"
glibc=2.17

# platform (FMI 3.0 name), Rust target, prefix and extension of a shared library there
targets=(
  "x86_64-linux x86_64-unknown-linux-gnu lib so"
  "x86_64-windows x86_64-pc-windows-gnu - dll"
  "aarch64-linux aarch64-unknown-linux-gnu lib so"
)
# package, modelIdentifier (the binary's name in the FMU)
models=(
  "shell_conveyor ShellConveyor"
  "valve_controller ValveController"
)
wanted=("$@")
[ ${#wanted[@]} -gt 0 ] || wanted=(x86_64-linux x86_64-windows aarch64-linux)

# The bindgen step of fmi-sys parses the FMI headers as the target would:
# for mingw it needs gcc's own include directory (mm_malloc.h).
BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu="-I$(x86_64-w64-mingw32-gcc -print-file-name=include)"
export BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu
# cargo-zigbuild would hand bindgen zig's headers but fails to collect them
# for a glibc-versioned target (zig cc rejects "x86_64-...-gnu.2.17" as a
# clang triple), leaving bindgen without stddef.h. fmi-sys binds the FMI
# headers' types only, so the C library headers of the build machine (or
# of its cross gcc) do. bindgen reads the variable under the hyphenated
# target name first, the one cargo-zigbuild would set.
linux_headers() { # linux_headers RUST_TARGET
  case $1 in
    x86_64-*) echo "-I$(gcc -print-file-name=include) -I/usr/include/x86_64-linux-gnu -I/usr/include" ;;
    aarch64-*) echo "-I$(aarch64-linux-gnu-gcc -print-file-name=include) -I/usr/aarch64-linux-gnu/include" ;;
  esac
}

# The workspace's own crates that the models link. Cargo names a path
# crate's artifacts without the checkout's path, so in the shared target
# directory another checkout's build of them looks fresh here: they are
# rebuilt from this tree with the model.
linked_workspace_crates=(fmu-shell)

clean() { # clean PACKAGE RUST_TARGET: drop this tree's crates' artifacts, keep std and the dependencies
  local packages=(-p "$1")
  for crate in "${linked_workspace_crates[@]}"; do packages+=(-p "$crate"); done
  if has_rustup_target "$2"; then
    cargo clean -q --release "${packages[@]}" --target "$2"
  else
    PATH="/usr/bin:$PATH" RUSTC=/usr/bin/rustc /usr/bin/cargo clean -q --release "${packages[@]}" --target "$2"
  fi
}

has_rustup_target() {
  command -v rustup >/dev/null && rustup target list --installed 2>/dev/null | grep -qx "$1"
}

build() { # build PACKAGE RUST_TARGET [cargo options...]
  local package=$1 target=$2
  shift 2
  local started=$SECONDS
  # The cache is shared by every checkout on the machine; cargo's freshness
  # check compares file times, and a cdylib's file name carries no hash of
  # its checkout, so the model's own crate (and the variable table its
  # build script generates) is always built anew from this tree.
  clean "$package" "$target"
  local cargo=(cargo build) target_spec=$target
  if [[ $target == *-linux-gnu ]]; then
    cargo=(env "BINDGEN_EXTRA_CLANG_ARGS_$target=$(linux_headers "$target")" cargo-zigbuild zigbuild)
    target_spec=$target.$glibc
  fi
  if has_rustup_target "$target"; then
    echo "build_cross: $target_spec with the installed rustup target"
    "${cargo[@]}" -j 2 --release --locked -p "$package" --lib --target "$target_spec" "$@"
  else
    [ -x /usr/bin/rustc ] && [ -d /usr/lib/rustlib/src/rust/library ] || {
      echo "build_cross: no rustup target $target and no Debian rustc-web with rust-web-src" >&2
      exit 1
    }
    echo "build_cross: $target with $(/usr/bin/rustc --version) and -Zbuild-std"
    # With /usr/bin first, "cargo" (also the one cargo-zigbuild runs) is Debian's.
    PATH="/usr/bin:$PATH" RUSTC=/usr/bin/rustc RUSTDOC=/usr/bin/rustdoc RUSTC_BOOTSTRAP=1 \
      "${cargo[@]}" -j 2 --release --locked -p "$package" --lib --target "$target_spec" \
      -Zbuild-std=std,panic_unwind "$@"
  fi
  echo "build_cross: $package $target $* built in $((SECONDS - started)) s"
}

# The library cargo wrote for PACKAGE on the platform of the current row.
built() { echo "$CARGO_TARGET_DIR/$target/release/${prefix#-}$1.$extension"; }

for row in "${targets[@]}"; do
  read -r platform target prefix extension <<<"$row"
  [[ " ${wanted[*]} " == *" $platform "* ]] || continue
  mkdir -p "dist/binaries/$platform"
  for model in "${models[@]}"; do
    read -r package identifier <<<"$model"
    build "$package" "$target"
    cp "$(built "$package")" "dist/binaries/$platform/$identifier.$extension"
  done
done

# The conveyor's panic probe where unwinding differs from the host
# library's: on Windows, and on Linux with zig's static unwinder instead of
# libgcc_s.
for row in "${targets[@]}"; do
  read -r platform target prefix extension <<<"$row"
  [[ " ${wanted[*]} " == *" $platform "* ]] || continue
  build shell_conveyor "$target" --features panic-probe
  mkdir -p "target/cross/panic-probe/$platform"
  cp "$(built shell_conveyor)" "target/cross/panic-probe/$platform/ShellConveyor.$extension"
done
