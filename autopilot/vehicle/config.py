"""Build the core's frozen configuration objects from a ParamSet (STYLE 2: pushed in)."""

from __future__ import annotations

import math

import numpy as np

from autopilot.core import control, tilt_authority
from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.antsmc import AntsmcGains
from autopilot.core.current_heading import CurrentHeadingGains
from autopilot.core.currents import CurrentModel, CurrentParams
from autopilot.core.dynamics import N_MODEL, model_vector
from autopilot.core.model import VehicleModel
from autopilot.core.pid import PidGains
from autopilot.core.reference_model import ReferenceModelGains
from autopilot.vehicle.param_registry import ParamSet


def vehicle_model(p: ParamSet) -> VehicleModel:
    return VehicleModel(
        mass=p["MDL_MASS"],
        inertia=(p["MDL_IXX"], p["MDL_IYY"], p["MDL_IZZ"]),
        added_mass=(p["MDL_XUDOT"], p["MDL_YVDOT"], p["MDL_ZWDOT"],
                    p["MDL_KPDOT"], p["MDL_MQDOT"], p["MDL_NRDOT"]),
        lin_damping=(p["MDL_XU"], p["MDL_YV"], p["MDL_ZW"], p["MDL_KP"], p["MDL_MQ"], p["MDL_NR"]),
        quad_damping=(p["MDL_XUU"], p["MDL_YVV"], p["MDL_ZWW"],
                      p["MDL_KPP"], p["MDL_MQQ"], p["MDL_NRR"]),
        weight=p["MDL_WEIGHT"],
        buoyancy=p["MDL_BUOY"],
        r_bz=p["MDL_RBZ"],
        height=p["MDL_HEIGHT"],
        free_surface=bool(p["MDL_FREESURF"]),
    )


def thruster_geometry(p: ParamSet) -> ThrusterGeometry:
    return ThrusterGeometry(
        delta=math.radians(p["THR_DELTA"]),
        alpha=math.radians(p["THR_ALPHA"]),
        gamma=math.radians(p["THR_GAMMA"]),
        r_hx=p["THR_RHX"],
        r_hy=p["THR_RHY"],
        r_hz=p["THR_RHZ"],
        r_vy=p["THR_RVY"],
        thrust_max=p["THR_MAX"],
    )


def antsmc_gains(p: ParamSet) -> AntsmcGains:
    def a(prefix: str) -> np.ndarray:
        return np.array(p.axes(prefix))

    return AntsmcGains(
        alpha=a("ASMC_ALPHA"), beta=a("ASMC_BETA"), K2=a("ASMC_K2"), k_alpha=a("ASMC_KA"),
        mu=a("ASMC_MU"), K_min=a("ASMC_KMIN"), K1_0=a("ASMC_K10"),
        saturation_aware=p["ASMC_ADAPT"] == 1, leak=p["ASMC_LEAK"],
    )


def pid_gains(p: ParamSet) -> PidGains:
    return PidGains(Kp=np.array(p.axes("PID_KP")), Ki=np.array(p.axes("PID_KI")),
                    Kd=np.array(p.axes("PID_KD")))


def current_params(p: ParamSet) -> CurrentParams:
    return CurrentParams(
        model=CurrentModel(int(p["CUR_MODEL"])), mu=p["CUR_MU"], kappa=p["CUR_KAPPA"],
        sigma=p["CUR_SIGMA"], alpha_c=p["CUR_ALPHA"], beta_c=p["CUR_BETA"],
    )


def reference_model_gains(p: ParamSet) -> ReferenceModelGains:
    lin, ang = [0, 1, 2], [3, 4, 5]

    def per_axis(a: float, b: float) -> np.ndarray:
        out = np.empty(6)
        out[lin], out[ang] = a, b
        return out

    return ReferenceModelGains(
        omega=per_axis(p["REF_W_LIN"], p["REF_W_ANG"]),
        zeta=per_axis(p["REF_ZETA"], p["REF_ZETA"]),
        v_max=per_axis(p["REF_VMAX"], p["REF_WMAX"]),
        a_max=per_axis(p["REF_AMAX"], p["REF_DWMAX"]),
    )


def current_heading_gains(p: ParamSet) -> CurrentHeadingGains:
    return CurrentHeadingGains(omega=p["GUID_CUR_W"], tau_f=p["GUID_CUR_TAU"],
                               f_min=p["GUID_CUR_FMIN"], r_max=p["REF_WMAX"])


CONTROLLER_KINDS = {"antsmc": control.ANTSMC, "pid": control.PID}


def control_vector(p: ParamSet, controller: str = "antsmc") -> np.ndarray:
    """The configuration vector P of the compiled control step (``autopilot.core.control``)."""
    if controller not in CONTROLLER_KINDS:
        raise ValueError(f"unknown controller {controller!r} (known: "
                         f"{', '.join(CONTROLLER_KINDS)})")
    P = np.zeros(control.N_P)
    P[:N_MODEL] = model_vector(vehicle_model(p))
    P[control.KIND] = CONTROLLER_KINDS[controller]
    P[control.SAT_AWARE] = 1.0 if p["ASMC_ADAPT"] == 1 else 0.0
    P[control.LEAK] = p["ASMC_LEAK"]
    P[control.DOB_W] = max(0.0, p["ASMC_DOB_W"])
    P[control.ALLOC] = int(p["THR_ALLOC"])
    P[control.THR_MAX] = p["THR_MAX"]
    P[control.CUR_HDG] = 1.0 if p["GUID_CUR_HDG"] == 1 else 0.0
    h = current_heading_gains(p)
    P[control.HDG_GAINS:control.HDG_GAINS + 4] = (h.omega, h.tau_f, h.f_min, h.r_max)
    P[control.WEIGHTS:control.WEIGHTS + 6] = p.axes("THR_W")
    P[control.KP:control.KP + 6] = p.axes("PID_KP")
    P[control.KI:control.KI + 6] = p.axes("PID_KI")
    P[control.KD:control.KD + 6] = p.axes("PID_KD")
    P[control.TILT:control.TILT + tilt_authority.N_PARAMS] = tilt_vector(p)
    P[control.TILT_ALLOWED] = 1.0  # the vehicle withdraws it where the attitude is given
    return P


def tilt_vector(p: ParamSet) -> np.ndarray:
    """The tilt authority's parameters (``tilt_authority.ENABLE``...), SI units."""
    return np.array([1.0 if p["ATT_TILT_ENABLE"] == 1 else 0.0, math.radians(p["ATT_TILT_MAX"]),
                     math.radians(p["ATT_TILT_RATE"]), math.radians(p["ATT_TILT_ACC"]),
                     p["ATT_TILT_W"], p["ATT_TILT_MARG"], p["ATT_TILT_REG"],
                     p["ATT_TILT_WM"], p["ATT_TILT_WALL"], math.radians(p["ATT_TILT_PMAX"])])
