"""Stacks on different virtual CAN channels of one host never hear each other (issue 14,
part 2), and a node that takes a role already taken on the bus is said once and counted.

The premise, checked first: python-can's ``udp_multicast`` binds the wildcard address, and on
Linux such a socket hears every group joined on its port by any socket of the host."""

from __future__ import annotations

import math
import re
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from autopilot.links.can_bus import open_bus
from autopilot.links.can_frames import UdpMulticastIO, frame_io
from autopilot.links.can_node import CanNode
from autopilot.links.csv_log import read_csv
from autopilot.links.dronecan import messages as M
from autopilot.vehicle.param_registry import ParamSet
from sitl.simulation import simulate
from tests.mavclient import free_udp_port
from tests.processes import Proc

A, B = "ff01::7575:7701", "ff01::7575:7702"  # the report's two channels, one port (43113)


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    started: list[Proc] = []
    yield started
    for p in started:
        try:
            p.stop()  # SIGTERM: uuv-stack stops its two children
        except Exception:
            p.kill()


def frames_heard(io, timeout: float = 0.2) -> int:
    n = 0
    while io.recv(timeout) is not None:
        n += 1
        timeout = 0.05
    return n


def test_a_stock_wildcard_socket_hears_other_channels_ours_does_not() -> None:
    sender = open_bus(channel=A)
    stock = open_bus(channel=B)  # its socket as python-can leaves it
    ours = open_bus(channel=B)
    try:
        io_ours = frame_io(ours)
        assert isinstance(io_ours, UdpMulticastIO) and not io_ours.check_destination
        tx = frame_io(sender)
        for i in range(5):
            tx.send(0x1000 + i, bytes([i]), fd=False)
        time.sleep(0.05)
        heard_stock = 0
        while stock.recv(0.1) is not None:
            heard_stock += 1
        assert heard_stock == 5  # the defect: channel B's stock socket hears channel A
        assert frames_heard(io_ours) == 0 and io_ours.foreign == 0
    finally:
        for bus in (sender, stock, ours):
            bus.shutdown()


def test_same_channel_still_interoperates_with_a_stock_python_can_bus() -> None:
    import can

    stock = open_bus(channel=A)
    ours = open_bus(channel=A)
    try:
        io = frame_io(ours)
        stock.send(can.Message(arbitration_id=0x1234, data=b"\x01\x02", is_extended_id=True))
        f = io.recv(1.0)
        assert f is not None and (f.can_id, f.data) == (0x1234, b"\x01\x02")
        io.send(0x4321, b"\x03", fd=False)
        msg = stock.recv(1.0)
        if msg is not None and msg.arbitration_id == 0x1234:
            msg = stock.recv(1.0)  # the stock bus hears its own frame first
        assert msg is not None and (msg.arbitration_id, bytes(msg.data)) == (0x4321, b"\x03")
    finally:
        stock.shutdown()
        ours.shutdown()


def test_where_the_kernel_cannot_filter_foreign_datagrams_are_dropped_and_counted() -> None:
    """An old kernel (no IPV6_MULTICAST_ALL) is played by turning the option back on; the
    destination check (IPV6_PKTINFO) then drops every datagram of channel A on channel B."""
    import socket

    sender = open_bus(channel=A)
    ours = open_bus(channel=B)
    peer_b = open_bus(channel=B)
    try:
        io = UdpMulticastIO(ours, check_destination=True)
        io.sock.setsockopt(socket.IPPROTO_IPV6, 29, 1)  # IPV6_MULTICAST_ALL back on
        tx_a, tx_b = frame_io(sender), frame_io(peer_b)
        for i in range(7):
            tx_a.send(0x100 + i, b"a", fd=False)
        tx_b.send(0x200, b"b", fd=False)
        time.sleep(0.05)
        f = io.recv(1.0)
        assert f is not None and (f.can_id, f.data) == (0x200, b"b")
        assert io.foreign == 7
    finally:
        for bus in (sender, ours, peer_b):
            bus.shutdown()


def stack_run(procs: list[Proc], tmp: Path, channel: str) -> Proc:
    p = Proc("uuv-stack", "--speedup", "0", "--duration", "30", "--currents", "off",
             "--arm-on-start", "--trajectory", "paper-helix", "--can-channel", channel,
             "--log-dir", str(tmp), "--state-dir", str(tmp / "state"),
             "--mavlink", f"udpout:127.0.0.1:{free_udp_port()}")
    procs.append(p)
    return p


def test_two_stacks_on_one_host_are_isolated(procs: list[Proc], tmp_path: Path, figure) -> None:
    """Two lockstep stacks at once, on channels A and B of the same port: each flies exactly
    its own run (the in-process run to within 1 mm, the bound of the stack's own
    reproduction test), and neither process sees a foreign frame or a second node."""
    runs = {ch: stack_run(procs, tmp_path / ch.replace(":", "_"), ch) for ch in (A, B)}
    ref = simulate(ParamSet({"CUR_MODEL": 0}), 30.0)
    worst = {}
    for ch, p in runs.items():
        assert p.wait(180) == 0, p.output
        log = read_csv(tmp_path / ch.replace(":", "_") / "sitl.csv")
        assert log["t"].size == 3000
        d = np.linalg.norm(np.column_stack([log["x"], log["y"], log["z"]]) - ref.eta[:, :3],
                           axis=1)
        worst[ch] = float(d.max())
        assert worst[ch] <= 1e-3, (ch, worst[ch])
        lines = [ln for ln in p.lines if "CAN isolation:" in ln]
        assert len(lines) == 2, p.output  # the SITL's and the autopilot's
        for ln in lines:
            assert "foreign-channel frames 0, nodes in our roles none" in ln, ln
        assert "a second" not in p.output and "another node" not in p.output
        assert "lockstep misses 0" in p.output
    figure("two lockstep stacks at once on " + " and ".join(worst) + ": max position "
           "difference from the in-process run " + ", ".join(f"{v * 1e3:.3f} mm" for v in
                                                           worst.values())
           + "; foreign frames 0, second nodes 0")


def test_a_second_navigation_source_and_a_second_autopilot_are_said_once_and_counted(
        procs: list[Proc]) -> None:
    """On a private channel: the autopilot hears navigation solutions from node 40 (its
    source is node 20) and RawCommands from node 30 (it is node 10); each is said once, with
    its node ID, and counted in the stop summary."""
    ch = "ff01::7575:7703"
    ap = Proc("uuv-autopilot", "--can-channel", ch, "--no-mavlink", "--param-file", "none",
              "--mission-file", "none")
    procs.append(ap)
    ap.wait_for("uuv-autopilot: node 10")
    node = CanNode(open_bus(channel=ch), {40, 30})
    lat, lon = math.radians(25.6514), math.radians(-100.2895)
    try:
        for k in range(8):
            node.publish(M.GlobalNavigationSolution(1_000_000 + 10_000 * k, lon, lat, -1.0,
                                                    -1.0), 40)
            node.publish(M.RawCommand((0,) * 6), 30)
            time.sleep(0.02)
        ap.wait_for("second navigation source, node 40 (expected node 20)")
        ap.wait_for("second autopilot, node 30 (expected node 10)")
    finally:
        node.close()
    assert ap.stop() == 0
    out = ap.output
    assert out.count("second navigation source, node 40") == 1  # said once
    assert out.count("second autopilot, node 30") == 1
    m = re.search(r"nodes in our roles (.*)", out)
    assert m is not None and m.group(1) == "autopilot node 30: 8, navigation source node 40: 8"
