#!/usr/bin/env python3
"""Writes each model's documentation/licenses/, which the packager puts into
its FMUs as documentation/licenses/ (FMI 2.0 and 3.0 recommend it):
modelDescription/documentation/licenses/ for the ShellConveyor FMUs (package
shell_conveyor), crates/valve-controller/modelDescription/documentation/licenses/
for the ValveController FMU (package valve_controller). Each holds

- LICENSE.txt: the project's licence;
- <crate>-<version>/: the licence and notice files of every crate linked
  into that model's binaries (normal dependencies on any platform; no
  proc-macros or build-only crates), as the crate ships them, or the texts
  of its licence expression where it ships none; fmi-sys also with the BSD
  notice of the FMI headers its bindings come from;
- rust-std-<version>/: the Rust standard library's copyright notices, as the
  toolchain ships them, and its MIT and Apache-2.0 texts;
- mingw-w64-runtime/: the notice of the MinGW-w64 runtime that the Windows
  binary links statically (when the cross compiler is installed);
- README.txt: the index.

Run it after a dependency changes: tests/python/test_release.py fails while
a linked crate has no notice, or a crate not linked has one.

Usage: python3 scripts/licenses.py
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# package: (the FMU's name, the model folder the packager reads)
MODELS = {
    "shell_conveyor": ("ShellConveyor", ROOT / "modelDescription"),
    "valve_controller": ("ValveController", ROOT / "crates" / "valve-controller" / "modelDescription"),
}
NOTICE = re.compile(r"^(licen[cs]e|copying|notice|copyright)", re.IGNORECASE)
MINGW_COPYRIGHT = Path("/usr/share/doc/mingw-w64-common/copyright")


def cargo_metadata() -> dict:
    run = subprocess.run(["cargo", "metadata", "--format-version", "1", "--locked"], cwd=ROOT,
                         check=True, capture_output=True, text=True)
    return json.loads(run.stdout)


def licenses_folder(package: str) -> Path:
    return MODELS[package][1] / "documentation" / "licenses"


def linked_crates(meta: dict, package: str) -> list[dict]:
    """The packages linked into `package`'s library, sorted by name: cargo
    tree resolves its features alone (metadata unifies the workspace's)."""
    tree = subprocess.run(["cargo", "tree", "--locked", "-p", package, "-e", "normal,no-proc-macro",
                           "--target", "all", "--prefix", "none", "-f", "{p}"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout
    wanted = {tuple(line.split()[:2]) for line in tree.splitlines() if line.strip()}
    return sorted((p for p in meta["packages"] if (p["name"], "v" + p["version"]) in wanted
                   and p["name"] != package), key=lambda p: (p["name"], p["version"]))


def toolchain() -> tuple[Path, str]:
    sysroot = Path(subprocess.run(["rustc", "--print", "sysroot"], check=True, capture_output=True,
                                  text=True).stdout.strip())
    version = subprocess.run(["rustc", "--version"], check=True, capture_output=True, text=True).stdout.split()[1]
    return sysroot / "share" / "doc" / "rust", version


def license_texts(expression: str, texts: Path) -> list[Path]:
    names = set(re.findall(r"[A-Za-z0-9.\-]+", expression.replace("/", " OR "))) - {"OR", "AND", "WITH"}
    return [texts / f"{n}.txt" for n in sorted(names) if (texts / f"{n}.txt").is_file()]


def header_notice(path: Path) -> str:
    """The copyright block of an FMI header."""
    text = path.read_text(encoding="utf-8", errors="replace")
    start = text.index("Copyright")
    return text[start:text.index("*/", start)].rstrip() + "\n"


def write_licenses(meta: dict, package: str, docs: Path, rust_version: str) -> None:
    model = MODELS[package][0]
    out = licenses_folder(package)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    shutil.copyfile(ROOT / "LICENSE", out / "LICENSE.txt")
    index = ["Licences of what the binaries of this FMU contain.", "",
             f"LICENSE.txt: the {model} FMU itself (MIT).", "",
             "Linked into the binaries (statically; name, version, licence, folder here):"]
    crates = linked_crates(meta, package)
    for crate in crates:
        folder = out / f"{crate['name']}-{crate['version']}"
        folder.mkdir()
        source = Path(crate["manifest_path"]).parent
        files = sorted(f for f in source.iterdir() if f.is_file() and NOTICE.match(f.name))
        if not files:  # the crate ships no licence file: the texts of its expression
            files = license_texts(crate["license"], docs / "licenses")
            authors = ", ".join(crate.get("authors") or []) or "the crate's authors"
            (folder / "COPYRIGHT.txt").write_text(
                f"{crate['name']} {crate['version']}: Copyright (c) {authors}.\n"
                f"Licensed under {crate['license']}; the licence texts are beside this file.\n")
        for f in files:
            shutil.copyfile(f, folder / f.name)
        for header in ("fmi-standard2/headers/fmi2Functions.h", "fmi-standard3/headers/fmi3Functions.h"):
            if (source / header).is_file():
                name = "FMI" + header[len("fmi-standard")] + "-headers-BSD-2-Clause.txt"
                (folder / name).write_text(header_notice(source / header))
        index.append(f"  {crate['name']} {crate['version']}, {crate['license']}: {folder.name}/")
    std = out / f"rust-std-{rust_version}"
    std.mkdir()
    for f in [docs / "COPYRIGHT-library.html"] + license_texts("MIT OR Apache-2.0", docs / "licenses"):
        shutil.copyfile(f, std / f.name)
    index += [f"  The Rust standard library {rust_version} (core, alloc, std and the crates they use, listed in",
              f"  COPYRIGHT-library.html), Apache-2.0 OR MIT: {std.name}/"]
    if MINGW_COPYRIGHT.is_file():
        mingw = out / "mingw-w64-runtime"
        mingw.mkdir()
        shutil.copyfile(MINGW_COPYRIGHT, mingw / "copyright")
        index.append("  The MinGW-w64 runtime's start-up code (Windows binary only): mingw-w64-runtime/")
    index += ["", "libgcc, linked into the Windows binary, is under the GCC Runtime Library Exception,",
              "which asks for no notice. The Linux binaries link glibc dynamically and zig's unwinder",
              "(LLVM's libunwind, Apache-2.0 WITH LLVM-exception, which asks for no notice in binaries)",
              "statically."]
    (out / "README.txt").write_text("\n".join(index) + "\n")
    print(f"wrote {out.relative_to(ROOT)}/ ({len(crates)} crates)")


def main() -> int:
    meta = cargo_metadata()
    docs, rust_version = toolchain()
    for package in MODELS:
        write_licenses(meta, package, docs, rust_version)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
