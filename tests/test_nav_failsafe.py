"""The estimator failsafe (FS_NAV_*), the DVL link's silence, and the estimator's health as
ground stations read it (EKF_STATUS_REPORT, ESTIMATOR_STATUS, SYS_STATUS sensor bits).

The stack test puts a TCP relay between the SITL's DVL (the A50's JSON API) and the autopilot,
the way a tether or a switch sits between a real DVL and the companion computer: the relay
goes quiet with the connection up (the worst case: nothing for the link to notice), then
drops the connection and lets the autopilot connect again."""

from __future__ import annotations

import json
import math
import socket
import threading
import time
from collections.abc import Callable, Iterator

import pytest

from autopilot.links.dvl_a50 import DvlA50Client
from autopilot.vehicle.nav_health import OVER_S, NavMonitor
from tests.mavclient import mavutil
from tests.test_nav_source import free_tcp_port

ml = mavutil.mavlink
OK = {"velocity": 0.1, "pos_horiz": 0.0, "compass": 0.2}


def test_two_test_ratios_over_the_threshold_for_one_second_is_divergence() -> None:
    """ArduPilot's rule: one measurement kind beyond its gate is that sensor's problem (its
    gate refuses it), two together for OVER_S = 1 s say the filter itself is wrong."""
    mon = NavMonitor(threshold=0.8, velocity_timeout=0.0)
    one = {**OK, "velocity": 3.0}  # only the DVL disagrees
    assert all(mon.judge(t, one, True, 0.0, True) is None for t in (0.0, 0.5, 1.0, 5.0))
    two = {**OK, "velocity": 0.9, "compass": 0.8}  # at the threshold counts
    assert mon.judge(10.0, two, True, 0.0, True) is None
    assert mon.judge(10.0 + OVER_S - 0.01, two, True, 0.0, True) is None
    got = mon.judge(10.0 + OVER_S, two, True, 0.0, True)
    assert got is not None and got[1] and "velocity 0.90, compass 0.80" in got[0]
    assert mon.judge(11.5, OK, True, 0.0, True) is None  # back under: the clock restarts
    assert mon.judge(12.0, two, True, 0.0, True) is None
    assert mon.judge(12.5, one, True, 0.0, True) is None  # interrupted before 1 s
    assert mon.judge(13.2, two, True, 0.0, True) is None
    off = NavMonitor(threshold=0.0, velocity_timeout=0.0)
    assert all(off.judge(t, two, True, 0.0, True) is None for t in (0.0, 2.0))
    got = off.judge(3.0, OK, False, 0.0, True)
    assert got == ("estimator diverged: covariance not finite", True)


def test_velocity_aiding_lost_counts_in_position_modes_and_lasts_until_it_is_back() -> None:
    mon = NavMonitor(threshold=0.8, velocity_timeout=3.0)
    assert mon.judge(0.0, OK, True, math.inf, False) is None  # ALT_HOLD at the surface
    assert mon.judge(0.5, OK, True, 0.1, True) is None  # POSHOLD, aided
    assert mon.judge(4.0, OK, True, 3.0, True) is None  # exactly the timeout: not yet
    got = mon.judge(4.1, OK, True, 3.1, True)
    assert got == ("no velocity aiding for 3 s", False)
    # the action took the vehicle to ALT_HOLD: still failed until a velocity is fused again
    assert mon.judge(5.0, OK, True, 4.0, False) == got
    assert mon.judge(6.0, OK, True, 0.2, False) is None
    assert mon.judge(7.0, OK, True, 1.2, False) is None  # ALT_HOLD needs none: not judged
    # forced into GUIDED never having had aiding: the timeout counts from then
    fresh = NavMonitor(threshold=0.8, velocity_timeout=3.0)
    assert fresh.judge(10.0, OK, True, math.inf, True) is None
    assert fresh.judge(13.0, OK, True, math.inf, True) is None
    assert fresh.judge(13.1, OK, True, math.inf, True) == ("no velocity aiding for 3 s", False)


def test_a_silent_dvl_connection_is_closed_and_made_again() -> None:
    """An A50 reports several times a second, locked or not; a connection that says nothing
    for ``silence_timeout`` is half-open (a cut tether): the client connects again."""
    srv = socket.create_server(("127.0.0.1", 0))
    accepted: list[socket.socket] = []

    def serve() -> None:
        while len(accepted) < 3:
            try:
                accepted.append(srv.accept()[0])
            except OSError:
                return

    threading.Thread(target=serve, daemon=True).start()
    client = DvlA50Client("127.0.0.1", srv.getsockname()[1], retry=0.1,
                          silence_timeout=0.6).start()
    try:
        end = time.monotonic() + 10.0
        while client.connects < 2:
            assert time.monotonic() < end
            time.sleep(0.05)
        assert client.drops >= 1
        assert client.last_error == "DVL silent for 0.6 s: reconnecting"
    finally:
        client.close()
        srv.close()
        for c in accepted:
            c.close()


