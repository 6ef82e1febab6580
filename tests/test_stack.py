"""The two-process stack on the default virtual CAN bus (python-can udp_multicast, ff01::).

Real ``uuv-autopilot`` and ``uuv-sitl`` processes; a python-can bus of the test's own listens
and injects, and frames are decoded with the ``dronecan`` package.
"""

from __future__ import annotations

import math
import os
import re
import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import dronecan
import numpy as np
import pytest

from autopilot.core.thrust_curve import command_from_thrust
from autopilot.links.can_bus import open_bus
from autopilot.links.can_frames import receive_only_joined_groups
from autopilot.links.can_node import CanNode
from autopilot.links.csv_log import read_csv
from autopilot.links.dronecan import messages as M
from autopilot.links.dronecan import transport as T
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.simulation import simulate
from tests.processes import CAN_PORT, Proc, udp_sockets_on

GROUP = os.environ["CAN_CHANNEL"]  # this run's channel (conftest.py)


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    """Processes started by a test; all stopped afterwards, and no bus socket left behind."""
    started: list[Proc] = []
    before = udp_sockets_on()
    yield started
    for p in started:
        p.kill()
    deadline = time.monotonic() + 5
    while udp_sockets_on() > before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert udp_sockets_on() <= before, "a process left a socket on the CAN bus port"


def autopilot(procs: list[Proc], *args: str) -> Proc:
    p = Proc("uuv-autopilot", *args)
    procs.append(p)
    p.wait_for("uuv-autopilot: node 10")
    return p


def sitl(procs: list[Proc], *args: str) -> Proc:
    p = Proc("uuv-sitl", *args)
    procs.append(p)
    return p


def report(p: Proc) -> dict[str, float]:
    line = p.wait_for("uuv-sitl: simulated")
    m = re.search(r"simulated ([\d.]+) s in ([\d.]+) s wall \(([\d.]+)x real time\), (\d+) "
                  r"steps, lockstep misses (\d+), overruns (\d+), ESC timeouts (\d+), frames rx "
                  r"(\d+) bad (\d+)", line)
    assert m, line
    keys = ("sim", "wall", "speed", "steps", "misses", "overruns", "esc_timeouts", "rx", "bad")
    return dict(zip(keys, map(float, m.groups()), strict=True))


def positions(log: dict[str, np.ndarray]) -> np.ndarray:
    return np.column_stack([log["x"], log["y"], log["z"]])


def run_lockstep(procs: list[Proc], tmp: Path, duration: float, *sitl_args: str,
                 common: tuple[str, ...] = ()
                 ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, float]]:
    ap = autopilot(procs, "--arm-on-start", "--trajectory", "paper-helix",
                   "--log", str(tmp / "ap.csv"), *common)
    s = sitl(procs, "--speedup", "0", "--duration", str(duration), "--log", str(tmp / "sitl.csv"),
             *sitl_args, *common)
    assert s.wait(120) == 0, s.output
    rep = report(s)
    assert ap.stop() == 0, ap.output
    return dict(read_csv(tmp / "sitl.csv")), dict(read_csv(tmp / "ap.csv")), rep


def test_lockstep_reproduces_uuv_sim_currents_off(procs: list[Proc], tmp_path: Path) -> None:
    # Same plant code, same controller code; what differs is the wire: float32 attitude,
    # velocities and height in GlobalNavigationSolution (~1e-7 relative) and the RawCommand
    # quantisation of thrust (35 N / 8191 = 4.3 mN steps). Bound of the issue: 1 mm RMSE.
    plant, ctrl, rep = run_lockstep(procs, tmp_path, 30.0, "--currents", "off")
    assert rep["steps"] == 3000 and rep["misses"] == 0 and rep["bad"] == 0
    ref = simulate(ParamSet({"CUR_MODEL": 0}), 30.0)
    assert plant["t"].size == 3000 and ctrl["t"].size == 3000
    d = np.linalg.norm(positions(plant) - ref.eta[:, :3], axis=1)
    rmse = float(np.sqrt(np.mean(d**2)))
    assert rmse <= 1e-3, rmse
    # The controller's side saw the same samples: its K1 follows the in-process K1. On the
    # surface (28) switches on sign(|s| - mu) with |s| near mu, so a sub-micrometre difference
    # can flip single steps; each flip moves K1 by at most dt (k_alpha + K_min).
    k1 = np.column_stack([ctrl[f"K1_{a}"] for a in ("x", "y", "z", "phi", "theta", "psi")])
    g = ParamSet()
    flip = 0.01 * (np.array(g.axes("ASMC_KA")) + np.array(g.axes("ASMC_KMIN")))
    assert np.all(np.abs(k1 - ref.K1).max(axis=0) <= 2 * flip + 1e-12)
    # thrust logged by the autopilot (quantised command) is what the ESCs applied next
    np.testing.assert_array_equal(ctrl["T1"], plant["T1"])


