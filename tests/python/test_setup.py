"""scripts/setup.sh detects libclang the way clang-sys (bindgen in fmi-sys)
looks for it: the C library under one of its names, in the linker's cache or
in LIBCLANG_PATH. The C++ interface libclang-cpp does not count."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def would_install(tmp_path: Path, ldconfig_listing: list[str], libclang_dir: list[str] | None = None) -> list[str]:
    """The apt packages setup.sh --dry-run names, with `ldconfig -p` answering
    ldconfig_listing and, when given, LIBCLANG_PATH holding those files."""
    shims = tmp_path / "bin"
    shims.mkdir()
    listing = "".join(f"\t{name} (libc6,x86-64) => /lib/x86_64-linux-gnu/{name}\n" for name in ldconfig_listing)
    ldconfig = shims / "ldconfig"
    ldconfig.write_text(f"#!/bin/sh\ncat <<'END'\n{len(ldconfig_listing)} libs found in cache\n{listing}END\n")
    ldconfig.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if k != "LIBCLANG_PATH"}
    env.update(PATH=f"{shims}:{env['PATH']}", SHELL_CONVEYOR_HOST_ONLY="1")
    if libclang_dir is not None:
        folder = tmp_path / "llvm"
        folder.mkdir()
        for name in libclang_dir:
            (folder / name).write_bytes(b"")
        env["LIBCLANG_PATH"] = str(folder)
    out = subprocess.run(["bash", ROOT / "scripts" / "setup.sh", "--dry-run"], env=env, check=True,
                         capture_output=True, text=True).stdout
    (line,) = [l for l in out.splitlines() if l.startswith("setup: would install:")]
    return line.removeprefix("setup: would install:").split()


def test_libclang_cpp_alone_is_not_libclang(tmp_path):
    assert "libclang-dev" in would_install(tmp_path, ["libclang-cpp.so.14", "libLLVM-14.so.1"])


@pytest.mark.parametrize("name", ["libclang.so", "libclang-14.so", "libclang.so.14", "libclang-14.so.1",
                                  "libclang-14.0.6.so.1"])
def test_each_name_clang_sys_loads_is_found(tmp_path, name):
    assert "libclang-dev" not in would_install(tmp_path, ["libclang-cpp.so.14", name])


def test_libclang_path_is_searched_instead_of_the_cache(tmp_path):
    assert "libclang-dev" in would_install(tmp_path, ["libclang-14.so.1"], libclang_dir=["libclang-cpp.so.14"])
    (tmp_path / "b").mkdir()
    assert "libclang-dev" not in would_install(tmp_path / "b", [], libclang_dir=["libclang.so"])


def test_a_match_early_in_a_long_cache_is_found(tmp_path):
    # grep -q stops reading at the first match; with pipefail the writer's
    # SIGPIPE must not turn that match into a miss.
    filler = [f"libfiller{i}.so.1" for i in range(20000)]
    assert "libclang-dev" not in would_install(tmp_path, ["libclang-14.so.1"] + filler)
