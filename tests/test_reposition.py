"""DO_REPOSITION's semantics on the vehicle (``GuidedCommands.reposition``): everything is
checked before the mode changes, so a refused command leaves the vehicle as it was (ArduPilot's
``do_reposition`` checks the location before it switches to GUIDED); NaN keeps a coordinate
and the heading. The link's decoding (degE7, frames) is tests/test_commands.py's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.vehicle.guided_commands import NO_NAVIGATION
from autopilot.vehicle.modes import Mode
from autopilot.vehicle.nav_input import NavSample
from autopilot.vehicle.param_registry import ParamSet
from autopilot.vehicle.vehicle import Vehicle

NAN = math.nan
HERE = np.array([1.0, -2.0, 0.5, 0.0, 0.0, 0.3])


def _vehicle(with_sample: bool = True) -> Vehicle:
    v = Vehicle(ParamSet({"CUR_MODEL": 0}))
    v.health.nav_ok = v.health.escs_ok = True
    if with_sample:
        v.on_nav(NavSample(0.0, HERE.copy(), np.zeros(6)), 0.0)
    return v


def test_before_navigation_it_is_refused_as_not_yet() -> None:
    v = _vehicle(with_sample=False)
    mode = v.mode
    assert v.reposition(NAN, NAN, -1.0, True, NAN) == NO_NAVIGATION
    assert v.mode == mode


@pytest.mark.parametrize("lat, lon, alt, yaw, why", [
    (91.0, 0.0, NAN, NAN, "lat/lon 91/0 out of range"),
    (0.0, -180.5, NAN, NAN, "lat/lon 0/-180.5 out of range"),
    (NAN, NAN, math.inf, NAN, "infinite field"),
    (NAN, NAN, NAN, -math.inf, "infinite field"),
])
def test_a_refused_reposition_leaves_the_mode(lat: float, lon: float, alt: float, yaw: float,
                                              why: str) -> None:
    v = _vehicle()
    mode = v.mode
    assert mode != Mode.GUIDED
    assert v.reposition(lat, lon, alt, False, yaw) == why
    assert v.mode == mode and v.setpoint is None


def test_a_target_beyond_the_mission_distance_is_refused_before_the_mode_changes() -> None:
    v = _vehicle()
    mode = v.mode
    # one degree of latitude north of the origin (25.65 deg): the meridian's radius of
    # curvature there is 6.3477e6 m, so pi / 180 of it is 110.8 km, beyond MIS_MAX_DIST 2 km
    lat = math.degrees(v.origin.lat) + 1.0
    why = v.reposition(lat, math.degrees(v.origin.lon), NAN, False, NAN)
    assert why == "target 1.108e+05 m from the origin (MIS_MAX_DIST 2000 m)"
    assert v.mode == mode and v.setpoint is None
    # and a target above the surface (AMSL 2 m over an origin at the surface)
    assert v.reposition(NAN, NAN, v.origin.alt + 2.0, False, NAN) == \
        "target depth -2 m (the vehicle cannot fly)"
    assert v.mode == mode


def test_nan_keeps_the_position_and_heading_and_the_mode_becomes_guided() -> None:
    v = _vehicle()
    # relative altitude -0.8 m: 0.8 m deep; x, y and the heading are the vehicle's own
    assert v.reposition(NAN, NAN, -0.8, True, NAN) is None
    assert v.mode == Mode.GUIDED
    assert v.setpoint is not None
    np.testing.assert_allclose(v.setpoint.pos, [1.0, -2.0, 0.8, 0.0, 0.0, 0.3])
    # AMSL: origin altitude minus the given altitude, and a heading of 90 degrees
    assert v.reposition(NAN, NAN, v.origin.alt - 1.5, False, 90.0) is None
    np.testing.assert_allclose(v.setpoint.pos, [1.0, -2.0, 1.5, 0.0, 0.0, math.pi / 2])