def test_lockstep_with_paper_currents_matches_uuv_sim(procs: list[Proc], tmp_path: Path) -> None:
    # The current realisation is the same seeded generator in both (SIM_SEED 1): bound 1 cm.
    plant, _, rep = run_lockstep(procs, tmp_path, 30.0, "--currents", "paper", "--seed", "1")
    ref = simulate(ParamSet({"CUR_MODEL": 2, "SIM_SEED": 1}), 30.0)
    np.testing.assert_allclose(np.column_stack([plant["vc_n"], plant["vc_e"], plant["vc_d"]]),
                               ref.vc_ned, rtol=0, atol=1e-15)
    d = np.linalg.norm(positions(plant) - ref.eta[:, :3], axis=1)
    assert float(np.sqrt(np.mean(d**2))) <= 0.01


class Listener:
    """A plain python-can bus on the default group, collecting frames in a thread."""

    def __init__(self) -> None:
        self.bus = can.Bus(interface="udp_multicast", channel=GROUP)
        # a stock bus hears every group joined on the port (other test runs on this host):
        # only this run's channel, as the stack's own frame I/O does
        assert receive_only_joined_groups(self.bus._multicast._socket)
        self.frames: list[can.Message] = []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is not None:
                self.frames.append(msg)

    def close(self) -> None:
        self._stop.set()
        self._t.join(2)
        self.bus.shutdown()


def dronecan_decode(frames: list[can.Message]) -> list[dronecan.transport.Transfer]:
    mgr = dronecan.transport.TransferManager()
    out = []
    for f in frames:
        fr = dronecan.transport.Frame(f.arbitration_id, f.data, canfd=f.is_fd)
        done = mgr.receive_frame(fr)
        if done:
            tr = dronecan.transport.Transfer()
            tr.from_frames(done)
            out.append(tr)
    return out


def test_frames_decode_with_the_dronecan_package(procs: list[Proc], tmp_path: Path) -> None:
    listener = Listener()
    try:
        run_lockstep(procs, tmp_path, 2.0, "--currents", "off")
        time.sleep(0.2)
    finally:
        listener.close()
    transfers = dronecan_decode(listener.frames)
    by = {}
    for tr in transfers:
        by.setdefault((type(tr.payload).__name__, tr.source_node_id), []).append(tr)
    navs = [tr.payload for tr in transfers if tr.source_node_id == 20
            and tr.data_type_id == 2000]
    raws = [tr for tr in transfers if tr.source_node_id == 10 and tr.data_type_id == 1030]
    status = [tr.payload for tr in transfers if tr.source_node_id == 21 and tr.data_type_id == 1034]
    nodes = {tr.source_node_id for tr in transfers if tr.data_type_id == 341}
    # 200 steps; the first sample may be published more than once during the start handshake
    stamps = sorted({n.timestamp.usec for n in navs})
    assert stamps == [k * 10_000 for k in range(200)]  # sample timestamp = simulation time
    first = next(n for n in navs if n.timestamp.usec == 0)
    # eta(0) = 0: the origin itself, level attitude, at rest
    assert first.latitude == math.radians(25.6514) and first.longitude == math.radians(-100.2895)
    assert first.height_msl == 0.0 and list(first.orientation_xyzw) == [0.0, 0.0, 0.0, 1.0]
    assert len(raws) >= 200 and all(len(r.payload.cmd) == 6 for r in raws)
    assert all(-8191 <= c <= 8191 for r in raws for c in r.payload.cmd)
    # the RawCommand answering each sample carries the sample's transfer ID
    nav_tids = {tr.transfer_id for tr in transfers if tr.data_type_id == 2000}
    assert {r.transfer_id for r in raws} <= nav_tids
    # esc.Status at 20 Hz for each of the six ESCs: 2 s -> 40 each (every 5th step)
    per_esc = [sum(1 for s in status if s.esc_index == i) for i in range(6)]
    assert per_esc == [40] * 6
    assert all(s.voltage == 16.0 for s in status)
    # the accessories at their start-up values, as the autopilot sends them (actuator.
    # ArrayCommand, 10 Hz): output 7 lights 1 off (1100 us -> (1100 - 1000) / 500 - 1 = -0.8),
    # 8 the camera tilt centred (1500 us -> 0), 9 lights 2 off; 10, the gripper, is not driven
    # (GRIP_ENABLE 0); and the SITL's accessory node (22) reports them (actuator.Status)
    arrays = [tr.payload for tr in transfers if tr.source_node_id == 10
              and tr.data_type_id == 1010]
    assert len(arrays) >= 2  # at start-up, then at 10 Hz of wall time (lockstep runs faster)
    f16 = 2.0 ** -11  # float16 resolution near 1
    for a in arrays:
        got = [(c.actuator_id, c.command_type, c.command_value) for c in a.commands]
        assert [g[:2] for g in got] == [(7, 0), (8, 0), (9, 0)]
        assert [g[2] for g in got] == [pytest.approx(v, abs=f16) for v in (-0.8, 0.0, -0.8)]
    acc = {tr.payload.actuator_id: tr.payload for tr in transfers if tr.source_node_id == 22
           and tr.data_type_id == 1011}
    assert set(acc) == {7, 8, 9} and acc[8].position == 0.0
    assert acc[7].position == pytest.approx(-0.8, abs=f16) and math.isnan(acc[7].force)
    assert nodes == {10, 20, 21, 22}


