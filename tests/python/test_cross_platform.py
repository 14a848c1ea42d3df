"""The Windows x86-64 and Linux aarch64 binaries of both FMUs, run here under
wine and qemu-user by the same small C host (tests/cross/fmu_host.c) as the
Linux x86-64 binaries: full lifecycle for the full, dirty load case and both
models, the conveyor alone and in the loading cycle with the valve
controller (both binaries of one platform in one process), outputs against
the Linux binaries', serialized states carried between the platforms, the
panic boundary in the DLL, the import tables, and the FMI cross-check tree.
SHELL_CONVEYOR_HOST_ONLY=1 (a Linux-only build) skips them; otherwise a
missing binary or tool is a failure.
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
PLATFORMS = ("x86_64-linux", "x86_64-windows", "aarch64-linux")
MODELS = ("ShellConveyor", "ValveController")


def binary(model: str, platform: str) -> Path:
    return DIST / "binaries" / platform / (model + (".dll" if platform.endswith("windows") else ".so"))


BINARIES = {platform: binary("ShellConveyor", platform) for platform in PLATFORMS}
CONTROLLER_DESCRIPTION = ROOT / "crates" / "valve-controller" / "modelDescription" / "modelDescription.xml"
# What runs in the host: the conveyor alone, or coupled with the controller.
SYSTEMS = ("conveyor", "loading-cycle")
PITCH = 2 * 0.09 * 2 * np.pi / 6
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
def controller_description():
    return read_model_description(str(CONTROLLER_DESCRIPTION))


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, list[str]]:
    """The C host built for each platform; the command prefix that runs it."""
    for path in [*(binary(m, p) for m in MODELS for p in PLATFORMS), PANIC_PROBE]:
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


def run_host(hosts, description, platform: str, library: Path, args: list[str],
             controller_description=None) -> subprocess.CompletedProcess:
    windows = platform.endswith("windows")
    env = dict(os.environ, SHELL_CONVEYOR_GUID=description.guid)
    if controller_description is not None:
        env["VALVE_CONTROLLER_GUID"] = controller_description.guid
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


def controller_integer_outputs(controller_description):
    return [v for v in controller_description.modelVariables if v.causality == "output" and v.type == "Integer"]


def columns(description, controller_description, system: str) -> list[str]:
    """The names of a row of the host's outputs."""
    names = [v.name for v in real_outputs(description)]
    if system == "loading-cycle":
        names += ["controller.valve_command"] + [
            "controller." + v.name for v in controller_integer_outputs(controller_description)]
    return names


def lifecycle(hosts, description, controller_description, system: str, platform: str, dof: int,
              state_dir: Path | None = None) -> Path:
    """Runs the C host on `platform`; returns its output folder."""
    vr = {v.name: v.valueReference for v in description.modelVariables}
    out = OUT / system / platform / f"dof{dof}"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    outputs = ",".join(str(v.valueReference) for v in real_outputs(description))
    args = [str(out), str(dof), str(vr["dof"]), str(vr["m_conveyor"]), str(vr["F_N"]), str(vr["f"]), outputs]
    if system == "loading-cycle":
        cvr = {v.name: v.valueReference for v in controller_description.modelVariables}
        connected = ("valve_command", "bed", "locked")
        links = [vr[n] for n in connected] + [cvr[n] for n in connected]
        args += ["--controller", str(binary("ValveController", platform)), ",".join(map(str, links)),
                 ",".join(str(v.valueReference) for v in controller_integer_outputs(controller_description))]
    if state_dir is not None:
        args.append(str(state_dir))
    done = run_host(hosts, description, platform, BINARIES[platform], args, controller_description)
    assert done.returncode == 0, f"{system} {platform} dof {dof}: {done.stderr[-3000:]}"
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
def runs(hosts, description, controller_description):
    """{(system, platform, dof): output folder}; the other platforms continue
    from the Linux x86-64 states at t = 2 s."""
    result = {}
    for system in SYSTEMS:
        for dof in (1, 2):
            reference = lifecycle(hosts, description, controller_description, system, "x86_64-linux", dof)
            result[system, "x86_64-linux", dof] = reference
            for platform in ("x86_64-windows", "aarch64-linux"):
                result[system, platform, dof] = lifecycle(hosts, description, controller_description, system,
                                                          platform, dof, reference)
    return result


