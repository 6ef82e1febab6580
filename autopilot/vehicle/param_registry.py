"""The parameter registry: one schema per parameter (STYLE 3).

Every parameter has a name of at most 16 characters with a group prefix, a default, an
inclusive range, a unit and a description. Values are float (they travel as MAVLink REAL32);
enumerations list their values. The same table backs ``params/*.parm`` files, the MAVLink
parameter protocol and the generated reference in ``params/README.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

from autopilot.vehicle.button_functions import DEFAULTS as BUTTON_DEFAULTS
from autopilot.vehicle.button_functions import N_BUTTONS
from autopilot.vehicle.button_functions import NAMES as BUTTON_NAMES

AXES = ("X", "Y", "Z", "PHI", "THETA", "PSI")
GROUPS = {
    "MDL": "vehicle model, Table 1 of the paper",
    "THR": "thruster geometry and limits, eq. (10)",
    "ASMC": "ANTSMC gains, section 4.1 (ERRATA 9, 10, 14)",
    "PID": "computed-torque PID baseline",
    "CUR": "water current model, eqs. (16)-(18) (ERRATA 8)",
    "SIM": "simulation settings",
    "NAV": "navigation source: local origin and simulated sensor noise",
    "EKF": "onboard estimator (NAV_SOURCE 1, 2): process noise beyond the sensors' datasheets",
    "ESC": "electronic speed controllers (simulated in SITL)",
    "CAN": "DroneCAN node IDs",
    "FS": "failsafes: health timeouts, GCS loss, ESCs, limits, controller sanity",
    "SITL": "SITL process clock",
    "SYSID": "MAVLink identity",
    "MAV": "MAVLink: which system is the operator's ground station",
    "GUID": "GUIDED mode setpoints and the current-aware heading",
    "ATT": "tilt authority: roll and pitch as actuators under saturation (issue 18)",
    "REF": "reference model for setpoint steps (Fossen 2011, section 12.1.1)",
    "SURF": "SURFACE mode",
    "MAN": "pilot input (MANUAL_CONTROL) in MANUAL, STABILIZE, ALT_HOLD, POSHOLD",
    "PILOT": "pilot speeds in ALT_HOLD and POSHOLD (ArduSub's PILOT_SPEED_UP/_DN)",
    "ACRO": "ACRO mode: body rates at full stick",
    "JS": "joystick (MANUAL_CONTROL): pilot gain steps and lights steps (ArduSub's JS_*)",
    "BTN": "joystick buttons: ArduSub's function numbers, plain and with shift",
    "SERVO": "accessory outputs 7-16 on the CAN bus (actuator.ArrayCommand): function and range",
    "MNT": "camera tilt mount on a servo output",
    "GRIP": "gripper on a servo output (DO_GRIPPER)",
    "RELAY": "relays: DroneCAN actuator IDs switched 0 / 1 (DO_SET_RELAY)",
    "MIS": "missions (AUTO): leg speed and acceleration, acceptance, heading, item 0",
    "IMU": "SITL: simulated IMU, ICM-42688-P-class MEMS (docs/sensors.md)",
    "MAG": "magnetometer: the site's Earth field; SITL: LIS3MDL-class sensor, hard iron, "
           "thruster interference",
    "BARO": "depth (pressure) sensor: water density and surface pressure; SITL: "
            "Bar30-class (MS5837-30BA)",
    "DVL": "DVL: Water Linked DVL-A50 over TCP JSON; SITL: its bottom lock and faults",
    "USBL": "SITL: USBL-style position fixes to the autopilot over MAVLink",
    "MOCAP": "SITL: motion capture as MAVLink ODOMETRY",
}
# Groups the SITL alone uses: not served by the autopilot's MAVLink parameter protocol.
SITL_GROUPS = frozenset({"SIM", "CUR", "ESC", "SITL", "USBL", "MOCAP"})
SITL_ONLY = frozenset({"NAV_NOISE_POS", "NAV_NOISE_ATT", "NAV_NOISE_VEL", "NAV_NOISE_RATE",
                       "MDL_FREESURF", "MDL_HEIGHT",
                       "IMU_SEED", "MAG_RATE", "MAG_NOISE",
                       "BARO_RATE", "BARO_NOISE", "BARO_RES", "BARO_TEMP",
                       "DVL_SEABED", "DVL_ALT_MIN", "DVL_ALT_MAX", "DVL_SURF_DEPTH",
                       "DVL_VEL_SD", "DVL_DELAY", "DVL_LOSS", "DVL_ZERO_RATE", "DVL_SEED"})
NAME_MAX = 16


class ParamError(ValueError):
    """A parameter name or value that the registry rejects."""


@dataclass(frozen=True)
class ParamDef:
    name: str
    default: float
    min: float
    max: float
    unit: str
    description: str
    values: Mapping[int, str] = field(default_factory=dict)  # enumerations

    @property
    def group(self) -> str:
        return self.name.split("_", 1)[0].rstrip("0123456789")  # BTN12_FUNCTION -> BTN

    @property
    def sitl_only(self) -> bool:
        return self.group in SITL_GROUPS or self.name in SITL_ONLY

    def check(self, value: float) -> float:
        """Return value as float if it is allowed, else raise ParamError naming the problem."""
        v = float(value)
        if not math.isfinite(v):
            raise ParamError(f"{self.name}: value {value!r} is not a finite number")
        if not self.min <= v <= self.max:
            raise ParamError(
                f"{self.name}: value {v:g} is out of range [{self.min:g}, {self.max:g}] {self.unit}"
            )
        if self.values and v not in self.values:
            allowed = ", ".join(f"{k}={n}" for k, n in self.values.items())
            raise ParamError(f"{self.name}: value {v:g} is not one of {allowed}")
        return v


def _p(name: str, default: float, lo: float, hi: float, unit: str, desc: str,
       values: Mapping[int, str] | None = None) -> ParamDef:
    return ParamDef(name, float(default), float(lo), float(hi), unit, desc, dict(values or {}))


def _axes(prefix: str, defaults: Iterable[float], lo: float, hi: float, unit: str | tuple[str, ...],
          desc: str) -> list[ParamDef]:
    units = unit if isinstance(unit, tuple) else (unit,) * 6
    return [_p(f"{prefix}_{ax}", d, lo, hi, u, f"{desc} ({ax.lower()})")
            for ax, d, u in zip(AXES, defaults, units, strict=True)]



SERVO_FUNCTIONS = {0: "disabled", 1: "RC pass-through", 7: "mount tilt", 28: "gripper",
                   **{50 + i: f"RC input {i}" for i in range(1, 17)}, 181: "lights 1",
                   182: "lights 2", **{183 + i: f"actuator {i}" for i in range(1, 7)}}
SERVO_FIRST, SERVO_LAST = 7, 16  # 1-6 are the thrusters (esc.RawCommand)
SERVO_DEFAULTS = {7: 181, 8: 7, 9: 182, 10: 28}  # lights 1, camera tilt, lights 2, gripper


def _buttons() -> list[ParamDef]:
    out = []
    for i in range(N_BUTTONS):
        fn, sfn = BUTTON_DEFAULTS.get(i, (0, 0))
        out.append(_p(f"BTN{i}_FUNCTION", fn, 0, 138, "-", f"button {i}: function",
                      BUTTON_NAMES))
        out.append(_p(f"BTN{i}_SFUNCTION", sfn, 0, 138, "-", f"button {i}: function with shift",
                      BUTTON_NAMES))
    return out


def _servos() -> list[ParamDef]:
    out = []
    for n in range(SERVO_FIRST, SERVO_LAST + 1):
        out += [_p(f"SERVO{n}_FUNCTION", SERVO_DEFAULTS.get(n, 0), 0, 189, "-",
                   f"output {n}: what drives it", SERVO_FUNCTIONS),
                _p(f"SERVO{n}_MIN", 1100, 800, 2200, "us", f"output {n}: lowest pulse"),
                _p(f"SERVO{n}_MAX", 1900, 800, 2200, "us", f"output {n}: highest pulse"),
                _p(f"SERVO{n}_TRIM", 1500, 800, 2200, "us", f"output {n}: centre pulse")]
    return out

_LIN = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")

NAV_SOURCES = {0: "INS: DroneCAN GlobalNavigationSolution (the paper's ideal state)",
               1: "onboard estimator on the vehicle's sensors (SITL publishes them)",
               2: "external odometry: MAVLink ODOMETRY (SITL: motion capture)"}


def _sensors() -> list[ParamDef]:
    """The navigation sensors (issue 16). Defaults and their sources: docs/sensors.md."""
    xyz = ("X", "Y", "Z")
    return [
        _p("NAV_SOURCE", 0, 0, 2, "-", "where the state the controller flies on comes from; "
           "switched only while disarmed", NAV_SOURCES),
        _p("SITL_SENSORS", 0, 0, 1, "-", "SITL: publish the simulated IMU, magnetometer, depth "
           "sensor and DVL", {0: "with NAV_SOURCE 1 only", 1: "always"}),
        # IMU: ICM-42688-P datasheet (TDK InvenSense): gyro noise 0.0028 deg/s/rtHz,
        # ZRO +-0.5 deg/s; accel noise 70 ug/rtHz, zero-g offset +-20 mg. Bias random walks
        # are not in datasheets: Allan-variance orders of consumer MEMS.
        # the filter's process noise (ArduPilot's EK3_ACC_P_NSE / EK3_GYRO_P_NSE): the
        # datasheet's white noise, which is all the SITL's IMU has (normalised errors of u, v,
        # w 0.97-1.07 over seeds 1-80; at 1.5 and 2 times, session 10's margin, 0.72-0.80:
        # docs/estimator.md, session 12). A vehicle with vibration
        # or scale-factor errors raises them.
        _p("EKF_ACC_NSE", 6.865e-4, 1e-4, 1.0, "m/s^2/rtHz",
           "accelerometer process noise density"),
        _p("EKF_GYR_NSE", 4.887e-5, 1e-5, 0.1, "rad/s/rtHz", "gyro process noise density"),
        _p("IMU_RATE", 200.0, 10.0, 1000.0, "Hz", "sample rate of ahrs.RawIMU"),
        _p("IMU_GYR_NSD", 4.887e-5, 0.0, 0.1, "rad/s/rtHz", "gyro white noise density "
           "(per sample: x sqrt(IMU_RATE))"),
        _p("IMU_GYR_BRW", 2e-5, 0.0, 0.1, "rad/s^2/rtHz", "gyro bias random walk"),
        _p("IMU_GYR_BIAS", 0.008727, 0.0, 1.0, "rad/s", "gyro turn-on bias, standard deviation "
           "per axis (drawn once per run)"),
        _p("IMU_ACC_NSD", 6.865e-4, 0.0, 1.0, "m/s^2/rtHz", "accelerometer white noise density"),
        _p("IMU_ACC_BRW", 2e-4, 0.0, 1.0, "m/s^3/rtHz", "accelerometer bias random walk"),
        _p("IMU_ACC_BIAS", 0.1961, 0.0, 10.0, "m/s^2", "accelerometer turn-on bias, standard "
           "deviation per axis (drawn once per run)"),
        _p("IMU_SEED", 0, 0, 2**24, "-", "noise seed of the IMU, magnetometer and depth "
           "sensor, a stream each (0: derived from SIM_SEED)"),
        # Earth field at the NAV_ORIGIN (Monterrey), World Magnetic Model, rounded
        _p("MAG_DEC", 4.0, -180.0, 180.0, "deg", "magnetic declination (east positive)"),
        _p("MAG_INC", 50.0, -90.0, 90.0, "deg", "magnetic inclination (down positive)"),
        _p("MAG_INTENS", 0.41, 0.01, 1.0, "gauss", "total Earth field intensity"),
        # LIS3MDL datasheet: RMS noise 3.2 mgauss (x, y) at +-4 gauss, ultra-high performance
        _p("MAG_RATE", 50.0, 1.0, 200.0, "Hz", "SITL: rate of ahrs.MagneticFieldStrength2"),
        _p("MAG_NOISE", 0.0032, 0.0, 1.0, "gauss", "SITL: white noise per axis, standard "
           "deviation"),
        *(_p(f"MAG_OFS_{a}", d, -2.0, 2.0, "gauss",
             f"hard-iron offset, body {a.lower()} (the calibration the autopilot removes; the "
             "SITL simulates it)")
          for a, d in zip(xyz, (0.02, -0.01, 0.015), strict=True)),
        *(_p(f"MAG_MOT_{a}", d, -0.1, 0.1, "gauss/A", "field of the thruster currents per "
             f"ampere of their sum, body {a.lower()} (ArduPilot's COMPASS_MOT with COMPASS_MOTCT "
             "2: the autopilot removes it with the ESCs' reported currents; the SITL "
             "simulates it)")
          for a, d in zip(xyz, (0.0005, 0.0003, 0.0008), strict=True)),
        # Bar30 (MS5837-30BA): 0.2 mbar RMS at OSR 8192, output in 0.1 mbar steps
        _p("BARO_RHO", 997.0, 900.0, 1100.0, "kg/m^3", "water density (fresh 997, sea 1025): "
           "depth = (p - BARO_P_ATM) / (rho g)"),
        _p("BARO_P_ATM", 101325.0, 50000.0, 120000.0, "Pa", "air pressure at the water surface"),
        *(_p(f"BARO_POS_{a}", 0.0, -5.0, 5.0, "m", f"pressure port position, body {a.lower()}")
          for a in xyz),
        _p("BARO_RATE", 25.0, 1.0, 200.0, "Hz", "SITL: rate of air_data.StaticPressure"),
        _p("BARO_NOISE", 20.0, 0.0, 10000.0, "Pa", "SITL: white noise, standard deviation"),
        _p("BARO_RES", 10.0, 0.0, 10000.0, "Pa", "SITL: quantisation step (0: none)"),
        _p("BARO_TEMP", 15.0, -5.0, 40.0, "degC", "SITL: water temperature (StaticTemperature)"),
        # Water Linked DVL-A50: 0.05 - 50 m range, 2 m/s max, TCP JSON on port 16171
        _p("DVL_PORT", 16171, 0, 65535, "-", "TCP port of the DVL's JSON API (the A50's 16171; "
           "SITL: 0 = any free port, printed at start)"),
        _p("DVL_SEABED", 30.0, 0.0, 10000.0, "m", "SITL: depth of the flat seabed below the "
           "surface"),
        _p("DVL_ALT_MIN", 0.05, 0.0, 100.0, "m", "SITL: lowest altitude with bottom lock"),
        _p("DVL_ALT_MAX", 50.0, 0.1, 1000.0, "m", "SITL: highest altitude with bottom lock"),
        _p("DVL_SURF_DEPTH", 0.3, 0.0, 100.0, "m", "SITL: shallower than this, no lock (surface "
           "echoes, aeration)"),
        _p("DVL_VEL_SD", 0.002, 0.0, 1.0, "m/s", "SITL: velocity noise per axis, standard "
           "deviation (reported in the covariance)"),
        _p("DVL_DELAY", 0.19, 0.0, 5.0, "s", "SITL: time of transmission - time of validity"),
        _p("DVL_LOSS", 0.02, 0.0, 1.0, "-", "SITL: probability of a ping without lock "
           "(velocity_valid false)"),
        _p("DVL_ZERO_RATE", 0.01, 0.0, 1.0, "-", "SITL: probability of the A50's fault, a "
           "report of velocity (0, 0, 0) marked valid"),
        _p("DVL_SEED", 0, 0, 2**24, "-", "SITL: noise seed (0: derived from SIM_SEED)"),
        _p("USBL_ENABLE", 0, 0, 2, "-", "position fixes sent to the autopilot",
           {0: "off", 1: "GPS_INPUT", 2: "GLOBAL_VISION_POSITION_ESTIMATE"}),
        _p("USBL_RATE", 1.0, 0.01, 50.0, "Hz", "fix rate"),
        _p("USBL_NOISE", 0.3, 0.0, 100.0, "m", "position noise per axis, standard deviation"),
        _p("USBL_DELAY", 0.5, 0.0, 10.0, "s", "time from the fix's validity to its sending"),
        _p("MOCAP_ENABLE", 0, 0, 1, "-", "ODOMETRY sent to the autopilot (also with "
           "NAV_SOURCE 2)", {0: "with NAV_SOURCE 2 only", 1: "always"}),
        _p("MOCAP_RATE", 50.0, 1.0, 500.0, "Hz", "ODOMETRY rate"),
        _p("MOCAP_POS_SD", 0.001, 0.0, 1.0, "m", "position noise per axis, standard deviation"),
        _p("MOCAP_ATT_SD", 0.002, 0.0, 1.0, "rad", "attitude noise per axis, standard "
           "deviation"),
        _p("MOCAP_DELAY", 0.01, 0.0, 1.0, "s", "time from the pose's validity to its sending"),
    ]

_DEFS: list[ParamDef] = [
    # --- vehicle model, Table 1 (ERRATA 1: added masses are magnitudes; ERRATA 3: signs as printed)
    _p("MDL_MASS", 24.0, 0.1, 1000.0, "kg", "rigid-body mass m"),
    _p("MDL_IXX", 0.9, 1e-4, 1000.0, "kg m^2", "moment of inertia about body x"),
    _p("MDL_IYY", 1.75, 1e-4, 1000.0, "kg m^2", "moment of inertia about body y"),
    _p("MDL_IZZ", 1.43, 1e-4, 1000.0, "kg m^2", "moment of inertia about body z"),
    _p("MDL_XUDOT", 16.8374, 0.0, 1000.0, "kg", "added mass |X_udot| (surge)"),
    _p("MDL_YVDOT", 20.2748, 0.0, 1000.0, "kg", "added mass |Y_vdot| (sway)"),
    _p("MDL_ZWDOT", 35.318, 0.0, 1000.0, "kg", "added mass |Z_wdot| (heave)"),
    _p("MDL_KPDOT", 0.2165, 0.0, 1000.0, "kg m^2", "added inertia |K_pdot| (roll)"),
    _p("MDL_MQDOT", 0.6869, 0.0, 1000.0, "kg m^2", "added inertia |M_qdot| (pitch)"),
    _p("MDL_NRDOT", 0.6157, 0.0, 1000.0, "kg m^2", "added inertia |N_rdot| (yaw)"),
    _p("MDL_XU", -0.3431, -1000.0, 1000.0, "N s/m", "linear damping X_u"),
    _p("MDL_YV", 0.0518, -1000.0, 1000.0, "N s/m", "linear damping Y_v"),
    _p("MDL_ZW", -0.5841, -1000.0, 1000.0, "N s/m", "linear damping Z_w"),
    _p("MDL_KP", 0.0064, -1000.0, 1000.0, "N m s", "linear damping K_p"),
    _p("MDL_MQ", 0.04, -1000.0, 1000.0, "N m s", "linear damping M_q"),
    _p("MDL_NR", -0.1063, -1000.0, 1000.0, "N m s", "linear damping N_r"),
    _p("MDL_XUU", -111.7397, -10000.0, 0.0, "N s^2/m^2", "quadratic damping X_|u|u"),
    _p("MDL_YVV", -44.4058, -10000.0, 0.0, "N s^2/m^2", "quadratic damping Y_|v|v"),
    _p("MDL_ZWW", -157.1951, -10000.0, 0.0, "N s^2/m^2", "quadratic damping Z_|w|w"),
    _p("MDL_KPP", -0.4634, -10000.0, 0.0, "N m s^2", "quadratic damping K_|p|p"),
    _p("MDL_MQQ", -0.2902, -10000.0, 0.0, "N m s^2", "quadratic damping M_|q|q"),
    _p("MDL_NRR", -2.2897, -10000.0, 0.0, "N m s^2", "quadratic damping N_|r|r"),
    _p("MDL_WEIGHT", 235.44, 0.0, 100000.0, "N", "weight W"),
    _p("MDL_BUOY", 245.0, 0.0, 100000.0, "N", "buoyancy B"),
    _p("MDL_RBZ", -0.10726, -10.0, 10.0, "m", "centre of buoyancy below the centre of mass, r_b,z"),
    _p("MDL_HEIGHT", 0.36, 0.01, 10.0, "m", "hull height (Table 1): free-surface buoyancy loss"),
    _p("MDL_FREESURF", 1, 0, 1, "-", "plant free surface: buoyancy falls above z = 0",
       {0: "off (the paper's model)", 1: "on"}),
    # --- thrusters, eq. (10) (ERRATA 12)
    _p("THR_DELTA", 24.81, 0.0, 180.0, "deg", "horizontal thruster angle delta"),
    _p("THR_ALPHA", 75.92, 0.0, 180.0, "deg", "horizontal thruster angle alpha"),
    _p("THR_GAMMA", 105.0, 0.0, 180.0, "deg", "horizontal thruster angle gamma"),
    _p("THR_RHX", 0.1867, 0.0, 10.0, "m", "horizontal thruster lever arm r_hx"),
    _p("THR_RHY", 0.2347, 0.0, 10.0, "m", "horizontal thruster lever arm r_hy"),
    _p("THR_RHZ", 0.0175, 0.0, 10.0, "m", "horizontal thruster lever arm r_hz"),
    _p("THR_RVY", 0.2384, 0.0, 10.0, "m", "vertical thruster lever arm r_vy"),
    _p("THR_MAX", 35.0, 0.1, 1000.0, "N", "thrust limit of every thruster, |T_i| <= THR_MAX"),
    _p("THR_ALLOC", 0, 0, 2, "-", "allocation when a thrust exceeds THR_MAX", {
        0: "clip each thruster (the paper)", 1: "by priority: roll/pitch, depth/heading, x/y",
        2: "weighted least squares within the limits (THR_W_*)"}),
    *_axes("THR_W", (1.0,) * 6, 1e-6, 1e6, ("1/N^2",) * 3 + ("1/(N m)^2",) * 3,
           "weight of the wrench error, THR_ALLOC 2"),
    # --- ANTSMC, section 4.1 (ERRATA 14)
    *_axes("ASMC_ALPHA", (1.8, 1.8, 1.8, 1.0, 1.0, 1.0), 1e-3, 100.0, "s^beta",
           "sliding surface gain alpha, eq. (24)"),
    *_axes("ASMC_BETA", (1.5, 1.5, 1.5, 1.5, 1.4, 1.4), 1.001, 1.999, "-",
           "sliding surface exponent beta, 1 < beta < 2, eq. (24)"),
    *_axes("ASMC_K2", (0.8, 0.8, 0.3, 1.0, 1.0, 1.0), 1e-6, 1000.0, "1/s",
           "proportional reaching gain K2, eq. (27)"),
    *_axes("ASMC_KA", (0.1, 0.1, 0.1, 2.2, 0.3, 1.7), 1e-6, 1000.0, "1/s",
           "adaptation rate k_alpha, eq. (28)"),
    *_axes("ASMC_MU", (0.001,) * 6, 1e-9, 10.0, "m or rad",
           "sliding-loss threshold mu, eq. (28)"),
    *_axes("ASMC_KMIN", (0.01, 0.01, 0.01, 6.0, 1.2, 7.0), 1e-6, 1000.0, "-",
           "adaptive gain lower bound K_min, eq. (28)"),
    *_axes("ASMC_K10", (1.4, 0.01, 0.01, 6.0, 1.2, 7.0), 0.0, 1000.0, "-",
           "initial adaptive gain K1(0) (ERRATA 10)"),
    _p("ASMC_ADAPT", 0, 0, 1, "-", "adaptation law of K1", {
        0: "eq. (28) as printed", 1: "saturation-aware: frozen while tau is not met, leak"}),
    _p("ASMC_LEAK", 0.02, 0.0, 10.0, "1/s", "leak of K1 toward ASMC_K10 (saturation-aware "
       "law only)"),
    _p("ASMC_DOB_W", 0.0, 0.0, 100.0, "rad/s", "disturbance observer bandwidth: estimated "
       "current force fed forward (0: off, the paper)"),
    # --- PID baseline: closed-loop poles at -w triple, Kd = 3w, Kp = 3w^2, Ki = w^3
    #     (w = 1 rad/s for position, 2 rad/s for attitude)
    *_axes("PID_KP", (3.0, 3.0, 3.0, 12.0, 12.0, 12.0), 0.0, 1e4, "1/s^2",
           "computed-torque proportional gain"),
    *_axes("PID_KI", (1.0, 1.0, 1.0, 8.0, 8.0, 8.0), 0.0, 1e4, "1/s^3",
           "computed-torque integral gain"),
    *_axes("PID_KD", (3.0, 3.0, 3.0, 6.0, 6.0, 6.0), 0.0, 1e4, "1/s",
           "computed-torque derivative gain"),
    # --- water current, eqs. (16)-(18) (ERRATA 8)
    _p("CUR_MODEL", 2, 0, 2, "-", "water current model", {0: "off", 1: "constant", 2: "paper"}),
    _p("CUR_MU", 0.05, 0.0, 100.0, "1/s", "Gauss-Markov decay rate mu, eq. (16)"),
    _p("CUR_KAPPA", 0.5, -10.0, 10.0, "m/s", "mean current speed kappa, eq. (17)"),
    _p("CUR_SIGMA", 1.0, 0.0, 100.0, "m/s^2", "standard deviation of the white noise w_k"),
    _p("CUR_ALPHA", 0.2617, -math.pi, math.pi, "rad", "current direction angle alpha_c, eq. (18)"),
    _p("CUR_BETA", 0.6108, -math.pi, math.pi, "rad", "current direction angle beta_c, eq. (18)"),
    # --- simulation
    _p("SIM_DT", 0.01, 1e-4, 1.0, "s", "fixed integration and control step"),
    _p("SIM_INTEG", 0, 0, 1, "-", "plant integrator", {0: "euler", 1: "rk4"}),
    _p("SIM_SEED", 1, 0, 2**24, "-", "seed of the current noise generator (exact in REAL32)"),
    # --- navigation source (GlobalNavigationSolution); origin: Tecnologico de Monterrey
    _p("NAV_ORIGIN_LAT", 25.6514, -90.0, 90.0, "deg", "latitude of the local NED origin"),
    _p("NAV_ORIGIN_LON", -100.2895, -180.0, 180.0, "deg", "longitude of the local NED origin"),
    _p("NAV_ORIGIN_ALT", 0.0, -1000.0, 10000.0, "m", "height of the water surface (z = 0)"),
    _p("NAV_NOISE_POS", 0.0, 0.0, 100.0, "m", "SITL: position noise, standard deviation"),
    _p("NAV_NOISE_ATT", 0.0, 0.0, 1.0, "rad", "SITL: attitude noise, standard deviation"),
    _p("NAV_NOISE_VEL", 0.0, 0.0, 10.0, "m/s", "SITL: body velocity noise, standard deviation"),
    _p("NAV_NOISE_RATE", 0.0, 0.0, 10.0, "rad/s", "SITL: body rate noise, standard deviation"),
    # --- ESCs: thrust curve full scale is THR_MAX (autopilot/core/thrust_curve.py)
    _p("ESC_TIMEOUT", 0.25, 0.01, 10.0, "s", "SITL: an ESC without commands this long stops"),
    _p("ESC_STAT_HZ", 20.0, 1.0, 100.0, "Hz", "SITL: rate of esc.Status per ESC"),
    _p("ESC_RPM_MAX", 3500.0, 1.0, 100000.0, "rpm", "SITL: rpm at full thrust (T ~ rpm^2)"),
    _p("ESC_VOLT", 16.0, 0.0, 100.0, "V", "SITL: supply voltage reported"),
    _p("ESC_AMP_MAX", 20.0, 0.0, 1000.0, "A", "SITL: current at full thrust (I ~ T^1.5)"),
    # --- DroneCAN node IDs
    _p("CAN_NODE_AP", 10, 1, 127, "-", "node ID of the autopilot"),
    _p("CAN_NODE_NAV", 20, 1, 127, "-", "node ID of the navigation source"),
    _p("CAN_NODE_ESC", 21, 1, 127, "-", "node ID of the ESCs (esc_index tells them apart)"),
    _p("CAN_NODE_ACC", 22, 1, 127, "-", "node ID of the accessories (actuator.Status)"),
    # --- health timeouts (wall clock, see README "Time")
    _p("FS_NAV_TMO", 0.5, 0.01, 60.0, "s", "navigation missing this long: reported stale"),
    _p("FS_ESC_TMO", 1.0, 0.01, 60.0, "s", "ESC status missing this long: reported lost"),
    _p("FS_GCS_ENABLE", 1, 0, 4, "-", "ground-station heartbeat lost while armed (ArduSub "
       "FS_GCS_ENABLE)", {0: "disabled", 1: "warn only", 2: "disarm", 3: "hold (POSHOLD)",
                          4: "surface"}),
    _p("FS_GCS_TIMEOUT", 5.0, 0.1, 120.0, "s", "no ground-station heartbeat this long: GCS "
       "failsafe"),
    _p("FS_ESC_ACTION", 2, 1, 4, "-", "ESC status lost or an ESC reporting errors while armed",
       {1: "warn only", 2: "disarm", 3: "hold (POSHOLD)", 4: "surface"}),
    _p("FS_DEPTH_MAX", 0.0, 0.0, 1000.0, "m", "deeper than this: limit failsafe (0: off)"),
    _p("FS_TILT_MAX", 0.0, 0.0, 180.0, "deg", "roll or pitch beyond this: limit failsafe (0: "
       "off)"),
    _p("FS_FENCE_R", 0.0, 0.0, 1e6, "m", "horizontally further than this from the origin: "
       "limit failsafe (0: off)"),
    _p("FS_LIM_ACTION", 4, 1, 4, "-", "what the limit failsafes do", {
        1: "warn only", 2: "disarm", 3: "hold (POSHOLD)", 4: "surface"}),
    _p("FS_K1_MAX", 1000.0, 1.0, 1e6, "-", "adaptive gain K1 beyond this on any axis: "
       "controller failsafe (thrust zero, disarm)"),
    _p("FS_NAV_ACTION", 4, 1, 4, "-", "the onboard estimator failing while armed (NAV_SOURCE 1, "
       "2): diverged, or no velocity aiding past FS_NAV_VEL_TMO; hold falls back to ALT_HOLD "
       "without velocity, a diverged attitude disarms", {
           1: "warn only", 2: "disarm", 3: "hold (POSHOLD, else ALT_HOLD)", 4: "surface"}),
    _p("FS_NAV_THRESH", 0.8, 0.0, 10.0, "-", "estimator divergence: two of the velocity, "
       "horizontal position and compass innovation test ratios at or above this for 1 s "
       "(ArduSub FS_EKF_THRESH; 0: off)"),
    _p("FS_NAV_VEL_TMO", 30.0, 0.0, 3600.0, "s", "in POSHOLD, GUIDED or AUTO, no DVL or odometry "
       "velocity fused this long (dead reckoning; ArduCopter's FS_DR_TIMEOUT): estimator "
       "failsafe (0: off)"),
    # --- SITL clock
    _p("SITL_SRV_SLEW", 2.0, 0.01, 100.0, "1/s", "SITL: servo speed, unitless -1 ... 1 per second "
       "(full travel in 1 s at 2)"),
    _p("SITL_LS_TMO", 0.5, 0.001, 60.0, "s", "lockstep: wall-clock wait for a command per step"),
    # --- MAVLink identity
    _p("SYSID_THISMAV", 1, 1, 255, "-", "MAVLink system ID of this vehicle"),
    _p("MAV_GCS_SYSID", 255, 0, 255, "-", "system ID of the operator's ground station: its "
       "HEARTBEATs, of any type (a GCS, mavros), keep the GCS failsafe quiet; 0 = any "
       "MAV_TYPE_GCS heartbeat"),
    # --- GUIDED
    _p("GUID_TIMEOUT", 1.0, 0.05, 60.0, "s", "velocity/trajectory setpoint stream lost after this: "
       "hold the pose"),
    # --- current-aware heading (autopilot/core/current_heading.py)
    _p("GUID_TRAJ_TOL", 0.5, 0.01, 100.0, "m", "a position setpoint with velocity 0 farther "
       "than this from the reference is a target flown within the reference model's limits, "
       "not a step"),
    _p("GUID_CUR_HDG", 0, 0, 1, "-", "where the heading is free, turn surge along the current's "
       "force estimated by the observer (needs ASMC_DOB_W > 0)", {0: "off (the paper)",
                                                                   1: "on"}),
    _p("GUID_CUR_W", 0.3, 0.01, 5.0, "rad/s", "current-aware heading: filter natural frequency"),
    _p("GUID_CUR_TAU", 5.0, 0.01, 600.0, "s", "current-aware heading: time constant of the "
       "force estimate's low pass"),
    _p("GUID_CUR_FMIN", 5.0, 0.0, 1000.0, "N", "current-aware heading: below this estimated "
       "horizontal current force the heading is held"),
    # --- tilt authority (autopilot/core/tilt_authority.py, docs/tilt-authority.md)
    _p("ATT_TILT_ENABLE", 0, 0, 1, "-", "when the demand exceeds what level flight can deliver, "
       "tilt roll and pitch so the thrusters' wrench meets the force (a camera payload may "
       "forbid it; a mission may forbid it per leg with USER_1 items, docs/missions.md)",
       {0: "off (the paper)", 1: "on"}),
    _p("ATT_TILT_MAX", 30.0, 0.0, 60.0, "deg", "tilt authority: largest |roll| and |pitch| "
       "commanded"),
    _p("ATT_TILT_PMAX", 25.0, 0.0, 60.0, "deg", "tilt authority: largest |pitch| commanded "
       "(at most ATT_TILT_MAX; pitch authority is a quarter of roll's)"),
    _p("ATT_TILT_RATE", 20.0, 0.1, 180.0, "deg/s", "tilt authority: tilt rate limit"),
    _p("ATT_TILT_ACC", 40.0, 0.1, 1000.0, "deg/s^2", "tilt authority: tilt acceleration limit"),
    _p("ATT_TILT_W", 2.0, 0.01, 20.0, "rad/s", "tilt authority: bandwidth of the tilt filter"),
    _p("ATT_TILT_MARG", 0.8, 0.1, 1.0, "-", "tilt authority: share of THR_MAX above which a "
       "thrust counts as unmet (tilting starts before saturation)"),
    _p("ATT_TILT_REG", 0.01, 1e-6, 1e6, "1/rad^2", "tilt authority: weight of the pull back "
       "to the reference's roll and pitch"),
    _p("ATT_TILT_WM", 100.0, 1e-6, 1e6, "-", "tilt authority: weight of a tilt whose holding "
       "moment alone exceeds the thrust limit"),
    _p("ATT_TILT_WALL", 1000.0, 0.0, 1e6, "-", "tilt authority: the allocation's roll and pitch "
       "weights grow by this factor where the attitude predicted 0.6 s ahead is 5 degrees "
       "beyond ATT_TILT_MAX (quadratically)"),
    # --- reference model: w, zeta per group of axes, velocity and acceleration limits
    _p("REF_W_LIN", 0.6, 0.01, 10.0, "rad/s", "natural frequency, x, y, z"),
    _p("REF_W_ANG", 1.0, 0.01, 10.0, "rad/s", "natural frequency, roll, pitch, yaw"),
    _p("REF_ZETA", 1.0, 0.1, 5.0, "-", "relative damping"),
    _p("REF_VMAX", 0.5, 0.01, 5.0, "m/s", "velocity limit, x, y, z"),
    _p("REF_AMAX", 0.3, 0.01, 10.0, "m/s^2", "acceleration limit, x, y, z"),
    _p("REF_WMAX", 0.5, 0.01, 10.0, "rad/s", "angular rate limit"),
    _p("REF_DWMAX", 0.5, 0.01, 20.0, "rad/s^2", "angular acceleration limit"),
    # --- SURFACE
    _p("SURF_SPEED", 0.25, 0.01, 2.0, "m/s", "ascent speed in SURFACE"),
    _p("SURF_DEPTH", 0.05, 0.0, 10.0, "m", "surfaced when shallower: thrust off"),
    # --- pilot input
    _p("MAN_GAIN", 0.5, 0.0, 1.0, "-", "fraction of thrust authority at full stick"),
    _p("MAN_YAW_RATE", 0.5, 0.0, 5.0, "rad/s", "yaw rate at full stick (heading-holding modes)"),
    _p("MAN_TIMEOUT", 0.5, 0.05, 10.0, "s", "pilot input older than this is zero"),
    _p("MAN_DEADBAND", 0.1, 0.0, 0.5, "-", "sticks within this fraction of full are neutral "
       "(ALT_HOLD heave, POSHOLD)"),
    _p("MAN_EXPO", 0.0, 0.0, 0.9, "-", "stick expo: (1 - e) u + e u^3, finer near neutral, "
       "full at full stick"),
    _p("ACRO_RP_RATE", 0.5, 0.01, 5.0, "rad/s", "ACRO: roll and pitch rate at full stick"),
    _p("ACRO_Y_RATE", 0.5, 0.01, 5.0, "rad/s", "ACRO: yaw rate at full stick"),
    _p("JS_GAIN_DEFAULT", 1.0, 0.1, 1.0, "-", "pilot gain at start-up (x, y, z, r scale); "
       "ArduSub's is 0.5, here full stick is already MAN_GAIN's share of the authority"),
    _p("JS_GAIN_MAX", 1.0, 0.2, 1.0, "-", "highest pilot gain (gain_inc)"),
    _p("JS_GAIN_MIN", 0.25, 0.1, 0.8, "-", "lowest pilot gain (gain_dec)"),
    _p("JS_GAIN_STEPS", 4, 1, 10, "-", "pilot gain steps from JS_GAIN_MIN to JS_GAIN_MAX"),
    _p("JS_LIGHTS_STEPS", 8, 1, 10, "-", "brightness steps of lights buttons"),
    *_buttons(),
    _p("PILOT_SPEED_UP", 0.5, 0.01, 5.0, "m/s", "rising speed at full heave stick (ALT_HOLD, "
       "POSHOLD)"),
    _p("PILOT_SPEED_DN", 0.0, 0.0, 5.0, "m/s", "sinking speed at full heave stick; 0 = "
       "PILOT_SPEED_UP"),
    _p("PILOT_SPEED_XY", 0.5, 0.01, 5.0, "m/s", "horizontal speed at full forward or lateral "
       "stick (POSHOLD)"),
    # --- missions (AUTO)
    _p("MIS_SPEED", 0.5, 0.01, 3.0, "m/s", "cruise speed of mission legs (DO_CHANGE_SPEED "
       "changes it for the mission)"),
    _p("MIS_ACCEL", 0.2, 0.01, 5.0, "m/s^2", "peak acceleration of legs, also centripetal on "
       "circles"),
    _p("MIS_RADIUS", 0.3, 0.01, 100.0, "m", "acceptance radius of items that give none"),
    _p("MIS_YAW_MODE", 0, 0, 1, "-", "heading on legs without a yaw of their own",
       {0: "hold the heading", 1: "face along the track"}),
    _p("MIS_ITEM0_HOME", 0, 0, 1, "-", "item 0 of a mission", {0: "an ordinary item (MAVLink, "
       "PX4)", 1: "home, not flown (ArduPilot files)"}),
    _p("MIS_MAX_DIST", 2000.0, 1.0, 1e6, "m", "items further than this from the origin are "
       "refused at upload"),
    *_servos(),
    _p("MNT1_PITCH_MIN", -45.0, -90.0, 0.0, "deg", "camera tilt at SERVOn_MIN (down)"),
    _p("MNT1_PITCH_MAX", 45.0, 0.0, 90.0, "deg", "camera tilt at SERVOn_MAX (up)"),
    _p("MNT1_RC_RATE", 60.0, 1.0, 360.0, "deg/s", "camera tilt rate while a tilt button is held"),
    _p("GRIP_ENABLE", 0, 0, 1, "-", "gripper on the output with SERVOn_FUNCTION 28",
       {0: "disabled", 1: "enabled"}),
    _p("GRIP_GRAB", 1900, 800, 2200, "us", "gripper output to grab"),
    _p("GRIP_RELEASE", 1100, 800, 2200, "us", "gripper output to release"),
    _p("GRIP_NEUTRAL", 1500, 800, 2200, "us", "gripper output at start-up"),
    *(_p(f"RELAY{i}_PIN", -1, -1, 255, "-", f"relay {i}: DroneCAN actuator ID it switches "
         "(0 or 1, unitless); -1 = none") for i in range(1, 5)),
    *_sensors(),
]

REGISTRY: dict[str, ParamDef] = {d.name: d for d in _DEFS}


def _validate_registry() -> None:
    for d in _DEFS:
        assert len(d.name) <= NAME_MAX, d.name
        assert d.group in GROUPS, d.name
        assert d.min <= d.default <= d.max, d.name
    assert len(REGISTRY) == len(_DEFS), "duplicate parameter names"


_validate_registry()


class ParamSet(Mapping[str, float]):
    """A complete, validated set of parameter values (defaults unless overridden)."""

    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self._values = {name: d.default for name, d in REGISTRY.items()}
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def set(self, name: str, value: float) -> None:
        d = REGISTRY.get(name)
        if d is None:
            raise ParamError(f"unknown parameter {name!r}")
        self._values[name] = d.check(value)

    def axes(self, prefix: str) -> tuple[float, ...]:
        """The six per-axis values of a group such as ``ASMC_ALPHA``."""
        return tuple(self._values[f"{prefix}_{ax}"] for ax in AXES)

    def copy(self) -> ParamSet:
        out = ParamSet()
        out._values = dict(self._values)
        return out

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)