def test_esc_timeout_stops_thrust_when_the_autopilot_dies(procs: list[Proc],
                                                          tmp_path: Path) -> None:
    # Real time; kill -9 the autopilot. The ESCs hold the last command for ESC_TIMEOUT = 0.25 s
    # of simulation time, then stop: all thrusts zero from then on.
    ap = autopilot(procs, "--arm-on-start", "--trajectory", "paper-helix")
    s = sitl(procs, "--speedup", "1", "--duration", "3", "--currents", "off",
             "--log", str(tmp_path / "sitl.csv"))
    # Kill once the vehicle is armed and has flown a while, not after a fixed wall time: on a
    # slow host the SITL's start can take most of a fixed 1.5 s, and a kill before the first
    # thrust command leaves nothing to time out.
    ap.wait_for("ESC status healthy")  # armed, and the SITL's ESCs answer its commands
    time.sleep(0.5)
    ap.kill()
    assert s.wait(30) == 0
    rep = report(s)
    assert rep["esc_timeouts"] == 6
    log = read_csv(tmp_path / "sitl.csv")
    thrust = np.column_stack([log[f"T{i}"] for i in range(1, 7)])
    t = log["t"]
    moving = np.flatnonzero(np.any(thrust != 0, axis=1))
    t_stop = t[moving[-1] + 1]  # first step with every thruster stopped
    assert np.all(thrust[moving[-1] + 1:] == 0)
    changes = np.flatnonzero(np.any(np.diff(thrust, axis=0) != 0, axis=1))
    last_cmd = t[changes[changes < moving[-1]][-1] + 1]  # last new command applied
    assert 0.25 - 0.011 <= t_stop - last_cmd <= 0.25 + 0.011


def test_clean_shutdown_on_sigterm_and_sigint(procs: list[Proc]) -> None:
    ap = autopilot(procs, "--arm-on-start")
    s = sitl(procs, "--speedup", "1")
    ap.wait_for("navigation healthy")
    s.stop(signal.SIGINT)
    assert s.p.returncode == 0
    assert "Traceback" not in s.output
    report(s)
    assert ap.stop(signal.SIGTERM) == 0
    assert "stopped after" in ap.output and "Traceback" not in ap.output


def test_bad_frames_are_counted_and_ignored(procs: list[Proc], tmp_path: Path) -> None:
    # Garbage on the bus during a lockstep run: unknown data types, truncated multi-frame
    # transfers, wrong toggles, standard-ID frames, CRC errors and datagrams that are not frames
    # at all. Both processes count and ignore them; the run still reproduces uuv-sim.
    stop = threading.Event()
    sent = [0]

    def inject() -> None:
        bus = can.Bus(interface="udp_multicast", channel=GROUP)
        raw = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
        raw.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_HOPS, 1)
        rng = np.random.default_rng(3)
        nav_id, frames = T.to_frames(M.NAV, M.encode_nav(M.GlobalNavigationSolution(
            5, 0.1, 0.2, 3.0, 3.0)), 30, 1, 12)
        while not stop.is_set():
            junk = [
                can.Message(arbitration_id=T.message_can_id(16, 4242, 31), data=b"\xc1\x02"),
                can.Message(arbitration_id=nav_id, data=frames[0]),  # start, never ended
                can.Message(arbitration_id=nav_id, data=frames[1]),  # middle without start
                can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01"),
                can.Message(arbitration_id=nav_id, data=bytes(frames[-1][:-1]) + b"\xc0"),
                can.Message(arbitration_id=int(rng.integers(0, 2**29)),
                            data=bytes(rng.integers(0, 256, 8).tolist())),
            ]
            for m in junk:
                bus.send(m)
            raw.sendto(b"\xde\xad\xbe\xef not msgpack", (GROUP, CAN_PORT))
            sent[0] += len(junk) + 1
            time.sleep(0.002)
        raw.close()
        bus.shutdown()

    th = threading.Thread(target=inject, daemon=True)
    th.start()
    try:
        plant, _, rep = run_lockstep(procs, tmp_path, 10.0, "--currents", "off")
    finally:
        stop.set()
        th.join(5)
    assert sent[0] > 500
    assert rep["bad"] > 100 and rep["steps"] == 1000
    ref = simulate(ParamSet({"CUR_MODEL": 0}), 10.0)
    d = np.linalg.norm(positions(plant) - ref.eta[:, :3], axis=1)
    assert float(np.sqrt(np.mean(d**2))) <= 1e-3
    ap_out = procs[0].output
    assert "bad frames ignored" in ap_out and "Traceback" not in ap_out


