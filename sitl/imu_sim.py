"""Simulated IMU: gyro and accelerometer in body FRD -> uavcan.equipment.ahrs.RawIMU.

Each axis: measurement = truth + bias + white noise, bias = turn-on bias (drawn once, standard
deviation IMU_*_BIAS) + a random walk (IMU_*_BRW). White noise per sample has the standard
deviation NSD sqrt(rate), the discrete equivalent of a density NSD (Kalibr's convention); the
walk's step per sample is BRW / sqrt(rate). Defaults: ICM-42688-P-class, docs/sensors.md.

The sensor bank samples it with the interval's mean motion (``StepMotion.mean_before``), as
a real IMU integrates over its interval. The message carries the sample's time of validity
(timestamp, simulation us), the values as float16 ``*_latest`` and, precisely, as float32
integrals over the sample interval 1 / rate.
No covariance: 47 bytes + CRC are 7 classic CAN frames, with the 6-element diagonal 9; at
200 Hz that is 1400 instead of 1800 frames/s (about 18 % of a 1 Mbit/s bus instead of 23 %),
and in SITL every frame is a datagram (35 us of kernel time each, measured). The noise
figures are parameters the estimator knows (``covariance`` keeps them for tests and logs).
"""

from __future__ import annotations

import math

from autopilot.core.model import Vec
from autopilot.links.dronecan.messages import RawImu
from autopilot.vehicle.param_registry import ParamSet
from sitl.truth import Motion, seeded_rng


def _f3(v: Vec) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


class ImuSim:
    def __init__(self, params: ParamSet) -> None:
        self.rate = params["IMU_RATE"]
        self.g = params["MDL_WEIGHT"] / params["MDL_MASS"]
        self.rng = seeded_rng(params["IMU_SEED"], params["SIM_SEED"], 1)
        rt = math.sqrt(self.rate)
        self.sd_gyro = params["IMU_GYR_NSD"] * rt
        self.sd_acc = params["IMU_ACC_NSD"] * rt
        self.walk_gyro = params["IMU_GYR_BRW"] / rt
        self.walk_acc = params["IMU_ACC_BRW"] / rt
        self.bias_gyro = params["IMU_GYR_BIAS"] * self.rng.standard_normal(3)
        self.bias_acc = params["IMU_ACC_BIAS"] * self.rng.standard_normal(3)
        var = [self.sd_gyro**2] * 3 + [self.sd_acc**2] * 3
        self.covariance = tuple(var)
        self.samples = 0

    def sample(self, m: Motion) -> RawImu:
        n = self.rng.standard_normal(12)
        gyro = m.nu[3:] + self.bias_gyro + self.sd_gyro * n[:3]
        acc = m.specific_force(self.g) + self.bias_acc + self.sd_acc * n[3:6]
        self.bias_gyro = self.bias_gyro + self.walk_gyro * n[6:9]
        self.bias_acc = self.bias_acc + self.walk_acc * n[9:]
        dt = 1.0 / self.rate
        self.samples += 1
        return RawImu(
            timestamp_us=int(round(m.t * 1e6)), integration_interval=dt,
            rate_gyro_latest=_f3(gyro), rate_gyro_integral=_f3(gyro * dt),
            accelerometer_latest=_f3(acc), accelerometer_integral=_f3(acc * dt))

    def biases(self) -> tuple[Vec, Vec]:
        """The current gyro and accelerometer biases (truth, for logs and tests)."""
        return self.bias_gyro.copy(), self.bias_acc.copy()

