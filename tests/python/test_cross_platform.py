"""The Windows x86-64 and Linux aarch64 binaries, run here under wine and
qemu-user by the same small C host (tests/cross/fmu_host.c) as the Linux
x86-64 binary: full lifecycle for the full, dirty load case and both models,
outputs against the Linux binary's, serialized states carried between the
platforms, the panic boundary in the DLL, the import tables, and the FMI
cross-check tree. SHELL_CONVEYOR_HOST_ONLY=1 (a Linux-only build) skips them;
otherwise a missing binary or tool is a failure.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[2]
DIST = ROOT / "dist"
OUT = ROOT / "out" / "cross"
HOST_SOURCE = ROOT / "tests" / "cross" / "fmu_host.c"
PRNG_SOURCE = ROOT / "tests" / "cross" / "process_prng.c"
BINARIES = {
    "x86_64-linux": DIST / "binaries" / "x86_64-linux" / "ShellConveyor.so",
    "x86_64-windows": DIST / "binaries" / "x86_64-windows" / "ShellConveyor.dll",
    "aarch64-linux": DIST / "binaries" / "aarch64-linux" / "ShellConveyor.so",
}
PANIC_PROBE = ROOT / "target" / "cross" / "panic-probe" / "x86_64-windows" / "ShellConveyor.dll"
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")
RELATIVE = 1e-12

# Import tables: what every Windows has, and glibc with libgcc_s on Linux.
WINDOWS_SYSTEM_DLLS = {
    "kernel32.dll", "ntdll.dll", "msvcrt.dll", "userenv.dll", "ws2_32.dll", "advapi32.dll",
    "bcryptprimitives.dll", "api-ms-win-core-synch-l1-2-0.dll",
}
LINUX_LIBRARIES = {
    "libc.so.6", "libm.so.6", "libgcc_s.so.1", "libpthread.so.0", "libdl.so.2", "ld-linux-x86-64.so.2",
    "ld-linux-aarch64.so.1",
}

pytestmark = pytest.mark.skipif(
    os.environ.get("SHELL_CONVEYOR_HOST_ONLY") == "1", reason="Linux-only build (SHELL_CONVEYOR_HOST_ONLY=1)"
)


@pytest.fixture(scope="module", autouse=True)
def fresh_figures():
    """out/cross/differences.txt collects this run's figures."""
    (OUT / "differences.txt").unlink(missing_ok=True)


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} not found: run scripts/setup.sh", pytrace=False)
    return path


def wine_loader() -> str:
    """Debian's wine64 installs its loader outside PATH."""
    for candidate in ("/usr/lib/wine/wine64", shutil.which("wine64"), shutil.which("wine")):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    pytest.fail("wine64 not found: run scripts/setup.sh", pytrace=False)


def wine_path(path: Path) -> str:
    return "Z:" + str(path.resolve()).replace("/", "\\")


@pytest.fixture(scope="module")
def description():
    return read_model_description(str(ROOT / "modelDescription" / "modelDescription.xml"))


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, list[str]]:
    """The C host built for each platform; the command prefix that runs it."""
    for path in [*BINARIES.values(), PANIC_PROBE]:
        if not path.is_file():
            pytest.fail(f"{path} missing: build with `bash scripts/build_fmu.sh`", pytrace=False)
    build = tmp_path_factory.mktemp("hosts")
    flags = ["-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off"]
    subprocess.run([tool("gcc"), *flags, "-o", build / "host", HOST_SOURCE, "-ldl"], check=True)
    subprocess.run([tool("aarch64-linux-gnu-gcc"), *flags, "-o", build / "host-aarch64", HOST_SOURCE, "-ldl"],
                   check=True)
    mingw = tool("x86_64-w64-mingw32-gcc")
    subprocess.run([mingw, *flags, "-static", "-o", build / "host.exe", HOST_SOURCE], check=True)
    # Wine 8 has no bcryptprimitives.dll; Windows 10 and 11 have it. The
    # stub next to the host forwards ProcessPrng to RtlGenRandom.
    subprocess.run([mingw, "-O2", "-Wall", "-shared", "-static", "-o", build / "bcryptprimitives.dll",
                    PRNG_SOURCE, "-ladvapi32"], check=True)
    return {
        "x86_64-linux": [str(build / "host")],
        "x86_64-windows": [wine_loader(), str(build / "host.exe")],
        "aarch64-linux": [tool("qemu-aarch64"), "-L", str(AARCH64_SYSROOT), str(build / "host-aarch64")],
    }


