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
from tests.fuzz_mavlink import Fuzzer
from tests.mavclient import mavutil
from tests.test_guidance import local_wp
from tests.test_mavlink_guided import dive_to, guided_armed
from tests.test_mission_protocol import client, same

ml = mavutil.mavlink
CASES = int(os.environ.get("UUV_FUZZ_CASES", "4000"))
SEED = int(os.environ.get("UUV_FUZZ_SEED", "1"))


def test_mavlink_fuzz_against_the_flying_vehicle(stack) -> None:
    s, gcs = stack(speedup=2.0)
    mission = [local_wp(0, 0.0, 0.0, 0.5), local_wp(1, 1.0, 0.0, 0.5)]
    c = client(s.port)
    c.upload(mission)
    c.close()
    gcs.mav.param_set_send(1, 1, b"MIS_SPEED", 0.3, ml.MAV_PARAM_TYPE_REAL32)
    gcs.recv("PARAM_VALUE", 5, cond=lambda m: m.param_id == "MIS_SPEED")
    guided_armed(gcs)
    dive_to(gcs, 0.5)
    params_before = s.param_file.read_text()
    mission_before = s.mission_file.read_text()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    kinds: collections.Counter[str] = collections.Counter()
    t_start = time.monotonic()
    for i, (kind, data) in enumerate(Fuzzer(SEED).cases(CASES)):
        sock.sendto(data, ("127.0.0.1", s.port))
        kinds[kind] += 1
        if i % 50 == 49:  # about 2,000 datagrams a second; drain the replies
            time.sleep(0.025)
            try:
                while sock.recv(65535):
                    pass
            except BlockingIOError:
                pass
            if i % 500 == 499:
                gcs.beat()
    fuzz_s = time.monotonic() - t_start
    sock.close()
    # still alive, still heartbeating, still armed and in a closed-loop mode
    assert s.ap.p.poll() is None, s.ap.output  # type: ignore[union-attr]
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
    print(f"\nreliability: {CASES} hostile datagrams in {fuzz_s:.1f} s "
          f"({', '.join(f'{k} {n}' for k, n in sorted(kinds.items()))}); crashes 0; "
          f"parameters and mission lost 0; heartbeat {beat_after:.2f} s after the burst; "
          f"tracking error max {err.max() * 1000:.1f} mm while armed; "
          f"{len(refusals)} refusals reported, e.g. {refusals[0]!r}")
    assert err.max() < 0.02
