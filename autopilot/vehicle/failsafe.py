"""Failsafes: what the vehicle does when an input goes away or a limit is crossed.

Each failsafe has a name, fires once when its condition appears (a STATUSTEXT saying what and
what is done), stays active while the condition lasts and clears when it goes (another
STATUSTEXT). The action is taken when it fires, not repeated, so a pilot can take over; as in
ArduSub, a cleared failsafe does not restore the previous mode.

* navigation: no valid solution for FS_NAV_TMO (non-finite ones are refused, so they count
  as none) -> zero thrust and disarm; the positive buoyancy takes the vehicle up.
* GCS: a ground station was heard, then no heartbeat for FS_GCS_TIMEOUT -> FS_GCS_ENABLE.
* ESC: an ESC silent for FS_ESC_TMO, or its error count rising -> FS_ESC_ACTION.
* depth, tilt, fence: deeper than FS_DEPTH_MAX, roll or pitch beyond FS_TILT_MAX, further than
  FS_FENCE_R from the origin (0 = off) -> FS_LIM_ACTION.
* controller: a non-finite command, or K1 beyond FS_K1_MAX -> zero thrust and disarm: such a
  command never reaches the bus.
* estimator (NAV_SOURCE 1, 2; ``nav_health.py``): diverged (FS_NAV_THRESH), or no velocity
  aiding for FS_NAV_VEL_TMO in a mode that holds a position -> FS_NAV_ACTION; hold is ALT_HOLD
  when POSHOLD cannot be had, and a diverged attitude disarms whatever the action.

All are judged while armed only.
Actions: 1 warn only, 2 disarm (zero thrust first), 3 hold (POSHOLD), 4 surface (SURFACE).
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.vehicle.param_registry import ParamSet

WARN, DISARM, HOLD, SURFACE = 1, 2, 3, 4
ACTION_NAMES = {WARN: "warning only", DISARM: "disarming", HOLD: "holding position",
                SURFACE: "surfacing"}


@dataclass(frozen=True)
class FailsafeSettings:
    nav_timeout: float
    gcs_action: int  # 0 = disabled
    gcs_timeout: float
    esc_timeout: float
    esc_action: int
    depth_max: float  # m, 0 = off
    tilt_max: float  # rad, 0 = off
    fence_radius: float  # m, 0 = off
    limit_action: int
    k1_max: float
    nav_action: int
    nav_thresh: float  # 0 = off
    nav_velocity_timeout: float  # s, 0 = off

    @classmethod
    def from_params(cls, p: ParamSet) -> FailsafeSettings:
        import math

        return cls(p["FS_NAV_TMO"], int(p["FS_GCS_ENABLE"]), p["FS_GCS_TIMEOUT"],
                   p["FS_ESC_TMO"], int(p["FS_ESC_ACTION"]), p["FS_DEPTH_MAX"],
                   math.radians(p["FS_TILT_MAX"]), p["FS_FENCE_R"], int(p["FS_LIM_ACTION"]),
                   p["FS_K1_MAX"], int(p["FS_NAV_ACTION"]), p["FS_NAV_THRESH"],
                   p["FS_NAV_VEL_TMO"])


def parameter_problems(p: ParamSet) -> list[str]:
    """Combinations the registry's per-value ranges cannot catch (an arming check)."""
    out = []
    for ax in ("X", "Y", "Z", "PHI", "THETA", "PSI"):
        if p[f"ASMC_K10_{ax}"] < p[f"ASMC_KMIN_{ax}"]:
            out.append(f"ASMC_K10_{ax} {p[f'ASMC_K10_{ax}']:g} is below ASMC_KMIN_{ax} "
                       f"{p[f'ASMC_KMIN_{ax}']:g}")
        if p[f"ASMC_K10_{ax}"] > p["FS_K1_MAX"]:
            out.append(f"ASMC_K10_{ax} is above FS_K1_MAX")
    if p["GUID_CUR_HDG"] == 1 and p["ASMC_DOB_W"] <= 0:
        out.append("GUID_CUR_HDG 1 needs the disturbance observer (ASMC_DOB_W > 0)")
    if p["SURF_DEPTH"] >= p["FS_DEPTH_MAX"] > 0:
        out.append("FS_DEPTH_MAX is not deeper than SURF_DEPTH")
    return out