def run_host(hosts, description, platform: str, library: Path, args: list[str]) -> subprocess.CompletedProcess:
    windows = platform.endswith("windows")
    env = dict(os.environ, SHELL_CONVEYOR_GUID=description.guid)
    if windows:
        cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "shell-conveyor"
        env.update(WINEPREFIX=str(cache / "wine"), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
        library_arg = wine_path(library)
        args = [wine_path(Path(a)) if a.startswith("/") else a for a in args]
    else:
        library_arg = str(library)
    return subprocess.run([*hosts[platform], library_arg, *args], env=env, capture_output=True, text=True,
                          timeout=600)


def real_outputs(description):
    return [v for v in description.modelVariables if v.causality == "output" and v.type == "Real"]


def lifecycle(hosts, description, platform: str, dof: int, state_in: Path | None = None) -> Path:
    """Runs the C host on `platform`; returns its output folder."""
    vr = {v.name: v.valueReference for v in description.modelVariables}
    out = OUT / platform / f"dof{dof}"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    outputs = ",".join(str(v.valueReference) for v in real_outputs(description))
    args = [str(out), str(dof), str(vr["dof"]), str(vr["m_conveyor"]), str(vr["F_N"]), str(vr["f"]), outputs]
    if state_in is not None:
        args.append(str(state_in))
    done = run_host(hosts, description, platform, BINARIES[platform], args)
    assert done.returncode == 0, f"{platform} dof {dof}: {done.stderr[-3000:]}"
    return out


def read_rows(path: Path) -> np.ndarray:
    rows = [[int(x, 16) for x in line.split()] for line in path.read_text().splitlines()]
    return np.array(rows, dtype=np.uint64).view(np.float64)


def largest_relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| relative to each output's largest magnitude over the run."""
    assert a.shape == b.shape
    scale = np.maximum(np.abs(a).max(axis=0), np.abs(b).max(axis=0))
    scale[scale == 0] = 1.0
    return float((np.abs(a - b) / scale).max())


@pytest.fixture(scope="module")
def runs(hosts, description):
    """{(platform, dof): output folder}; the other platforms continue from
    the Linux x86-64 state at t = 2 s."""
    result = {}
    for dof in (1, 2):
        reference = lifecycle(hosts, description, "x86_64-linux", dof)
        result["x86_64-linux", dof] = reference
        for platform in ("x86_64-windows", "aarch64-linux"):
            result[platform, dof] = lifecycle(hosts, description, platform, dof, reference / "state.bin")
    return result


def record(line: str) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / "differences.txt", "a") as f:
        f.write(line + "\n")
    print(line, file=sys.stderr)


@pytest.mark.parametrize("platform", ["x86_64-windows", "aarch64-linux"])
@pytest.mark.parametrize("dof", [1, 2])
def test_outputs_agree_with_the_linux_binary(runs, description, platform, dof):
    linux = read_rows(runs["x86_64-linux", dof] / "trajectory.txt")
    other = read_rows(runs[platform, dof] / "trajectory.txt")
    assert linux.shape == (4000, other.shape[1]) and np.isfinite(linux).all()
    # The run did something: the conveyor moved by one bed pitch.
    x_conv = [v.name for v in real_outputs(description)].index("x_conv")
    assert abs(linux[-1, x_conv] - 2 * 0.09 * 2 * np.pi / 6) < 1e-9
    difference = largest_relative_difference(linux, other)
    record(f"{platform} dof{dof} trajectory: largest relative difference {difference:.3e}")
    assert difference <= RELATIVE


@pytest.mark.parametrize("platform", ["x86_64-windows", "aarch64-linux"])
@pytest.mark.parametrize("dof", [1, 2])
def test_a_linux_state_continues_identically_on_the_other_platform(runs, platform, dof):
    linux = read_rows(runs["x86_64-linux", dof] / "trajectory.txt")[2000:]
    continued = read_rows(runs[platform, dof] / "continued.txt")
    own = read_rows(runs[platform, dof] / "trajectory.txt")[2000:]
    difference = largest_relative_difference(linux, continued)
    record(f"{platform} dof{dof} continued from the x86_64-linux state: {difference:.3e}")
    assert difference <= RELATIVE
    # Continuing from a foreign state equals continuing from its own to the
    # same bound: the state format carries everything, nothing platform-bound.
    assert largest_relative_difference(own, continued) <= RELATIVE


def test_a_panic_inside_an_export_is_contained_in_the_windows_dll(hosts, description):
    done = run_host(hosts, description, "x86_64-windows", PANIC_PROBE, ["panic"])
    assert done.returncode == 0, done.stderr[-3000:]
    assert "panic contained" in done.stdout
    logged = [line for line in done.stderr.splitlines() if line.startswith("[panic 4 ")]  # fmi2Fatal
    assert any("deliberate panic of the test build" in line for line in logged), "logged through the callback"


