"""Release files: one version everywhere, the licence and its notices in each
FMU for every crate linked into its binaries and for no other, and
scripts/release.sh's SHA256SUMS against the files it names (hashed here with
hashlib).
"""

import hashlib
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from test_fmi3 import fmu3_path  # noqa: F401  (fixture)

ROOT = Path(__file__).resolve().parents[2]
LICENSES = ROOT / "modelDescription" / "documentation" / "licenses"
CONTROLLER_LICENSES = ROOT / "crates" / "valve-controller" / "modelDescription" / "documentation" / "licenses"
CONTROLLER_FMU = ROOT / "dist" / "ValveController.fmu"
# package: its licences folder, and crates it links for certain
MODELS = {
    "shell_conveyor": (LICENSES, {"nalgebra-0.35.0", "libm-0.2.16", "fmi-sys-0.6.0", "fmu-shell-0.1.0"}),
    "valve_controller": (CONTROLLER_LICENSES, {"fmi-sys-0.6.0", "fmu-shell-0.1.0"}),
}


def crate_version(manifest: Path = ROOT / "Cargo.toml") -> str:
    return re.search(r'^version = "([^"]+)"$', manifest.read_text(), re.M).group(1)


CONTROLLER_VERSION = crate_version(ROOT / "crates" / "valve-controller" / "Cargo.toml")


def test_one_version_in_cargo_both_descriptions_and_the_changelog(fmu_path, fmu3_path):  # noqa: F811
    version = crate_version()
    for path in (fmu_path, fmu3_path):
        md = read_model_description(str(path))
        assert md.version == version, path.name
        assert md.author == "The ShellConveyor FMU authors", path.name
        assert "The ShellConveyor FMU authors" in md.copyright and md.license.startswith("MIT"), path.name
    # Above the newest version the changes not yet released may stand under "## Unreleased".
    first = re.search(r"^## (?!Unreleased$)(\S+)", (ROOT / "CHANGELOG.md").read_text(), re.M).group(1)
    assert first == version, "the changelog's newest entry is not this version"


def linked_crates(package: str) -> set:
    """name-version of every crate in the library's normal dependency tree on
    any platform, leaving out proc-macros and what only they use."""
    tree = subprocess.run(["cargo", "tree", "--locked", "-p", package, "-e", "normal", "--target", "all",
                           "--prefix", "depth", "-f", "{p}"], cwd=ROOT, check=True, capture_output=True,
                          text=True).stdout
    crates, macro_depth = set(), None
    for line in tree.splitlines()[1:]:
        depth, name, version = re.match(r"(\d+)(\S+) v(\S+)", line).groups()
        depth = int(depth)
        if macro_depth is not None and depth > macro_depth:
            continue
        macro_depth = depth if "(proc-macro)" in line else None
        if macro_depth is None:
            crates.add(f"{name}-{version}")
    return crates


@pytest.mark.parametrize("package", MODELS)
def test_every_linked_crate_has_its_notice_and_no_other_crate_one(package):
    licenses, certain = MODELS[package]
    crates = linked_crates(package)
    assert certain <= crates
    index = (licenses / "README.txt").read_text()
    for crate in sorted(crates):
        folder = licenses / crate
        files = [f for f in folder.glob("*") if f.stat().st_size > 200] if folder.is_dir() else []
        assert files, f"{crate}: no licence notice in {folder.relative_to(ROOT)} (run scripts/licenses.py)"
        assert f"{crate}/" in index, f"{crate}: not in licenses/README.txt"
    # Only what this model's binaries link: the runtimes' notices and the crates'.
    folders = {f.name for f in licenses.iterdir() if f.is_dir()}
    runtimes = {f for f in folders if f.startswith("rust-std-") or f == "mingw-w64-runtime"}
    assert folders - runtimes == crates
    assert (licenses / "LICENSE.txt").read_text() == (ROOT / "LICENSE").read_text()
    std = list(licenses.glob("rust-std-*/COPYRIGHT-library.html"))
    assert std and "Rust Standard Library" in std[0].read_text()
    bsd = (licenses / "fmi-sys-0.6.0" / "FMI2-headers-BSD-2-Clause.txt").read_text()
    assert "Modelica Association" in bsd and "Redistributions in binary form" in bsd


