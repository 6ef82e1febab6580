"""The reliability suite: hostile input to the running stack, then proof that the vehicle still
heartbeats, still controls, and still holds its mission and parameters. It prints its figures
at the end. Size: UUV_FUZZ_CASES (default 4000 here; soak runs: a larger number)."""

from __future__ import annotations

import collections
import os
import socket
import time

import numpy as np

from autopilot.links.csv_log import read_csv
from autopilot.links.mavlink.endpoints import mavlink as m
from tests.fuzz_mavlink import Fuzzer
from tests.mavclient import mavutil
from tests.test_guidance import local_wp
from tests.test_link_garbage import drain
from tests.test_mavlink_guided import dive_to, guided_armed
from tests.test_mission_protocol import client, same, upload_at_speed

ml = mavutil.mavlink
CASES = int(os.environ.get("UUV_FUZZ_CASES", "4000"))
SEED = int(os.environ.get("UUV_FUZZ_SEED", "1"))


def keep_texts(gcs) -> None:
    """Read what waits on the ground station's socket at once, keeping only its STATUSTEXTs
    (the refusals the burst earned), so that what comes next is not queued behind it."""
    try:
        while data := gcs.c.port.recv(65535, socket.MSG_DONTWAIT):
            for msg in gcs.c.mav.parse_buffer(data) or []:
                if msg.get_type() == "STATUSTEXT":
                    gcs._text(msg)
    except BlockingIOError:
        pass


def test_mavlink_fuzz_against_the_flying_vehicle(stack, figure) -> None:
    s, gcs = stack(speedup=2.0)
    mission = [local_wp(0, 0.0, 0.0, 0.5), local_wp(1, 1.0, 0.0, 0.5)]
    upload_at_speed(s.port, gcs, mission, 0.3)
    guided_armed(gcs)
    dive_to(gcs, 0.5)
    params_before = s.param_file.read_text()
    mission_before = s.mission_file.read_text()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    own = gcs.c.port  # the ground station's own socket: half the burst comes from it
    kinds: collections.Counter[str] = collections.Counter()
    t_start = time.monotonic()
    for i, (kind, data) in enumerate(Fuzzer(SEED).cases(CASES)):
        if i % 2:
            own.sendto(data, gcs.c.destination_addr)
        else:
            sock.sendto(data, ("127.0.0.1", s.port))
        kinds[kind] += 1
        if i % 50 == 49:  # about 2,000 datagrams a second; drain the replies
            time.sleep(0.025)
            drain(sock)
            keep_texts(gcs)
            if i % 500 == 499:
                gcs.beat()
    fuzz_s = time.monotonic() - t_start
    t_end = time.monotonic()
    sock.close()
    keep_texts(gcs)
    # still alive, and it answers the ground station at once (issue 14: a burst from the
    # GCS's own socket made it deaf for minutes)
    assert s.ap.p.poll() is None, s.ap.output  # type: ignore[union-attr]
    gcs.mav.param_request_read_send(1, 1, b"MIS_SPEED", -1)
    gcs.recv("PARAM_VALUE", 5, cond=lambda m: m.param_id == "MIS_SPEED")
    answer_after = time.monotonic() - t_end
    assert answer_after <= 0.2, answer_after
    # still heartbeating, still armed and in a closed-loop mode
    t0 = time.monotonic()
    hb = gcs.heartbeat(timeout=5)
    beat_after = time.monotonic() - t0
    assert hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED, gcs.texts[-10:]
    # the hostile input reached the handlers and was refused with reasons (STATUSTEXT, at most
    # one a second per message type), not silently dropped at the parser
    for _ in range(30):
        try:
            gcs.recv("STATUSTEXT", 0.2)
        except AssertionError:
            break
    refusals = [t for t in gcs.texts if "refused" in t or t.startswith(("PARAM_SET", "Arm:"))]
    assert refusals, gcs.texts
    # still holds its parameters and mission: files byte for byte, and over the link
    assert s.param_file.read_text() == params_before
    assert s.mission_file.read_text() == mission_before
    gcs.mav.param_request_read_send(1, 1, b"MIS_SPEED", -1)
    assert abs(gcs.recv("PARAM_VALUE", 5, cond=lambda m: m.param_id == "MIS_SPEED")
               .param_value - 0.3) < 1e-6
    c = client(s.port)
    assert same(c.download(), mission)
    c.close()
    s.ap.stop()  # type: ignore[union-attr]
    # still controlled all along: tracking error while armed (currents off) stays at mm
    log = read_csv(s.tmp / "ap.csv")
    armed = np.isfinite(log["x_d"])
    err = np.linalg.norm(np.stack([log[a][armed] - log[f"{a}_d"][armed] for a in "xyz"], 1),
                         axis=1)
    t = log["t"][armed]
    err = err[t >= t[0] + 5.0]  # after the reaching phase (see test_mission_flight)
    figure(f"MAVLink fuzz: {CASES} hostile datagrams in {fuzz_s:.1f} s "
          f"({', '.join(f'{k} {n}' for k, n in sorted(kinds.items()))}); crashes 0; "
          f"parameters and mission lost 0; PARAM_REQUEST_READ answered {answer_after:.2f} s "
          f"after the burst; heartbeat {beat_after:.2f} s after that; "
          f"tracking error max {err.max() * 1000:.1f} mm while armed; "
          f"{len(refusals)} refusals reported, e.g. {refusals[0]!r}")
    assert err.max() < 0.02


