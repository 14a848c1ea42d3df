"""The Linux binaries load on glibc 2.17 hosts (RHEL 7 and later, the
manylinux2014 baseline): no symbol version they need is newer, read from
their version-needs tables (readelf, which reads any architecture's ELF),
in dist/binaries and inside the FMUs, the conveyor's and the controller's.
The FMUs' x86-64 binaries, linked against glibc 2.17 by zig, give results
bit-identical to the tests' host libraries from the same sources, linked by
the system's gcc."""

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

from test_valve_controller import coupled

ROOT = Path(__file__).resolve().parents[2]
DIST = ROOT / "dist"
HOST_LIBRARY = ROOT / "target" / "release" / "libshell_conveyor.so"
CONTROLLER_HOST_LIBRARY = ROOT / "target" / "release" / "libvalve_controller.so"
BASELINE = (2, 17)
HOST_ONLY = os.environ.get("SHELL_CONVEYOR_HOST_ONLY") == "1"
# FMU: its models' binaries (modelIdentifier) and the folders it has them in
FMUS = {
    "ShellConveyor.fmu": ("ShellConveyor", ["linux64"]),
    "ShellConveyor-fmi3.fmu": ("ShellConveyor", ["x86_64-linux"] + ([] if HOST_ONLY else ["aarch64-linux"])),
    "ValveController.fmu": ("ValveController", ["linux64"]),
}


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
    binaries = {}
    for model in ("ShellConveyor", "ValveController"):
        for platform in ["x86_64-linux"] + ([] if HOST_ONLY else ["aarch64-linux"]):
            binaries[f"dist {platform} {model}"] = DIST / "binaries" / platform / f"{model}.so"
    for fmu, (model, folders) in FMUS.items():
        with zipfile.ZipFile(DIST / fmu) as archive:
            for folder in folders:
                target = tmp_path / fmu / folder / f"{model}.so"
                target.parent.mkdir(parents=True)
                target.write_bytes(archive.read(f"binaries/{folder}/{model}.so"))
                binaries[f"{fmu} {folder}"] = target
    return binaries


def needed_libraries(binary: Path) -> set[str]:
    """The shared libraries the binary names (DT_NEEDED)."""
    table = subprocess.run([shutil.which("readelf"), "-d", str(binary)], check=True, capture_output=True,
                           text=True).stdout
    return set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^]]+)\]", table))


def test_no_linux_binary_needs_a_glibc_newer_than_2_17_nor_libgcc_s(tmp_path):
    for label, binary in linux_binaries(tmp_path).items():
        assert binary.is_file(), f"{label}: {binary} missing; build with scripts/build_fmu.sh"
        assert newer_than_baseline(needed_versions(binary)) == set(), label
        # zig's unwinder is linked in: nothing to find on the host beyond glibc.
        libraries = needed_libraries(binary)
        assert "libc.so.6" in libraries and not any(n.startswith("libgcc_s") for n in libraries), (label, libraries)


def test_the_check_sees_what_the_build_machine_links():
    """The host library links this machine's glibc (2.34 or later for
    Rust's std) and libgcc_s: the check would catch an FMU binary built like it."""
    assert newer_than_baseline(needed_versions(HOST_LIBRARY)), "the tests' library needs no newer glibc?"
    assert "libgcc_s.so.1" in needed_libraries(HOST_LIBRARY), "gcc's link names libgcc_s"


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


def test_the_controller_binary_gives_the_host_library_s_decisions_bit_for_bit(fmu_path, tmp_path):
    """Coupled with the conveyor, the packed controller and the host library
    close and open the valve at the same steps, and the conveyor follows alike."""
    packed = DIST / "ValveController.fmu"
    host = tmp_path / "ValveController.fmu"
    with zipfile.ZipFile(packed) as source, zipfile.ZipFile(host, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "binaries/linux64/ValveController.so":
                assert data != CONTROLLER_HOST_LIBRARY.read_bytes()
                data = CONTROLLER_HOST_LIBRARY.read_bytes()
            target.writestr(item, data)
    (zig, _), (gcc, _) = (coupled(fmu_path, path, 8.0, {}) for path in (packed, host))
    # The run has the program's decisions in it: closed on bed 1, opened again after the pause.
    valve = [row[4] for row in zig]
    assert 0.0 in valve and valve[-1] == 1.0
    assert np.array_equal(np.array(zig, dtype=float), np.array(gcc, dtype=float))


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
