"""Faults on the running stack: kill -9 of either process, a ground station that goes silent.
Each is injected for real (signals, a client that stops its heartbeat) and the reaction is
measured from the processes' own logs and MAVLink."""

from __future__ import annotations

import signal
import time

import numpy as np

from autopilot.links.csv_log import read_csv
from tests.conftest import run_cli
from tests.mavclient import Gcs, mavutil
from tests.test_guidance import local_wp
from tests.test_mission_protocol import client, same, upload_at_speed

ml = mavutil.mavlink
AUTO, GUIDED, SURFACE = 3, 4, 9
ESC_TIMEOUT_STEPS = 25  # ESC_TIMEOUT 0.25 s at dt 0.01 s (simulation time)


def sitl_with_short_lockstep_wait(s, log) -> None:
    """Lockstep waits SITL_LS_TMO (wall) for each answer before the ESCs hold their command:
    0.02 s instead of 0.5 s, so a dead autopilot's 25 ESC-timeout steps pass in 0.5 s."""
    s.start_sitl(4.0, "--set", "SITL_LS_TMO=0.02", "--log", str(log))
    s.ap.wait_for("ESC status healthy")


def test_kill_9_autopilot_in_auto_then_restart(stack, figure) -> None:
    s, gcs = stack(sitl=False)
    sitl_with_short_lockstep_wait(s, s.tmp / "sitl.csv")
    mission = [local_wp(0, 0.0, 0.0, 1.0), local_wp(1, 4.0, 0.0, 1.0)]
    upload_at_speed(s.port, gcs, mission, 0.3)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, AUTO, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert gcs.recv("MISSION_ITEM_REACHED", 60).seq == 0
    gcs.recv("LOCAL_POSITION_NED", 30, cond=lambda m: m.vx > 0.1)  # under way to item 1
    s.ap.p.send_signal(signal.SIGKILL)  # type: ignore[union-attr]
    s.ap.wait(10)  # type: ignore[union-attr]
    time.sleep(1.5)
    s.sitl.stop()  # type: ignore[union-attr]
    log = read_csv(s.tmp / "sitl.csv")
    T = np.stack([log[f"T{i}"] for i in range(1, 7)], axis=1)
    moving = np.flatnonzero(np.abs(T).sum(axis=1) > 0)
    last_cmd = moving[-1]
    # after the last command the ESCs held it (no new one) and then stopped: all zero within
    # their timeout, 25 steps, and zero from then on
    held = last_cmd - np.flatnonzero(np.any(np.diff(T[: last_cmd + 1], axis=0) != 0, axis=1))[-1]
    figure(f"kill -9 of the autopilot in AUTO: the SITL's ESCs held the last command {held} "
           f"steps ({held * 0.01:.2f} s simulated, ESC_TIMEOUT 0.25 s), then stopped; restart: "
           "disarmed, mission and parameters intact")
    assert held <= ESC_TIMEOUT_STEPS + 1
    assert np.all(T[last_cmd + 1:] == 0) and len(T) - last_cmd > 10, s.sitl.output  # type: ignore[union-attr]
    assert "ESC timeouts 6" in s.sitl.output  # type: ignore[union-attr]
    # a new autopilot: disarmed, same mission, the saved parameter, and it says why
    s.start_sitl(4.0)
    s.start_autopilot()
    s.ap.wait_for("restarted after an unclean stop")  # type: ignore[union-attr]
    gcs.wait_text("restarted after an unclean stop", 10)
    hb = gcs.heartbeat()
    assert not hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    gcs.mav.param_request_read_send(1, 1, b"MIS_SPEED", -1)
    p = gcs.recv("PARAM_VALUE", 5, cond=lambda m: m.param_id == "MIS_SPEED")
    assert abs(p.param_value - 0.3) < 1e-6
    c = client(s.port)
    assert same(c.download(), mission)
    c.close()


