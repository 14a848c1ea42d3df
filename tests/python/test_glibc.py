"""The Linux binaries load on glibc 2.17 hosts (RHEL 7 and later, the
manylinux2014 baseline): no symbol version they need is newer, read from
their version-needs tables (readelf, which reads any architecture's ELF),
in dist/binaries and inside both FMUs. The FMU's x86-64 binary, linked
against glibc 2.17 by zig, gives results bit-identical to the tests' host
library from the same sources, linked by the system's gcc."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu

ROOT = Path(__file__).resolve().parents[2]
DIST = ROOT / "dist"
HOST_LIBRARY = ROOT / "target" / "release" / "libshell_conveyor.so"
BASELINE = (2, 17)
HOST_ONLY = os.environ.get("SHELL_CONVEYOR_HOST_ONLY") == "1"


def needed_versions(binary: Path) -> set[str]:
    """The versions the binary needs of the libraries it links (.gnu.version_r)."""
    readelf = shutil.which("readelf")
    assert readelf, "readelf (binutils) is needed"
    table = subprocess.run([readelf, "-V", "-W", str(binary)], check=True, capture_output=True, text=True).stdout
    versions = set(re.findall(r"Name: (GLIBC_[0-9.]+)", table))
    assert versions, f"{binary}: no GLIBC versions found: {table}"
    return versions


def newer_than_baseline(versions: set[str]) -> set[str]:
    return {v for v in versions if tuple(int(n) for n in v.split("_")[1].split(".")) > BASELINE}


def linux_binaries(tmp_path: Path) -> dict[str, Path]:
    binaries = {"dist x86_64-linux": DIST / "binaries" / "x86_64-linux" / "ShellConveyor.so"}
    if not HOST_ONLY:
        binaries["dist aarch64-linux"] = DIST / "binaries" / "aarch64-linux" / "ShellConveyor.so"
    for fmu, folders in [("ShellConveyor.fmu", ["linux64"]),
                         ("ShellConveyor-fmi3.fmu", ["x86_64-linux"] + ([] if HOST_ONLY else ["aarch64-linux"]))]:
        with zipfile.ZipFile(DIST / fmu) as archive:
            for folder in folders:
                target = tmp_path / fmu / folder / "ShellConveyor.so"
                target.parent.mkdir(parents=True)
                target.write_bytes(archive.read(f"binaries/{folder}/ShellConveyor.so"))
                binaries[f"{fmu} {folder}"] = target
    return binaries


def test_no_linux_binary_needs_a_glibc_newer_than_2_17(tmp_path):
    for label, binary in linux_binaries(tmp_path).items():
        assert binary.is_file(), f"{label}: {binary} missing; build with scripts/build_fmu.sh"
        assert newer_than_baseline(needed_versions(binary)) == set(), label


def test_the_check_sees_what_the_build_machine_links():
    """The host library links this machine's glibc (2.34 or later for
    Rust's std): the check would catch an FMU binary built like it."""
    assert newer_than_baseline(needed_versions(HOST_LIBRARY)), "the tests' library needs no newer glibc?"


@pytest.mark.parametrize("dof", [1, 2])
def test_the_fmu_binary_gives_the_host_library_s_results_bit_for_bit(tmp_path, dof):
    fmu = DIST / "ShellConveyor.fmu"
    packed = extract(str(fmu), unzipdir=str(tmp_path / "packed"))
    host = extract(str(fmu), unzipdir=str(tmp_path / "host"))
    shutil.copyfile(HOST_LIBRARY, Path(host) / "binaries" / "linux64" / "ShellConveyor.so")
    assert (Path(packed) / "binaries" / "linux64" / "ShellConveyor.so").read_bytes() != HOST_LIBRARY.read_bytes()
    runs = [
        simulate_fmu(directory, stop_time=4.0, output_interval=1e-3, fmi_type=kind,
                     start_values={"dof": dof, "m_conveyor": 591.0, "F_N": 5886.0, "f": 4250 / 5886})
        for kind in ("CoSimulation", "ModelExchange")
        for directory in (packed, host)
    ]
    for zig, gcc in (runs[0:2], runs[2:4]):
        for name in zig.dtype.names:
            assert np.array_equal(zig[name], gcc[name]), name


@pytest.mark.parametrize("platform", ["x86_64-linux"] + ([] if HOST_ONLY else ["aarch64-linux"]))
def test_a_panic_is_contained_with_zig_s_unwinder(tmp_path, platform):
    """zig links its own unwinder statically (no libgcc_s): a panic inside an
    export must still end at the panic boundary as fmi2Fatal."""
    probe = ROOT / "target" / "cross" / "panic-probe" / platform / "ShellConveyor.so"
    assert probe.is_file(), f"{probe} missing; build with scripts/build_fmu.sh"
    source = ROOT / "tests" / "cross" / "fmu_host.c"
    if platform == "x86_64-linux":
        compiler, prefix = "gcc", []
    else:
        compiler, prefix = "aarch64-linux-gnu-gcc", [shutil.which("qemu-aarch64"), "-L", "/usr/aarch64-linux-gnu"]
    host = tmp_path / "host"
    subprocess.run([shutil.which(compiler), "-O2", "-o", host, source, "-ldl"], check=True)
    guid = read_model_description(str(DIST / "ShellConveyor.fmu")).guid
    done = subprocess.run([*prefix, host, probe, "panic"], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, SHELL_CONVEYOR_GUID=guid))
    assert done.returncode == 0, done.stderr
    assert "panic contained" in done.stdout
    assert any(line.startswith("[panic 4 ") and "deliberate panic" in line for line in done.stderr.splitlines())
