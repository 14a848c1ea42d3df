"""Fixtures for the fmpy tests of the ShellConveyor FMU.

The FMU is taken from $SHELL_CONVEYOR_FMU, else dist/ShellConveyor.fmu. A
missing FMU is a failure, not a skip: these tests exist to check it.
"""

import sys
from ctypes import byref
from pathlib import Path

import pytest
from fmpy.fmi1 import printLogMessage
from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

import conveyor_cases as cc  # noqa: E402

# fmpy's native logging proxy sends every FMI 2.0 message, also those of its
# default callbacks, to the Python logger registered last (a test's own, or
# simulate_fmu's with logger=...), which may print nothing or no longer
# exist. Around each test it points at fmpy's printer again; the proxy keeps
# the function's address, so the ctypes object lives as long as the process.
_PRINT = fmi2CallbackLoggerTYPE(printLogMessage)


def point_fmpy_logging_at(logger) -> None:
    """Points fmpy's proxy at `logger` (fmpy has no call that only does that)."""
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = logger
    callbacks.allocateMemory = defaultCallbacks.allocateMemory
    callbacks.freeMemory = defaultCallbacks.freeMemory
    addLoggerProxy(byref(callbacks))


@pytest.fixture(autouse=True)
def fmpy_prints_log_messages():
    point_fmpy_logging_at(_PRINT)
    yield
    point_fmpy_logging_at(_PRINT)


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    path = cc.find_fmu()
    if not path.is_file():
        pytest.fail(
            f"FMU not found at {path}: build it with `bash scripts/build_fmu.sh` "
            f"or point ${cc.FMU_ENV_VAR} at it",
            pytrace=False,
        )
    return path


@pytest.fixture(scope="session")
def controller_path() -> Path:
    """dist/ValveController.fmu, built beside the conveyor's FMU."""
    path = Path(__file__).resolve().parents[2] / "dist" / "ValveController.fmu"
    if not path.is_file():
        pytest.fail(f"{path} not found: build it with `bash scripts/build_fmu.sh`", pytrace=False)
    return path


@pytest.fixture(scope="session")
def conveyor(fmu_path):
    """The FMU extracted once for the whole session."""
    with cc.ConveyorFMU(fmu_path) as fmu:
        yield fmu


@pytest.fixture(scope="session")
def paper_runs(conveyor):
    """The paper's scenario for all load cases and both models, run once.

    Returns {(dof, case): (result, parameters)}.
    """
    return {
        (dof, case): (conveyor.simulate(case, dof), conveyor.case_parameters(case, dof))
        for dof in cc.DOFS
        for case in cc.CASE_NAMES
    }