def test_flooding_ground_station_does_not_disturb_lockstep_control(stack, figure) -> None:
    """5,000 MAVLink messages a second (parameter reads, heartbeats, commands, setpoints that
    hold the pose, TIMESYNC) while the vehicle flies in lockstep: no step may miss its
    deadline and the control latency keeps the performance target (p99 <= 2 ms)."""
    import threading

    s, gcs = stack(sitl=False)
    # the autopilot scheduled as deployed (tools/systemd: SCHED_FIFO): on this 2-core machine
    # the lockstep SITL busy-waits on one core and the flood shares the other; with normal
    # scheduling the measured p99 varied from 1.6 to 3.0 ms between runs (preemption, not
    # work: p50 stays near 0.6 ms)
    s.ap.stop()  # type: ignore[union-attr]
    s.start_autopilot("--realtime", "10")
    gcs.connect()
    s.start_sitl(0.0)  # lockstep: every step waits for the autopilot's answer
    s.ap.wait_for("ESC status healthy")  # type: ignore[union-attr]
    guided_armed(gcs)
    here = gcs.recv("LOCAL_POSITION_NED")
    enc = m.MAVLink(None, srcSystem=254, srcComponent=190)
    burst = [bytes(msg.pack(enc)) for msg in (
        m.MAVLink_param_request_read_message(1, 1, b"MIS_SPEED", -1),
        m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
        m.MAVLink_command_long_message(1, 1, 512, 0, 33, 0, 0, 0, 0, 0, 0),
        m.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, 0b110111111000, here.x, here.y, 0.3, 0, 0, 0, 0, 0, 0, 0, 0),
        m.MAVLink_timesync_message(0, 12345),
    )]
    stop = threading.Event()
    sent = [0]

    def flood() -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setblocking(False)
        t_next = time.monotonic()
        while not stop.is_set():
            for _ in range(25):  # 25 every 5 ms = 5,000/s
                try:
                    sock.sendto(burst[sent[0] % len(burst)], ("127.0.0.1", s.port))
                except BlockingIOError:
                    pass
                sent[0] += 1
            try:
                while sock.recv(65535):
                    pass
            except BlockingIOError:
                pass
            t_next += 0.005
            time.sleep(max(0.0, t_next - time.monotonic()))
        sock.close()

    th = threading.Thread(target=flood)
    t0 = time.monotonic()
    th.start()
    time.sleep(5.0)
    stop.set()
    th.join()
    rate = sent[0] / (time.monotonic() - t0)
    s.sitl.stop()  # type: ignore[union-attr]
    s.ap.stop()  # type: ignore[union-attr]
    report = s.sitl.wait_for("simulated")  # type: ignore[union-attr]
    latency = s.ap.wait_for("control latency")  # type: ignore[union-attr]
    p99 = float(latency.split("p99 ")[1].split(" ms")[0])
    figure(f"flood: {sent[0]} messages at {rate:.0f}/s; {report.split(': ', 1)[1]}; "
          f"autopilot {latency.split('commands, ')[1]}")
    assert "SCHED_FIFO" in s.ap.output, "the test needs CAP_SYS_NICE"  # type: ignore[union-attr]
    assert rate > 4500
    assert "lockstep misses 0," in report
    assert p99 <= 2.0
