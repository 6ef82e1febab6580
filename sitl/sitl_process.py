"""The SITL process loop: plant + currents + simulated CAN nodes (navigation source, ESCs,
accessories).

Clock (docs/stack-and-can.md):

* lockstep (``speedup`` 0): publish the navigation sample of step k, then wait (wall clock, up
  to SITL_LS_TMO) for the RawCommand that answers it, and only then advance the plant. The
  answer is recognised by its transfer ID: the autopilot sends the RawCommand for a sample with
  the sample's transfer ID. On a timeout the ESCs hold their last command (their own timeout,
  in simulation time, still applies) and the miss is counted. Before the first answer the SITL
  waits for the autopilot, re-publishing the first sample.
* ESC status (ESC_STAT_HZ) goes out right after the navigation sample, while the autopilot
  computes its answer, so it stays off the lockstep round trip; it reports the commands in
  force before that answer.
* sensors (NAV_SOURCE 1 or SITL_SENSORS 1, sitl/sensor_bank.py): after each plant step, the
  IMU, magnetometer and depth samples of that step go out on CAN and the DVL's due reports
  over TCP, before the navigation sample of the step's end; likewise the optional position
  fixes (USBL, motion capture) over MAVLink UDP to the autopilot (sitl/position_fixes.py).
* paced (``speedup`` N > 0): step k is due at wall time k dt / N; commands heard meanwhile
  apply to the step, as on a real bus. N = 1 is real time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from autopilot.core.model import Vec
from autopilot.links.can_node import CanNode, Received
from autopilot.links.csv_log import NAN6, CsvLogWriter
from autopilot.links.dronecan.messages import (
    ArrayCommand,
    GlobalNavigationSolution,
    NodeStatus,
    RawCommand,
)
from autopilot.vehicle.param_registry import ParamSet
from sitl.accessory_sim import AccessoryBank
from sitl.esc_sim import EscBank
from sitl.nav_source import NavSource
from sitl.plant_runner import PlantRunner
from sitl.position_fixes import PositionFixes
from sitl.sensor_bank import SensorBank

START_RESEND = 0.2  # s wall: re-publish the first sample while waiting for the autopilot
SPIN = 0.002  # s wall: lockstep busy-polls this long for the answer before blocking


@dataclass
class SitlReport:
    sim_time: float = 0.0
    wall_time: float = 0.0
    steps: int = 0
    lockstep_misses: int = 0
    overruns: int = 0  # paced mode: steps that started late by more than one period
    esc_timeouts: int = 0
    autopilot_seen: bool = False

    @property
    def speed(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf


class SitlProcess:
    def __init__(self, params: ParamSet, node: CanNode, speedup: float, duration: float | None,
                 log: CsvLogWriter | None = None, start_timeout: float = 30.0,
                 say: Callable[[str], None] = print,
                 accessories: AccessoryBank | None = None,
                 sensors: Callable[[Callable[[Any], object]], SensorBank] | None = None,
                 eta0: Vec | None = None, fixes: PositionFixes | None = None) -> None:
        self.params = params
        self.node = node
        self.speedup = speedup
        self.duration = duration
        self.log = log
        self.start_timeout = start_timeout
        self.say = say
        self.plant = PlantRunner(params, eta0)
        self.nav = NavSource(params)
        self.escs = EscBank(params)
        self.accessories = accessories or AccessoryBank(params)
        self.acc_id = int(params["CAN_NODE_ACC"])
        self.nav_id = int(params["CAN_NODE_NAV"])
        self.esc_id = int(params["CAN_NODE_ESC"])
        self.ap_id = int(params["CAN_NODE_AP"])
        self.sensors = None if sensors is None else sensors(
            lambda m: self.node.publish(m, self.nav_id))
        self.fixes = fixes
        self.lockstep_timeout = params["SITL_LS_TMO"]
        self.status_every = max(1, round(1.0 / (params["ESC_STAT_HZ"] * self.plant.dt)))
        self.stop_requested = False
        self.report = SitlReport()
        self._answered_tid: int | None = None
        self._boot = time.monotonic()

    # -- messages ---------------------------------------------------------------------------
    def _handle(self, items: list[Received], t: float) -> None:
        for r in items:
            m = r.message
            if isinstance(m, RawCommand):
                if r.source != self.ap_id:
                    # a second autopilot (another stack on this channel?): its commands would
                    # silently fly this plant too; said once, counted, not applied
                    self.node.intruders.seen("autopilot", r.source, self.ap_id)
                    continue
                self.escs.command(m.cmd, t)
                self._answered_tid = r.transfer_id
                self.report.autopilot_seen = True
            elif isinstance(m, ArrayCommand):
                if r.source != self.ap_id:
                    self.node.intruders.seen("autopilot", r.source, self.ap_id)
                    continue
                self.accessories.command(m, t)
            elif isinstance(m, GlobalNavigationSolution):
                self.node.intruders.seen("navigation source", r.source, self.nav_id)
            elif isinstance(m, NodeStatus) and r.source == self.ap_id:
                self.report.autopilot_seen = True

    def _wait_answer(self, tid: int, t: float, deadline: float) -> bool:
        spin_until = time.monotonic() + SPIN
        while True:
            if self._answered_tid == tid:
                self._answered_tid = None
                return True
            now = time.monotonic()
            left = deadline - now
            if left <= 0 or self.stop_requested:
                return False
            # busy-poll briefly (the answer usually comes within a millisecond), then block
            self._handle(self.node.poll(0.0 if now < spin_until else left), t)

    def _publish_status(self, t: float) -> None:
        for st in self.escs.status(t):
            self.node.publish(st, self.esc_id)
        for acc in self.accessories.status():
            self.node.publish(acc, self.acc_id)

    def _node_status(self, wall: float) -> None:
        up = int(wall - self._boot)
        for nid in (self.nav_id, self.esc_id, self.acc_id):
            self.node.publish(NodeStatus(uptime_sec=up), nid)

    # -- main loop --------------------------------------------------------------------------
    def run(self) -> SitlReport:
        plant, dt = self.plant, self.plant.dt
        lockstep = self.speedup == 0
        n_steps = None if self.duration is None else int(round(self.duration / dt))
        wall0 = time.monotonic()
        next_node_status = wall0
        k = 0
        waiting_for_autopilot = lockstep
        while not self.stop_requested and (n_steps is None or k < n_steps):
            t = plant.t
            wall = time.monotonic()
            if wall >= next_node_status:
                self._node_status(wall)
                next_node_status += 1.0
                for line in self.node.intruders.take_news():
                    self.say(line)
            tid = self.node.publish(self.nav.solution(t, plant.eta, plant.nu), self.nav_id)
            if k % self.status_every == 0:
                # while the autopilot computes its answer: off the lockstep round trip
                self._publish_status(t)
            if waiting_for_autopilot:
                if not self._start_handshake(tid, t):
                    break
                waiting_for_autopilot = False
                wall0 = time.monotonic()  # the clock starts with the autopilot
            elif lockstep:
                if not self._wait_answer(tid, t, time.monotonic() + self.lockstep_timeout):
                    if self.stop_requested:
                        break
                    self.report.lockstep_misses += 1
            else:
                due = wall0 + (k + 1) * dt / self.speedup
                while (left := due - time.monotonic()) > 0 and not self.stop_requested:
                    self._handle(self.node.poll(left), t)
                while items := self.node.poll(0.0):  # everything heard by the due time
                    self._handle(items, t)
                if time.monotonic() - due > dt / self.speedup:
                    self.report.overruns += 1
            thrust = self.escs.thrust(t)
            if self.log is not None:
                self.log.write_row([t, *plant.eta.tolist(), *plant.nu.tolist(), *NAN6,
                                    *thrust, *NAN6, *NAN6,
                                    *plant.current_ned().tolist()])
            plant.step(thrust)
            if self.sensors is not None or self.fixes is not None:
                step = plant.last_step
                assert step is not None
                if self.sensors is not None:
                    self.sensors.after_step(step, thrust)
                if self.fixes is not None:
                    self.fixes.sample(t + dt, step.at)
                    self.fixes.send_due(t + dt)
            self.accessories.step(t, dt)
            k += 1
        self.report.wall_time = time.monotonic() - wall0
        self.report.sim_time = plant.t
        self.report.steps = k
        self.report.esc_timeouts = self.escs.timeouts
        return self.report

    def _start_handshake(self, tid: int, t: float) -> bool:
        """Lockstep start: re-publish the first sample until the autopilot answers one."""
        t_end = time.monotonic() + self.start_timeout
        said = False
        while not self.stop_requested:
            if self._wait_answer(tid, t, min(time.monotonic() + START_RESEND, t_end)):
                return True
            if time.monotonic() >= t_end:
                self.say(f"no autopilot answered within {self.start_timeout:g} s; "
                         "starting without one (every step will time out)")
                return True
            if not said:
                self.say("lockstep: waiting for the autopilot (node "
                         f"{self.ap_id}) to answer the first navigation sample")
                said = True
            tid = self.node.publish(self.nav.solution(t, self.plant.eta, self.plant.nu),
                                    self.nav_id)
        return False