def test_kill_9_sitl_raises_the_navigation_failsafe(stack, figure) -> None:
    s, gcs = stack(speedup=4.0)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs.heartbeat(cond=lambda m: m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    s.sitl.p.send_signal(signal.SIGKILL)  # type: ignore[union-attr]
    t0 = time.monotonic()
    text = gcs.wait_text("Failsafe navigation", 5)
    assert "no valid solution for 0.5 s: disarming" in text
    gcs.heartbeat(cond=lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    reaction = time.monotonic() - t0
    figure(f"navigation failsafe (kill -9 of the SITL): STATUSTEXT and disarmed {reaction:.2f} s "
           "after the kill (FS_NAV_TMO 0.5 s)")
    # FS_NAV_TMO 0.5 s plus at most one health period (0.1 s) and the link's latency
    assert reaction < 2.0
    # and it keeps serving MAVLink: heartbeats, parameters, commands
    gcs.heartbeat()
    gcs.mav.param_request_read_send(1, 1, b"FS_NAV_TMO", -1)
    assert gcs.recv("PARAM_VALUE", 5, cond=lambda m: m.param_id == "FS_NAV_TMO")
    ack = gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == ml.MAV_RESULT_DENIED
    gcs.wait_text("Arm: navigation not healthy")


def silent_recv(gcs: Gcs, kind: str, timeout: float, cond) -> object:  # noqa: ANN001
    """Read without sending our own heartbeat (the GCS has gone quiet)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = gcs.c.recv_match(blocking=True, timeout=0.2)
        if m is not None and m.get_type() == "STATUSTEXT":
            gcs._text(m)
        if m is not None and m.get_type() == kind and cond(m):
            return m
    raise AssertionError(f"no {kind} within {timeout} s")


def test_gcs_heartbeat_lost_surfaces(stack, figure) -> None:
    s, gcs = stack(speedup=1.0)
    for name, value in ((b"FS_GCS_ENABLE", 4.0), (b"FS_GCS_TIMEOUT", 1.5)):
        gcs.mav.param_set_send(1, 1, name, value, ml.MAV_PARAM_TYPE_REAL32)
        gcs.recv("PARAM_VALUE", 5, cond=lambda m, n=name: m.param_id == n.decode())
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs.heartbeat(cond=lambda m: m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    t0 = time.monotonic()  # the Gcs helper beat on every recv until now; from here: silence
    hb = silent_recv(gcs, "HEARTBEAT", 6, lambda m: m.get_srcComponent() == 1
                     and m.custom_mode == SURFACE)
    elapsed = time.monotonic() - t0
    figure(f"GCS failsafe: SURFACE {elapsed:.2f} s after the last heartbeat (FS_GCS_TIMEOUT "
           "1.5 s)")
    assert 1.5 <= elapsed < 3.0  # FS_GCS_TIMEOUT + one health period + a heartbeat period
    assert hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED  # surfacing, not disarmed
    if not any("Failsafe GCS" in t for t in gcs.texts):  # (read while waiting, or still due)
        silent_recv(gcs, "STATUSTEXT", 3, lambda m: "Failsafe GCS" in m.text)
    assert any("Failsafe GCS: no ground-station heartbeat for 1.5 s: surfacing" in t
               for t in gcs.texts), gcs.texts
    gcs.beat()
    gcs.wait_text("Failsafe GCS cleared: ground-station heartbeat back", 5)


def test_the_ground_station_is_mav_gcs_sysid_of_any_type(stack, figure) -> None:
    """MAV_GCS_SYSID = 42: an operator driving through mavros (system 42, ONBOARD_CONTROLLER
    heartbeats) keeps the GCS failsafe quiet; a stray MAV_TYPE_GCS sender (system 77) cannot,
    and is said once. Before, only MAV_TYPE_GCS heartbeats counted, from anyone."""
    s, gcs = stack(speedup=1.0)
    for name, value in ((b"MAV_GCS_SYSID", 42.0), (b"FS_GCS_ENABLE", 2.0),
                        (b"FS_GCS_TIMEOUT", 1.5)):
        gcs.mav.param_set_send(1, 1, name, value, ml.MAV_PARAM_TYPE_REAL32)
        gcs.recv("PARAM_VALUE", 5, cond=lambda m, n=name: m.param_id == n.decode())
    mavros = Gcs(s.port, sysid=42)
    stray = Gcs(s.port, sysid=77)
    try:
        def beat_as_mavros() -> None:
            mavros.mav.heartbeat_send(ml.MAV_TYPE_ONBOARD_CONTROLLER, ml.MAV_AUTOPILOT_INVALID,
                                      0, 0, 0)
        mavros.beat = beat_as_mavros  # type: ignore[method-assign]
        mavros.connect()
        assert mavros.command(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED, 0).result == 0
        assert mavros.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        # the pymavlink GCS (system 255) falls silent; mavros keeps beating for 4 s, well
        # past FS_GCS_TIMEOUT: still armed
        hb = None
        end = time.monotonic() + 4.0
        while time.monotonic() < end:
            hb = mavros.heartbeat()
        assert hb is not None and hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
        # mavros goes quiet, a stray ground station beats on: the failsafe disarms anyway
        t0 = time.monotonic()
        hb = stray.recv("HEARTBEAT", 6.0, cond=lambda m: m.get_srcComponent() == 1
                        and not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
        elapsed = time.monotonic() - t0
        assert 1.5 <= elapsed < 3.0, elapsed
        stray.wait_text("GCS system 77 heard, MAV_GCS_SYSID is 42")
    finally:
        mavros.close()
        stray.close()
    assert s.ap is not None
    out = s.ap.output
    assert out.count("GCS system 77 heard") == 1 and out.count("GCS system 255 heard") == 1
    figure(f"MAV_GCS_SYSID 42: mavros heartbeats kept the vehicle armed 4 s past "
           f"FS_GCS_TIMEOUT; with only a stray GCS (system 77) beating it disarmed after "
           f"{elapsed:.2f} s")


def test_control_continues_through_a_faulty_bus(stack, figure) -> None:
    """10 % frame loss, 5 % duplicates, 5 % reordered, 2 % junk (unknown types, transfers that
    never end) on everything the SITL sends. A classic-CAN navigation solution is 13 frames; it
    arrives whole only if none is lost (0.9^13), none swapped (0.95^13) and no junk start frame
    cuts in (0.98^13): 0.254 x 0.513 x 0.769 = 10 % (duplicates are dropped harmlessly). So
    control runs at about 10 Hz instead of 100, and must still hold."""
    s, gcs = stack(sitl=False)
    s.start_sitl(2.0, "--can-faults", "loss=0.1,dup=0.05,reorder=0.05,junk=0.02,seed=3")
    s.ap.wait_for("ESC status healthy")  # type: ignore[union-attr]
    s.ap.wait_for("navigation healthy")  # type: ignore[union-attr]
    guided_armed_here(gcs)
    start = gcs.recv("LOCAL_POSITION_NED")
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                               start.x, start.y, 0.5, 0, 0, 0, 0, 0, 0, 0, 0)
    # the same settling the clean bus gives (test_mavlink_guided.dive_to): within 1 cm, at rest
    gcs.recv("LOCAL_POSITION_NED", 40, cond=lambda m: abs(m.z - 0.5) < 0.01
             and abs(m.vx) + abs(m.vy) + abs(m.vz) < 0.01)
    hb = gcs.heartbeat()
    assert hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED  # no navigation failsafe on the way
    s.sitl.stop()  # type: ignore[union-attr]
    s.ap.stop()  # type: ignore[union-attr]
    counts = s.sitl.wait_for("injected faults")  # type: ignore[union-attr]
    bad = s.ap.wait_for("bad frames ignored")  # type: ignore[union-attr]
    assert "'lost'" in counts and "'junk'" in counts
    for kind in ("duplicate_frame", "unknown_type", "missing_start", "toggle"):
        assert kind in s.ap.output, bad  # type: ignore[union-attr]
    samples = int(s.ap.wait_for("stopped after").split("after ")[1].split()[0])  # type: ignore[union-attr]
    steps = int(s.sitl.wait_for("simulated").split(" steps")[0].rsplit(" ", 1)[1])  # type: ignore[union-attr]
    figure(f"faulty CAN bus (10 % loss, 5 % dup, 5 % reorder, 2 % junk): {samples} of {steps} "
           "navigation solutions whole, depth step settled within 1 cm, still armed")
    assert 0.06 < samples / steps < 0.16, (samples, steps)  # about 10 % arrive whole


def guided_armed_here(gcs: Gcs) -> None:
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0


def test_bad_fault_spec_is_a_one_line_error() -> None:
    r = run_cli("uuv-sitl", "--can-faults", "loss=2")
    assert r.returncode == 2
    assert r.stderr.strip() == ("uuv-sitl: error: --can-faults: loss 2 is not a probability "
                                "(0 ... 1)")
    r = run_cli("uuv-sitl", "--can-faults", "drop=0.1")
    assert r.returncode == 2 and "NAME one of loss, dup, reorder, junk, seed" in r.stderr
