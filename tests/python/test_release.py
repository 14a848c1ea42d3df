"""Release files: one version everywhere, the licence and its notices in both
FMUs for every crate linked into the binaries, and scripts/release.sh's
SHA256SUMS against the files it names (hashed here with hashlib).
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


def crate_version() -> str:
    return re.search(r'^version = "([^"]+)"$', (ROOT / "Cargo.toml").read_text(), re.M).group(1)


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


def linked_crates() -> set:
    """name-version of every crate in the library's normal dependency tree on
    any platform, leaving out proc-macros and what only they use."""
    tree = subprocess.run(["cargo", "tree", "--locked", "-p", "shell_conveyor", "-e", "normal", "--target", "all",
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


def test_every_linked_crate_has_its_notice():
    crates = linked_crates()
    assert {"nalgebra-0.35.0", "libm-0.2.16", "fmi-sys-0.6.0"} <= crates
    index = (LICENSES / "README.txt").read_text()
    for crate in sorted(crates):
        folder = LICENSES / crate
        files = [f for f in folder.glob("*") if f.stat().st_size > 200] if folder.is_dir() else []
        assert files, f"{crate}: no licence notice in {folder.relative_to(ROOT)} (run scripts/licenses.py)"
        assert f"{crate}/" in index, f"{crate}: not in licenses/README.txt"
    assert (LICENSES / "LICENSE.txt").read_text() == (ROOT / "LICENSE").read_text()
    std = list(LICENSES.glob("rust-std-*/COPYRIGHT-library.html"))
    assert std and "Rust Standard Library" in std[0].read_text()
    bsd = (LICENSES / "fmi-sys-0.6.0" / "FMI2-headers-BSD-2-Clause.txt").read_text()
    assert "Modelica Association" in bsd and "Redistributions in binary form" in bsd


def test_both_fmus_carry_the_licenses_folder(fmu_path, fmu3_path):  # noqa: F811
    wanted = {"documentation/licenses/" + str(f.relative_to(LICENSES)) for f in LICENSES.rglob("*") if f.is_file()}
    for path in (fmu_path, fmu3_path):
        with zipfile.ZipFile(path) as z:
            assert wanted <= set(z.namelist()), sorted(wanted - set(z.namelist()))[:5]


def fake_fmu(path: Path, version: str, binaries: list) -> None:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", f'<fmiModelDescription fmiVersion="2.0" version="{version}"/>')
        z.writestr("documentation/licenses/LICENSE.txt", "MIT")
        for b in binaries:
            z.writestr(f"binaries/{b}", b"\0" * 64)


def release(tmp_path: Path, version: str, systems=("ShellConveyor", "LoadingCycle")):
    dist = tmp_path / "dist"
    dist.mkdir()
    fake_fmu(dist / "ShellConveyor.fmu", version, ["linux64/ShellConveyor.so", "win64/ShellConveyor.dll"])
    fake_fmu(dist / "ShellConveyor-fmi3.fmu", version, ["x86_64-linux/ShellConveyor.so",
             "x86_64-windows/ShellConveyor.dll", "aarch64-linux/ShellConveyor.so"])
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
                f"LoadingCycle-{version}.ssp"}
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


def test_release_refuses_a_missing_system(tmp_path):
    run, out = release(tmp_path, crate_version(), systems=("ShellConveyor",))
    assert run.returncode != 0 and "LoadingCycle.ssp" in run.stderr and not out.exists()