def test_the_shipped_dll_has_no_test_export(hosts, description):
    done = run_host(hosts, description, "x86_64-windows", BINARIES["x86_64-windows"], ["panic"])
    assert done.returncode != 0 and "shellConveyorTestPanic is not exported" in done.stderr


def dll_imports(path: Path) -> set[str]:
    dump = subprocess.run([tool("x86_64-w64-mingw32-objdump"), "-p", path], capture_output=True, text=True,
                          check=True).stdout
    return {line.split("DLL Name:")[1].strip().lower() for line in dump.splitlines() if "DLL Name:" in line}


def elf_needed(path: Path) -> set[str]:
    dump = subprocess.run([tool("readelf"), "-d", path], capture_output=True, text=True, check=True).stdout
    return {line.split("[")[1].split("]")[0] for line in dump.splitlines() if "(NEEDED)" in line}


def test_the_dll_imports_only_windows_system_dlls():
    imports = dll_imports(BINARIES["x86_64-windows"])
    record(f"x86_64-windows: {BINARIES['x86_64-windows'].stat().st_size} bytes, imports {' '.join(sorted(imports))}")
    assert "kernel32.dll" in imports
    assert imports <= WINDOWS_SYSTEM_DLLS, f"not a Windows system DLL: {imports - WINDOWS_SYSTEM_DLLS}"


@pytest.mark.parametrize("platform", ["x86_64-linux", "aarch64-linux"])
def test_the_shared_objects_need_only_glibc_and_libgcc_s(platform):
    needed = elf_needed(BINARIES[platform])
    record(f"{platform}: {BINARIES[platform].stat().st_size} bytes, needs {' '.join(sorted(needed))}")
    assert "libc.so.6" in needed
    assert needed <= LINUX_LIBRARIES, f"beyond glibc and libgcc_s: {needed - LINUX_LIBRARIES}"


def test_the_fmu_carries_the_fmi2_platform_folders():
    with zipfile.ZipFile(DIST / "ShellConveyor.fmu") as fmu:
        names = set(fmu.namelist())
        binaries = {n for n in names if n.startswith("binaries/")}
        assert binaries == {"binaries/linux64/ShellConveyor.so", "binaries/win64/ShellConveyor.dll"}
        # The very binaries tested above.
        for name, platform in [("binaries/linux64/ShellConveyor.so", "x86_64-linux"),
                               ("binaries/win64/ShellConveyor.dll", "x86_64-windows")]:
            assert fmu.read(name) == BINARIES[platform].read_bytes()


def test_the_fmi3_fmu_carries_all_three_platforms():
    with zipfile.ZipFile(DIST / "ShellConveyor-fmi3.fmu") as fmu:
        binaries = {n for n in fmu.namelist() if n.startswith("binaries/")}
        expected = {f"binaries/{platform}/{path.name}": path for platform, path in BINARIES.items()}
        assert binaries == set(expected)
        for name, path in expected.items():
            assert fmu.read(name) == path.read_bytes(), name


def test_the_cross_check_tree_passes_fmpys_validation():
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    out = ROOT / "out" / "cross-check"
    written = subprocess.run(
        [sys.executable, ROOT / "scripts" / "cross_check.py", "--out", out],
        check=True, capture_output=True, text=True,
    )
    # Every input is in _in.csv, so no importer (fmpy included) falls back on a default of its own.
    assert "missing input" not in written.stdout + written.stderr
    fmu_count, _, problems = validate_repo(str(out))
    assert problems == []
    assert fmu_count == 2
    for platform in ("linux64", "win64"):
        folder = out / "fmus" / "2.0" / "cs" / platform / "ShellConveyor"
        (model_dir,) = [p / "ShellConveyor" for p in folder.iterdir()]
        inputs = np.genfromtxt(model_dir / "ShellConveyor_in.csv", delimiter=",", names=True)
        declared = {v.name for v in read_model_description(ROOT / "dist" / "ShellConveyor.fmu").modelVariables
                    if v.causality == "input"}
        assert set(inputs.dtype.names) == declared | {"time"}
        reference = np.genfromtxt(model_dir / "ShellConveyor_ref.csv", delimiter=",", names=True)
        # The scenario did what the ReadMe says: one pass, then the valve shut.
        assert reference["passes"][-1] >= 1 and reference["valve_opening"][-1] == 0
