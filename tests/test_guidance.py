"""Mission guidance (pure): the rest-to-rest profile, straight legs, the helix, and the mission
runner's item semantics, in process with the plant."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core import mission as mi
from autopilot.core.guidance import Helix, Limits, Move, Profile
from autopilot.core.mission import MissionError, MissionItem
from autopilot.vehicle.modes import Mode
from autopilot.vehicle.nav_input import NavSample
from autopilot.vehicle.param_registry import ParamSet
from autopilot.vehicle.vehicle import Vehicle
from sitl.plant_runner import PlantRunner
from tests.test_mission_flight import do
from tests.test_mission_protocol import local_wp

LIM = Limits(speed=0.5, accel=0.2, rate=0.5, ang_accel=0.5)


def sampled(f, duration: float, n: int = 4001) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(-0.5, duration + 0.5, n)
    return t, np.array([f(x) for x in t])


@settings(max_examples=60, deadline=None)
@given(length=st.floats(1e-3, 100.0), v=st.floats(0.01, 3.0), a=st.floats(0.01, 5.0))
def test_profile_is_rest_to_rest_within_limits_and_smooth(length: float, v: float,
                                                          a: float) -> None:
    p = Profile(length, v, a)
    t, sva = sampled(p.at, p.duration)
    s, sd, sdd = sva.T
    assert s[0] == 0.0 and s[-1] == length and sd[0] == sd[-1] == 0.0
    assert sd.max() <= v * (1 + 1e-12) and sd.min() >= 0.0
    assert np.abs(sdd).max() <= a * (1 + 1e-9)
    # continuity: between samples dt apart, s moves at most V dt, s' at most A dt, and s''
    # at most J dt with the raised-cosine jerk bound J = pi A^2 / (2 V) (no steps anywhere)
    dt = t[1] - t[0]
    jerk = math.pi * a * a / (2 * min(v, p.v if p.v > 0 else v))
    assert np.abs(np.diff(s)).max() <= v * dt * (1 + 1e-9)
    assert np.abs(np.diff(sd)).max() <= a * dt * (1 + 1e-9)
    assert np.abs(np.diff(sdd)).max() <= jerk * dt * (1 + 1e-6)
    # s' is the derivative of s (central differences, away from the ends)
    mid = slice(1, -1)
    assert np.allclose(np.gradient(s, dt)[mid], sd[mid], atol=a * dt)


def test_profile_durations_by_hand() -> None:
    # V = 0.5, A = 0.2: ramps of Ta = 2 V / A = 5 s covering V Ta / 2 = 1.25 m each
    p = Profile(10.0, 0.5, 0.2)
    assert (p.ta, p.tc, p.duration) == pytest.approx((5.0, 15.0, 25.0))
    # 2 m is too short to reach V: V = sqrt(A L / 2) = 0.4472, Ta = 4.472 s, T = 8.944 s
    p = Profile(2.0, 0.5, 0.2)
    assert p.v == pytest.approx(math.sqrt(0.2)) and p.duration == pytest.approx(4 * math.sqrt(5))


def test_move_is_a_straight_line_with_all_axes_arriving_together() -> None:
    start = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    end = np.array([3.0, 4.0, 1.0, 0.0, 0.0, math.pi / 2])
    mv = Move(start, end, LIM)
    # 5 m at 0.5 m/s (A 0.2): 15 s; 90 deg of yaw at 0.5 rad/s is faster, so 5 m sets the pace
    assert mv.duration == pytest.approx(Profile(5.0, 0.5, 0.2).duration)
    for t in np.linspace(0, mv.duration, 50):
        r = mv.at(t)
        frac = np.linalg.norm(r.eta[:2]) / 5.0
        assert r.eta[0] * 4.0 == pytest.approx(r.eta[1] * 3.0, abs=1e-12)  # on the line
        assert r.eta[5] == pytest.approx(frac * math.pi / 2, abs=1e-12)  # yaw in step
        assert np.linalg.norm(r.eta_dot[:3]) <= 0.5 + 1e-12
    assert np.allclose(mv.at(mv.duration).eta, end)
    # angles go the short way: 350 deg -> 10 deg is +20 deg
    mv = Move(np.zeros(6), np.array([0, 0, 0, 0, 0, math.radians(-10)]), LIM)
    assert mv.delta[5] == pytest.approx(math.radians(-10))


def test_helix_stays_on_its_circle_within_the_acceleration_limit() -> None:
    # the paper's helix as NAV_LOITER_TURNS: centre (0.5, 0), radius 2 m counter-clockwise,
    # 4 turns, 0.5 -> 2.5 m deep, entered from the east (bearing 90 deg)
    h = Helix(0.5, 0.0, -2.0, 4.0, math.pi / 2, 0.5, 2.5, LIM, 0.0, along_track=False)
    assert h.length == pytest.approx(math.hypot(2 * math.pi * 4 * 2, 2.0))
    t, _ = sampled(lambda x: 0.0, h.duration, 3001)
    refs = [h.at(x) for x in t]
    eta = np.array([r.eta for r in refs])
    acc = np.array([r.eta_ddot for r in refs])
    vel = np.array([r.eta_dot for r in refs])
    assert np.allclose(np.hypot(eta[:, 0] - 0.5, eta[:, 1]), 2.0)
    assert eta[0, 2] == 0.5 and eta[-1, 2] == pytest.approx(2.5)
    # cruise speed 0.5 m/s: centripetal v^2 / r = 0.125 <= A = 0.2, so V is not reduced
    assert np.linalg.norm(vel[:, :3], axis=1).max() == pytest.approx(0.5, rel=1e-3)
    # total acceleration: centripetal (<= A) and tangential (<= A) are perpendicular
    assert np.linalg.norm(acc[:, :3], axis=1).max() <= math.sqrt(2) * 0.2
    # counter-clockwise from the east point: moving north first (x grows)
    assert h.at(1.0).eta_dot[0] > 0.0 and abs(h.at(1.0).eta_dot[1]) < h.at(1.0).eta_dot[0]
    # derivatives are consistent with the pose (numerical derivative)
    dt = t[1] - t[0]
    assert np.allclose(np.gradient(eta[:, 0], dt)[1:-1], vel[1:-1, 0], atol=2e-3)
    # a tight circle lowers the speed: r = 0.2 m -> v <= sqrt(A r) = 0.2 m/s
    small = Helix(0, 0, 0.2, 1.0, 0.0, 1.0, 1.0, LIM, 0.0, False)
    assert small.profile.v == pytest.approx(0.2)


def fly(items: list[MissionItem], params: ParamSet | None = None, t_max: float = 300.0,
        on_step: Callable[[Vehicle], None] | None = None
        ) -> tuple[Vehicle, list[tuple[int, float, np.ndarray]], PlantRunner]:
    """Vehicle + plant in process (currents off unless params say), AUTO until the mission
    completes; ``on_step(vehicle)`` after every control step."""
    p = params or ParamSet({"CUR_MODEL": 0})
    v = Vehicle(p)
    v.health.nav_ok = v.health.escs_ok = True
    v.load_mission(items)
    assert v.set_mode(Mode.AUTO) is None and v.arm() is None
    plant = PlantRunner(p)
    reached: list[tuple[int, float, np.ndarray]] = []
    while plant.t < t_max and v.mission.state != 5:
        thrust = v.on_nav(NavSample(plant.t, plant.eta.copy(), plant.nu.copy()), 0.0)
        for seq in v.mission.take_reached():
            reached.append((seq, plant.t, plant.eta[:3].copy()))
        assert thrust is not None
        if on_step is not None:
            on_step(v)
        plant.step(thrust)
    return v, reached, plant


def test_runner_jumps_changes_speed_sets_home_and_lands() -> None:
    items = [local_wp(0, 1.0, 0.0, 1.0), do(1, mi.DO_CHANGE_SPEED, 1.0, 0.25, -1.0),
             local_wp(2, 2.0, 0.0, 1.0), do(3, mi.DO_JUMP, 0.0, 2.0),
             do(4, mi.DO_SET_HOME, 1.0),
             MissionItem(5, mi.FRAME_MISSION, mi.NAV_LAND, 0, 1, 0, 0, 0, 0, 0, 0, 0.0)]
    v, reached, plant = fly(items)
    assert [r[0] for r in reached] == [0, 2, 0, 2, 0, 2, 5]  # the jump taken twice
    assert np.allclose(v.home_ned, reached[5][2], atol=0.01)  # home set at the last item 2
    assert plant.eta[2] < 0.05 and np.all(v.last_thrust == 0)  # surfaced, thrust off
    # DO_CHANGE_SPEED 0.25 m/s: the 1 m legs after it take Profile(1, 0.25, 0.2) = 7.0 s
    # plus the wait for the acceptance radius, against 5.0 s at 0.5 m/s before it
    leg = reached[1][1] - reached[0][1]
    assert Profile(1.0, 0.25, 0.2).duration <= leg < Profile(1.0, 0.25, 0.2).duration + 1.0


def test_runner_item0_home_option_and_loiter_turns_as_helix() -> None:
    p = ParamSet({"CUR_MODEL": 0, "MIS_ITEM0_HOME": 1})
    home = MissionItem(0, mi.FRAME_GLOBAL_INT, mi.NAV_WAYPOINT, 1, 1, 0, 0, 0, 0,
                       256514000, -1002895000, 584.0)  # ArduPilot: home, AMSL, not flown
    helix = MissionItem(2, mi.FRAME_LOCAL_NED, mi.NAV_LOITER_TURNS, 0, 1, 1.0, 0, -1.0, 0,
                        int(1.0e4), 0, 1.5)
    items = [home, local_wp(1, 1.0, 1.0, 0.5), helix]
    v, reached, plant = fly(items, p)
    assert [r[0] for r in reached] == [1, 2]  # item 0 skipped
    # one turn from 0.5 m to 1.5 m deep about (1, 0): ends where it entered, 1 m deeper
    assert np.allclose(plant.eta[:3], [1.0, 1.0, 1.5], atol=0.01)


def test_a_jump_loop_without_nav_items_holds_instead_of_hanging() -> None:
    items = [local_wp(0, 0.0, 0.0, 0.5), do(1, mi.DO_JUMP, 2.0, -1.0),
             do(2, mi.DO_JUMP, 1.0, -1.0)]
    v, reached, plant = fly(items, t_max=60.0)
    assert v.mission.state == 5
    assert any("DO_JUMP loop" in e for e in v.take_events())


@pytest.mark.parametrize(("item", "result", "text"), [
    (MissionItem(0, mi.FRAME_LOCAL_NED, 22, 0, 1, 0, 0, 0, 0, 0, 0, 1), mi.UNSUPPORTED,
     "command 22"),
    (MissionItem(0, 9, mi.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 1), mi.UNSUPPORTED_FRAME,
     "frame 9"),
    (MissionItem(0, mi.FRAME_MISSION, mi.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 1),
     mi.UNSUPPORTED_FRAME, "needs a position frame"),
    (MissionItem(0, mi.FRAME_LOCAL_NED, mi.NAV_WAYPOINT, 0, 1, -1, 0, 0, 0, 0, 0, 1),
     mi.INVALID_PARAM[0], "hold time"),
    (MissionItem(0, mi.FRAME_LOCAL_NED, mi.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, math.nan),
     mi.INVALID_PARAM[6], "depth"),
    (MissionItem(0, mi.FRAME_LOCAL_NED, mi.NAV_LOITER_TURNS, 0, 1, 2, 0, 0, 0, 0, 0, 1),
     mi.INVALID_PARAM[2], "radius"),
    (MissionItem(0, mi.FRAME_GLOBAL_INT, mi.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 950000000, 0, 1),
     mi.INVALID_PARAM[4], "latitude"),
    (MissionItem(0, mi.FRAME_MISSION, mi.DO_CHANGE_SPEED, 0, 1, 0, 0, 0, 0, 0, 0, 0),
     mi.INVALID_PARAM[1], "speed"),
    (MissionItem(0, mi.FRAME_MISSION, mi.CONDITION_YAW, 0, 1, 10, 5, 2, 0, 0, 0, 0),
     mi.INVALID_PARAM[2], "direction"),
    (MissionItem(0, mi.FRAME_MISSION, mi.NAV_DELAY, 0, 1, -1, 0, 0, 0, 0, 0, 0),
     mi.INVALID_PARAM[0], "time of day"),
    (MissionItem(0, mi.FRAME_LOCAL_NED, mi.NAV_WAYPOINT, 0, 1, math.inf, 0, 0, 0, 0, 0, 1),
     mi.INVALID, "infinite"),
    (MissionItem(0, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, 2, 0, 0, 0, 0, 0, 0),
     mi.INVALID_PARAM[0], r"permit 2 is not 0 \(level\) or 1"),
    (MissionItem(0, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, math.nan, 0, 0, 0, 0, 0, 0),
     mi.INVALID_PARAM[0], "permit nan"),
    (MissionItem(0, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, 1, 30, 0, 0, 0, 0, 0),
     mi.INVALID_PARAM[1], "param2 30 is not used"),
    (MissionItem(0, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, 0, 0, 0, 0, 0, 0, 2.5),
     mi.INVALID_PARAM[6], "z 2.5 is not used"),
])
def test_items_the_vehicle_cannot_fly_are_refused_with_the_field(item: MissionItem,
                                                                 result: int, text: str) -> None:
    with pytest.raises(MissionError, match=text) as exc:
        mi.check_item(item)
    assert exc.value.result == result and str(exc.value).startswith("item 0: ")


@pytest.mark.parametrize("item", [
    MissionItem(0, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, 0, 0, 0, 0, 0, 0, 0),
    MissionItem(0, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, 1, math.nan, math.nan, math.nan, 0,
                0, math.nan),  # MAVSDK and QGC write unused params as NaN / null
    MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.TILT_PERMIT, 0, 1, 1, 0, 0, 0, 0, 0, 0),
])
def test_tilt_permit_is_accepted_with_its_unused_fields_empty(item: MissionItem) -> None:
    mi.check_item(item)
    assert item.name == "USER_1 (tilt permit)"


def test_a_leg_flies_under_the_last_tilt_permit_before_it_also_after_a_jump() -> None:
    # a level survey leg (item 1) in a loop whose transit (item 3) may tilt: the jump back to
    # item 1 does not pass the permit 0 at item 0, and the leg is level on both laps
    items = [do(0, mi.TILT_PERMIT, 0.0), local_wp(1, 1.0, 0.0, 1.0), do(2, mi.TILT_PERMIT, 1.0),
             local_wp(3, 0.0, 0.0, 1.0), do(4, mi.DO_JUMP, 1.0, 1.0)]
    flown: list[tuple[int, bool, bool]] = []

    def record(v: Vehicle) -> None:
        flown.append((v.mission.current, v.mission.tilt_allowed, v._tilt_allowed()))

    v, reached, _ = fly(items, on_step=record)
    assert [r[0] for r in reached] == [1, 3, 1, 3]
    by_item = {k: {(a, b) for c, a, b in flown if c == k} for k in (1, 3)}
    assert by_item == {1: {(False, False)}, 3: {(True, True)}}
    # the ground station sets the current item to the survey leg: level again
    assert v.mission.set_current(1) is None
    ref = v.mission.step(0.0, np.zeros(6))
    assert ref is not None and v.mission.current == 1 and not v.mission.tilt_allowed
