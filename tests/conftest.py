"""Shared fixtures: default parameters and the derived core objects; real CLI processes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.antsmc import AntsmcGains
from autopilot.core.model import VehicleModel
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet

DATA = Path(__file__).parent / "data"
BIN = Path(sys.executable).parent


@pytest.fixture(scope="session")
def params() -> ParamSet:
    return ParamSet()


@pytest.fixture(scope="session")
def model(params: ParamSet) -> VehicleModel:
    return config.vehicle_model(params)


@pytest.fixture(scope="session")
def geom(params: ParamSet) -> ThrusterGeometry:
    return config.thruster_geometry(params)


@pytest.fixture(scope="session")
def gains(params: ParamSet) -> AntsmcGains:
    return config.antsmc_gains(params)


@pytest.fixture(scope="session")
def vectors() -> dict[str, Any]:
    """Test vectors computed from ERRATA.md (copied from ../shared/paper/vectors.json)."""
    return json.loads((DATA / "vectors.json").read_text())


def run_cli(name: str, *args: str, cwd: Path | None = None, timeout: float = 120
            ) -> subprocess.CompletedProcess[str]:
    """Run an installed console script as a real process."""
    return subprocess.run([str(BIN / name), *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)
