"""The estimator failsafe (FS_NAV_*), the DVL link's silence, and the estimator's health as
ground stations read it (EKF_STATUS_REPORT, ESTIMATOR_STATUS, SYS_STATUS sensor bits).

The stack test puts a TCP relay between the SITL's DVL (the A50's JSON API) and the autopilot,
the way a tether or a switch sits between a real DVL and the companion computer: the relay
goes quiet with the connection up (the worst case: nothing for the link to notice), then
drops the connection and lets the autopilot connect again."""

from __future__ import annotations

import math
import socket
import threading
import time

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
    connection kept up) and drop its connections."""

    def __init__(self, target_port: int) -> None:
        self.target = target_port
        self.srv = socket.create_server(("127.0.0.1", 0))
        self.port = int(self.srv.getsockname()[1])
        self.passing = True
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
        try:
            while data := src.recv(65536):
                if self.passing or not gated:
                    dst.sendall(data)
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


def test_the_estimator_failsafe_fires_without_velocity_aiding_and_clears(stack) -> None:
    """NAV_SOURCE 1, POSHOLD at 2 m; the DVL's link goes quiet with its TCP connection up.
    With FS_NAV_VEL_TMO 3 s and FS_NAV_ACTION 3 (hold): after 3 s of the vehicle's time
    without a DVL velocity, the failsafe is said (STATUSTEXT, critical), POSHOLD cannot be had
    without velocity, so the vehicle holds its depth in ALT_HOLD; EKF_STATUS_REPORT shows
    const-pos mode and SYS_STATUS the DVL (VISION_POSITION) present but unhealthy. The relay
    then drops the connection: the link is said lost and connected again, the DVL's reports
    are fused, and the failsafe clears."""
    s, gcs = stack(sitl=False)
    assert s.ap is not None
    dvl_port = free_tcp_port()
    relay = Relay(dvl_port)
    nav = ("--set", "NAV_SOURCE=1", "--set", f"DVL_PORT={dvl_port}", "--dvl-epoch", "0")
    try:
        s.ap.stop()
        s.start_autopilot(*nav, "--set", "FS_NAV_VEL_TMO=3", "--set", "FS_NAV_ACTION=3",
                          "--set", "PILOT_SPEED_DN=0.5", "--dvl", f"127.0.0.1:{relay.port}")
        s.start_sitl(1.0, *nav)  # real time: 200 IMU samples a second to decode and fuse
        s.ap.wait_for("onboard estimator aligned", 30.0)
        end = time.monotonic() + 30.0
        while gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 2, 0).result != 0:  # ALT_HOLD
            assert time.monotonic() < end, gcs.texts
            time.sleep(0.2)
        while gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result != 0:  # as a GCS retries
            assert time.monotonic() < end, gcs.texts
            time.sleep(0.2)
        end = time.monotonic() + 30.0  # full down stick: PILOT_SPEED_DN 0.5 m/s, 4 s
        while gcs.recv("LOCAL_POSITION_NED").z < 2.0:
            assert time.monotonic() < end
            gcs.mav.manual_control_send(1, 0, 0, 0, 0, 0)
        gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0)  # neutral
        end = time.monotonic() + 20.0
        while gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 16, 0).result != 0:  # POSHOLD, aided
            assert time.monotonic() < end, "\n".join(gcs.texts)
            time.sleep(0.2)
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
    finally:
        relay.close()