def test_each_fmu_carries_its_own_licenses_folder(fmu_path, fmu3_path):  # noqa: F811
    for licenses, paths in [(LICENSES, (fmu_path, fmu3_path)), (CONTROLLER_LICENSES, (CONTROLLER_FMU,))]:
        wanted = {"documentation/licenses/" + str(f.relative_to(licenses)) for f in licenses.rglob("*") if f.is_file()}
        for path in paths:
            with zipfile.ZipFile(path) as z:
                packed = {n for n in z.namelist() if n.startswith("documentation/licenses/")}
            assert packed == wanted, (path.name, sorted(packed ^ wanted)[:5])


def fake_fmu(path: Path, version: str, binaries: list) -> None:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", f'<fmiModelDescription fmiVersion="2.0" version="{version}"/>')
        z.writestr("documentation/licenses/LICENSE.txt", "MIT")
        for b in binaries:
            z.writestr(f"binaries/{b}", b"\0" * 64)


def release(tmp_path: Path, version: str, controller_version: str | None = None,
            controller_binaries=("linux64/ValveController.so", "win64/ValveController.dll"),
            systems=("ShellConveyor", "LoadingCycle")):
    dist = tmp_path / "dist"
    dist.mkdir(parents=True)
    fake_fmu(dist / "ShellConveyor.fmu", version, ["linux64/ShellConveyor.so", "win64/ShellConveyor.dll"])
    fake_fmu(dist / "ShellConveyor-fmi3.fmu", version, ["x86_64-linux/ShellConveyor.so",
             "x86_64-windows/ShellConveyor.dll", "aarch64-linux/ShellConveyor.so"])
    fake_fmu(dist / "ValveController.fmu", controller_version or CONTROLLER_VERSION, list(controller_binaries))
    for system in systems:
        (dist / f"{system}.ssp").write_bytes(f"{system} archive".encode())
    out = tmp_path / "release"
    run = subprocess.run(["bash", str(ROOT / "scripts" / "release.sh"), "--no-build", "--dist", str(dist),
                          "--out", str(out)], capture_output=True, text=True)
    return run, out


def test_release_names_files_by_version_and_sums_match(tmp_path):
    if shutil.which("sha256sum") is None:
        pytest.skip("no sha256sum")
    version = crate_version()
    run, out = release(tmp_path, version)
    assert run.returncode == 0, run.stderr
    expected = {f"ShellConveyor-{version}.fmu", f"ShellConveyor-fmi3-{version}.fmu", f"ShellConveyor-{version}.ssp",
                f"LoadingCycle-{version}.ssp", f"ValveController-{CONTROLLER_VERSION}.fmu"}
    assert {f.name for f in out.iterdir()} == expected | {"SHA256SUMS"}
    lines = (out / "SHA256SUMS").read_text().splitlines()
    listed = {}
    for line in lines:
        digest, name = re.fullmatch(r"([0-9a-f]{64})  (\S+)", line).groups()
        listed[name] = digest
    assert set(listed) == expected
    for name, digest in listed.items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name


def test_release_refuses_an_fmu_of_another_version(tmp_path):
    run, out = release(tmp_path, "0.0.1")
    assert run.returncode != 0 and "0.0.1" in run.stderr and not out.exists()


def test_release_refuses_a_controller_of_another_version_or_without_windows(tmp_path):
    run, out = release(tmp_path / "version", crate_version(), controller_version="0.0.1")
    assert run.returncode != 0 and "ValveController.fmu" in run.stderr and "0.0.1" in run.stderr
    assert not out.exists()
    run, out = release(tmp_path / "platform", crate_version(), controller_binaries=["linux64/ValveController.so"])
    assert run.returncode != 0 and "no binaries/win64/ValveController.dll" in run.stderr and not out.exists()


def test_release_refuses_a_missing_system(tmp_path):
    run, out = release(tmp_path, crate_version(), systems=("ShellConveyor",))
    assert run.returncode != 0 and "LoadingCycle.ssp" in run.stderr and not out.exists()