class Relay:
    """TCP relay client <-> target that can go quiet (forward nothing from the target, the
    connection kept up), drop its connections, and rewrite the target's lines (``edit``)."""

    def __init__(self, target_port: int) -> None:
        self.target = target_port
        self.srv = socket.create_server(("127.0.0.1", 0))
        self.port = int(self.srv.getsockname()[1])
        self.passing = True
        self.edit: Callable[[bytes], bytes] | None = None
        self.socks: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                client = self.srv.accept()[0]
            except OSError:
                return  # closed
            try:
                upstream = socket.create_connection(("127.0.0.1", self.target), 2.0)
            except OSError:  # no DVL yet: as a switch would, refuse this one
                client.close()
                continue
            self.socks += [client, upstream]
            threading.Thread(target=self._pump, args=(upstream, client, True),
                             daemon=True).start()
            threading.Thread(target=self._pump, args=(client, upstream, False),
                             daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, gated: bool) -> None:
        buf = b""
        try:
            while data := src.recv(65536):
                if not gated:
                    dst.sendall(data)
                    continue
                *lines, buf = (buf + data).split(b"\n")
                edit = self.edit
                out = b"".join((edit(x) if edit else x) + b"\n" for x in lines)
                if self.passing and out:
                    dst.sendall(out)
        except OSError:
            pass
        for s in (src, dst):
            s.close()

    def drop(self) -> None:
        for s in self.socks:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self.socks = []

    def close(self) -> None:
        self.drop()
        self.srv.close()


def dive_to_poshold(gcs) -> None:  # type: ignore[no-untyped-def]
    """ALT_HOLD, arm (retried as a GCS does while the estimator converges), dive to 2 m on the
    heave stick (PILOT_SPEED_DN 0.5 m/s), then POSHOLD once the DVL's velocity is fused."""
    end = time.monotonic() + 30.0
    while gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 2, 0).result != 0:  # ALT_HOLD
        assert time.monotonic() < end, gcs.texts
        time.sleep(0.2)
    while gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result != 0:
        assert time.monotonic() < end, gcs.texts
        time.sleep(0.2)
    end = time.monotonic() + 30.0
    while gcs.recv("LOCAL_POSITION_NED").z < 2.0:
        assert time.monotonic() < end
        gcs.mav.manual_control_send(1, 0, 0, 0, 0, 0)
    gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0)  # neutral
    end = time.monotonic() + 20.0
    while gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 16, 0).result != 0:  # POSHOLD, aided
        assert time.monotonic() < end, "\n".join(gcs.texts)
        time.sleep(0.2)


@pytest.fixture
def in_poshold(stack) -> Iterator[Callable[..., tuple]]:  # type: ignore[no-untyped-def]
    """``start(*settings)``: the autopilot on the onboard estimator (NAV_SOURCE 1) with
    ``settings`` and PILOT_SPEED_DN 0.5, its DVL behind a ``Relay``, the SITL in real time (200
    IMU samples a second to decode and fuse); aligned, then ``dive_to_poshold``. Returns (gcs,
    relay); the relay is closed after the test."""
    relays: list[Relay] = []

    def start(*settings: str) -> tuple:
        s, gcs = stack(sitl=False)
        assert s.ap is not None
        dvl_port = free_tcp_port()
        relay = Relay(dvl_port)
        relays.append(relay)
        nav = ("--set", "NAV_SOURCE=1", "--set", f"DVL_PORT={dvl_port}", "--dvl-epoch", "0")
        s.ap.stop()
        s.start_autopilot(*nav, *settings, "--set", "PILOT_SPEED_DN=0.5",
                          "--dvl", f"127.0.0.1:{relay.port}")
        s.start_sitl(1.0, *nav)
        s.ap.wait_for("onboard estimator aligned", 30.0)
        dive_to_poshold(gcs)
        return gcs, relay

    yield start
    for relay in relays:
        relay.close()