def record(line: str) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / "differences.txt", "a") as f:
        f.write(line + "\n")
    print(line, file=sys.stderr)


@pytest.mark.parametrize("system", SYSTEMS)
@pytest.mark.parametrize("platform", ["x86_64-windows", "aarch64-linux"])
@pytest.mark.parametrize("dof", [1, 2])
def test_outputs_agree_with_the_linux_binary(runs, description, controller_description, system, platform, dof):
    linux = read_rows(runs[system, "x86_64-linux", dof] / "trajectory.txt")
    other = read_rows(runs[system, platform, dof] / "trajectory.txt")
    names = columns(description, controller_description, system)
    assert linux.shape == (4000, len(names)) and other.shape == linux.shape and np.isfinite(linux).all()
    # The run did something: the conveyor moved by one bed pitch.
    assert abs(linux[-1, names.index("x_conv")] - PITCH) < 1e-9
    if system == "loading-cycle":
        # The controller's default program: it opened the valve, closed it
        # when the cross locked on bed 1, and pauses there (3 passes, 2 s pauses).
        command = linux[:, names.index("controller.valve_command")]
        assert command[0] == 1 and command[-1] == 0
        last = dict(zip(names, linux[-1]))
        assert (last["controller.passes_done"], last["controller.stage"]) == (1, 1)
        # Closed, the motor stops: the conveyor alone still turns it at the end.
        alone = read_rows(runs["conveyor", "x86_64-linux", dof] / "trajectory.txt")
        omega = names.index("omega1")
        assert abs(last["omega1"]) < 0.01 * abs(alone[-1, omega])
    difference = largest_relative_difference(linux, other)
    record(f"{system} {platform} dof{dof} trajectory: largest relative difference {difference:.3e}")
    assert difference <= RELATIVE


@pytest.mark.parametrize("system", SYSTEMS)
@pytest.mark.parametrize("platform", ["x86_64-windows", "aarch64-linux"])
@pytest.mark.parametrize("dof", [1, 2])
def test_a_linux_state_continues_identically_on_the_other_platform(runs, system, platform, dof):
    linux = read_rows(runs[system, "x86_64-linux", dof] / "trajectory.txt")[2000:]
    continued = read_rows(runs[system, platform, dof] / "continued.txt")
    own = read_rows(runs[system, platform, dof] / "trajectory.txt")[2000:]
    difference = largest_relative_difference(linux, continued)
    record(f"{system} {platform} dof{dof} continued from the x86_64-linux states: {difference:.3e}")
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


@pytest.mark.parametrize("model", MODELS)
def test_the_dll_imports_only_windows_system_dlls(model):
    path = binary(model, "x86_64-windows")
    imports = dll_imports(path)
    record(f"{model} x86_64-windows: {path.stat().st_size} bytes, imports {' '.join(sorted(imports))}")
    assert "kernel32.dll" in imports
    assert imports <= WINDOWS_SYSTEM_DLLS, f"not a Windows system DLL: {imports - WINDOWS_SYSTEM_DLLS}"


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("platform", ["x86_64-linux", "aarch64-linux"])
def test_the_shared_objects_need_only_glibc_and_libgcc_s(model, platform):
    path = binary(model, platform)
    needed = elf_needed(path)
    record(f"{model} {platform}: {path.stat().st_size} bytes, needs {' '.join(sorted(needed))}")
    assert "libc.so.6" in needed
    assert needed <= LINUX_LIBRARIES, f"beyond glibc and libgcc_s: {needed - LINUX_LIBRARIES}"


@pytest.mark.parametrize("model", MODELS)
def test_the_fmi2_fmu_carries_the_fmi2_platform_folders(model):
    expected = {f"binaries/linux64/{model}.so": binary(model, "x86_64-linux"),
                f"binaries/win64/{model}.dll": binary(model, "x86_64-windows")}
    with zipfile.ZipFile(DIST / f"{model}.fmu") as fmu:
        binaries = {n for n in fmu.namelist() if n.startswith("binaries/")}
        assert binaries == set(expected)
        # The very binaries tested above.
        for name, path in expected.items():
            assert fmu.read(name) == path.read_bytes(), name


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
