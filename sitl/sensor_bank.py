"""The SITL's navigation sensors, sampled from the plant's true motion and published.

After each plant step [t_k, t_k + dt) the bank samples every sensor whose instants n / rate
fall in (t_k, t_k + dt], from the motion interpolated over the step (sitl/truth.py), and
publishes them at once: on CAN from the navigation node (CAN_NODE_NAV) the IMU
(ahrs.RawIMU, with its time of validity), the magnetometer (ahrs.MagneticFieldStrength2) and
the depth sensor (air_data.StaticPressure + StaticTemperature); the DVL's reports over its
TCP JSON API (sitl/dvl_server.py) once their transmission time has come. So in lockstep the
samples of a step reach the autopilot before the navigation solution of its end.

On when NAV_SOURCE is 1 or 2 (the onboard estimator: IMU, magnetometer and depth in both) or
SITL_SENSORS is 1 (``enabled``). In process (``uuv-sim``, no I/O: sitl/onboard_nav.py) the
DVL's lines go to a ``DvlSink`` instead of the TCP server.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

from autopilot.vehicle.param_registry import ParamSet
from sitl.baro_sim import BaroSim
from sitl.dvl_server import DvlServer
from sitl.dvl_sim import DvlSim
from sitl.imu_sim import ImuSim
from sitl.mag_sim import MagSim
from sitl.truth import Schedule, StepMotion

DR_RATE = 5.0  # Hz, the A50's dead-reckoning report ("expected update rate is 5 Hz")


class DvlSink:
    """The DVL server's place in process: each report, as the JSON line the A50 sends, to a
    function (no socket, no commands)."""

    port = 0
    connections = 0
    commands = 0

    def __init__(self, sink: Callable[[str], object]) -> None:
        self.sink = sink

    def broadcast(self, report: dict[str, Any]) -> None:
        self.sink(json.dumps(report))

    def service(self) -> None:
        pass

    def close(self) -> None:
        pass


def enabled(params: ParamSet) -> bool:
    return int(params["NAV_SOURCE"]) in (1, 2) or int(params["SITL_SENSORS"]) == 1


class SensorBank:
    def __init__(self, params: ParamSet, publish: Callable[[Any], object],
                 epoch_unix: float | None = None,
                 dvl_sink: Callable[[str], object] | None = None) -> None:
        self.publish = publish
        self.dt = params["SIM_DT"]
        self.imu = ImuSim(params)
        self.mag = MagSim(params)
        self.baro = BaroSim(params)
        self.dvl = DvlSim(params, time.time() if epoch_unix is None else epoch_unix)
        self.dvl_server: DvlServer | DvlSink = (
            DvlServer(self.dvl, int(params["DVL_PORT"])) if dvl_sink is None
            else DvlSink(dvl_sink))
        self._imu_at = Schedule(self.imu.rate)
        self._mag_at = Schedule(self.mag.rate)
        self._baro_at = Schedule(self.baro.rate)
        self._dr_at = Schedule(DR_RATE)
        self.published = {"imu": 0, "mag": 0, "baro": 0, "dvl": 0}

    def after_step(self, step: StepMotion, thrust: list[float]) -> None:
        """The plant went through ``step`` under ``thrust``."""
        t1 = step.t0 + step.dt
        for t in self._imu_at.due(t1):
            self.publish(self.imu.sample(step.mean_before(t, 1.0 / self.imu.rate)))
            self.published["imu"] += 1
        for t in self._mag_at.due(t1):
            self.publish(self.mag.sample(step.at(t), thrust))
            self.published["mag"] += 1
        for t in self._baro_at.due(t1):
            p, temp = self.baro.sample(step.at(t))
            self.publish(p)
            self.publish(temp)
            self.published["baro"] += 1
        dvl = self.dvl
        dvl.now = t1
        if dvl.config.acoustic_enabled:
            # pings at their own instants inside the step (not rounded to the plant's steps)
            while dvl.next_ping <= t1 + 1e-9:
                dvl.ping(step.at(max(dvl.next_ping, step.t0)))
        elif dvl.due(t1):  # a queued trigger_ping
            dvl.ping(step.at(t1))
        for report in self.dvl.ready(t1):
            self.dvl_server.broadcast(report)
            self.published["dvl"] += 1
        for t in self._dr_at.due(t1):
            self.dvl_server.broadcast(self.dvl.dead_reckoning(step.at(t)))
        self.dvl_server.service()

    def summary(self) -> str:
        c = self.dvl.counts
        return (f"IMU {self.published['imu']}, magnetometer {self.published['mag']}, pressure "
                f"{self.published['baro']}, DVL reports {self.published['dvl']} (pings "
                f"{c.pings}: valid {c.valid}, no lock {c.no_lock}, lost {c.lost}, (0,0,0) "
                f"faults {c.zero_faults}; clients {self.dvl_server.connections}, commands "
                f"{self.dvl_server.commands})")

    def close(self) -> None:
        self.dvl_server.close()