def test_autopilot_answers_each_sample_and_refuses_bad_ones(procs: list[Proc]) -> None:
    # The test is the navigation source (node 20). At rest on the reference (hold: e = e_dot =
    # s = 0) the ANTSMC's tau = M J^-1 (-f) = g(eta): at level attitude exactly
    # (0, 0, -(W - B), 0, 0, 0) = (0, 0, 9.56, 0, 0, 0) N, which the mixer turns into thrusts.
    # The test plays the navigation source only: with no ESCs on the bus the ESC failsafe
    # (disarm by default) would stop the vehicle 0.1 s after arming, so it only warns here.
    ap = autopilot(procs, "--arm-on-start", "--trajectory", "hold", "--set", "FS_ESC_ACTION=1")
    geom = config.thruster_geometry(ParamSet())
    expected = command_from_thrust(geom.B_inv @ np.array([0, 0, 9.56, 0, 0, 0]), 35.0)
    node = CanNode(open_bus(), {20})
    lat, lon = math.radians(25.6514), math.radians(-100.2895)
    try:
        def exchange(stamp_us: int, **fields: object) -> list[tuple[int, M.RawCommand]]:
            msg = M.GlobalNavigationSolution(stamp_us, lon, lat, -1.0, -1.0, **fields)
            tid = node.publish(msg, 20)
            got: list[tuple[int, M.RawCommand]] = []
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                got += [(r.transfer_id, r.message) for r in node.poll(0.05)
                        if isinstance(r.message, M.RawCommand)]
                if got:
                    break
            return [(t, m) for t, m in got if t == tid]

        answers = exchange(1_000_000)  # 1 m deep (height -1 m below the surface)
        assert len(answers) == 1
        assert answers[0][1].cmd == expected
        assert exchange(1_010_000)[0][1].cmd == expected  # still at rest: same answer
        assert exchange(1_020_000, orientation_xyzw=(math.nan, 0.0, 0.0, 1.0)) == []
        assert exchange(900_000) == []  # older than the last sample: out of order
        ap.wait_for("navigation sample rejected: non finite")
        ap.wait_for("navigation sample rejected: out of order")
    finally:
        node.close()


def test_socketcan_vcan0_when_available(procs: list[Proc], tmp_path: Path) -> None:
    if not Path("/sys/class/net/vcan0").exists():
        pytest.skip("no vcan0 here: Linux vcan is not available on this kernel "
                    "(modprobe vcan; ip link add vcan0 type vcan; ip link set up vcan0)")
    _, _, rep = run_lockstep(procs, tmp_path, 2.0, "--currents", "off",
                             common=("--can-interface", "socketcan", "--can-channel", "vcan0"))
    assert rep["steps"] == 200 and rep["misses"] == 0


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def test_stack_exits_non_zero_when_a_process_dies(procs: list[Proc]) -> None:
    stack = Proc("uuv-stack", "--arm-on-start")
    procs.append(stack)
    stack.wait_for("navigation healthy")
    kids = children(stack.p.pid)
    assert len(kids) == 2
    ap_pid = next(k for k in kids if "uuv-autopilot" in Path(f"/proc/{k}/cmdline").read_text())
    import os

    os.kill(ap_pid, signal.SIGKILL)
    assert stack.wait(20) != 0
    assert "uuv-autopilot exited unexpectedly" in stack.output
    for k in kids:
        assert not Path(f"/proc/{k}").exists() or "zombie" in Path(f"/proc/{k}/status").read_text()