def test_the_estimator_failsafe_fires_without_velocity_aiding_and_clears(in_poshold) -> None:
    """NAV_SOURCE 1, POSHOLD at 2 m; the DVL's link goes quiet with its TCP connection up.
    With FS_NAV_VEL_TMO 3 s and FS_NAV_ACTION 3 (hold): after 3 s of the vehicle's time
    without a DVL velocity, the failsafe is said (STATUSTEXT, critical), POSHOLD cannot be had
    without velocity, so the vehicle holds its depth in ALT_HOLD; EKF_STATUS_REPORT shows
    const-pos mode and SYS_STATUS the DVL (VISION_POSITION) present but unhealthy. The relay
    then drops the connection: the link is said lost and connected again, the DVL's reports
    are fused, and the failsafe clears."""
    gcs, relay = in_poshold("--set", "FS_NAV_VEL_TMO=3", "--set", "FS_NAV_ACTION=3")
    est = gcs.recv("ESTIMATOR_STATUS", 10.0)
    assert est.flags & ml.ESTIMATOR_VELOCITY_HORIZ and 0.0 < est.pos_horiz_accuracy < 1.0
    st = gcs.recv("SYS_STATUS", 5.0)
    vision = ml.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    assert st.onboard_control_sensors_present & vision
    assert st.onboard_control_sensors_health & vision

    relay.passing = False  # the DVL goes quiet, the connection stays up
    gcs.wait_text("velocity aiding lost: no DVL velocity for 2 s, dead reckoning", 10.0)
    gcs.wait_text("Failsafe estimator: no velocity aiding for 3 s: holding position", 20.0)
    gcs.wait_text("POSHOLD impossible (POSHOLD needs velocity aiding (no DVL velocity)): "
                  "holding depth in ALT_HOLD", 5.0)
    hb = gcs.recv("HEARTBEAT", 5.0, cond=lambda m: m.custom_mode == 2)
    assert hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED  # still armed, holding depth
    rep = gcs.recv("EKF_STATUS_REPORT", 5.0,
                   cond=lambda m: m.flags & ml.EKF_CONST_POS_MODE)
    assert not rep.flags & ml.EKF_VELOCITY_HORIZ
    st = gcs.recv("SYS_STATUS", 5.0, cond=lambda m: not m.onboard_control_sensors_health
                  & vision)
    assert st.onboard_control_sensors_present & vision
    assert st.onboard_control_sensors_health & ml.MAV_SYS_STATUS_SENSOR_3D_GYRO

    relay.passing = True
    relay.drop()  # and the connection goes: the client connects again
    gcs.wait_text("DVL link lost (DVL closed the connection): reconnecting", 10.0)
    gcs.wait_text("DVL connected at 127.0.0.1", 10.0)
    gcs.wait_text("velocity aiding back (DVL)", 10.0)
    gcs.wait_text("Failsafe estimator cleared", 10.0)
    gcs.recv("EKF_STATUS_REPORT", 10.0, cond=lambda m: m.flags & ml.EKF_VELOCITY_HORIZ)


def no_bottom_lock(line: bytes) -> bytes:
    """The A50's velocity report as it is without bottom lock: velocity_valid false, altitude
    -1, the beams invalid (Water Linked's protocol; other reports pass as they are)."""
    try:
        r = json.loads(line)
    except ValueError:
        return line
    if r.get("type") != "velocity":
        return line
    r.update(velocity_valid=False, altitude=-1.0, vx=0.0, vy=0.0, vz=0.0)
    for beam in r.get("transducers", []):
        beam.update(beam_valid=False, distance=-1.0)
    return json.dumps(r).encode()


def test_twenty_seconds_without_bottom_lock_dead_reckon_and_recover(in_poshold) -> None:
    """POSHOLD at 2 m; for 20 s the DVL reports no bottom lock (its reports rewritten on the
    way, as the A50 sends them without lock). Dead reckoning goes on: no failsafe (within the
    default FS_NAV_VEL_TMO 30 s), the vehicle stays armed in POSHOLD, the loss is said and
    EKF_STATUS_REPORT shows const-pos mode, and the horizontal position accuracy of
    ESTIMATOR_STATUS grows (unaided, the position covariance grows with time). Once lock is
    back, velocity aiding returns within 5 s and is said."""
    gcs, relay = in_poshold()
    before = gcs.recv("ESTIMATOR_STATUS", 5.0).pos_horiz_accuracy
    relay.edit = no_bottom_lock
    gcs.wait_text("velocity aiding lost: no DVL velocity for 2 s, dead reckoning", 10.0)
    lost = time.monotonic()
    rep = gcs.recv("EKF_STATUS_REPORT", 5.0,
                   cond=lambda m: m.flags & ml.EKF_CONST_POS_MODE)
    assert not rep.flags & ml.EKF_VELOCITY_HORIZ
    while time.monotonic() < lost + 18.0:
        hb = gcs.recv("HEARTBEAT", 5.0)
        assert hb.custom_mode == 16 and hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    during = gcs.recv("ESTIMATOR_STATUS", 5.0).pos_horiz_accuracy
    assert during > before, (before, during)
    relay.edit = None  # lock back
    back = time.monotonic()
    gcs.wait_text("velocity aiding back (DVL)", 10.0)
    # after 20 s the dead-reckoned velocity may be beyond the gate: reset to the DVL's
    # (the estimator's velocity reset), said, or fused as it is
    rep = gcs.recv("EKF_STATUS_REPORT", 5.0)
    assert rep.flags & ml.EKF_VELOCITY_HORIZ, ("\n".join(gcs.texts), rep)
    assert time.monotonic() - back <= 5.0
    assert not any(t.startswith("Failsafe") for t in gcs.texts), "\n".join(gcs.texts)
