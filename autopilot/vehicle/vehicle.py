"""The autopilot's vehicle state: arming, modes, setpoints, the control loop, input health.

Event-driven (docs/stack-and-can.md, "Clock"): ``on_nav`` runs one control step per navigation
sample and returns the thrusts to command; disarmed means zero thrust. The ANTSMC is the
controller in every closed-loop mode; what differs per mode is the reference it tracks:

* MANUAL: pilot forces and moments (MANUAL_CONTROL) straight to the mixer, no stabilisation.
* STABILIZE: attitude held (level, heading held, pilot yaw rate); pilot surge, sway, heave.
* ACRO: body rates held (``pilot.py``): the roll, pitch and yaw sticks are body rates, and at
  neutral the attitude is held where it is; pilot surge, sway, heave as in STABILIZE.
* ALT_HOLD: depth and attitude held; pilot surge and sway, heave stick a climb rate
  (``pilot.py``).
* POSHOLD: the 6-DOF pose at mode entry, reached through the reference model; the sticks
  move it at the velocities they ask for (``pilot.py``), and on release it brakes and holds.
* GUIDED: external setpoints (``guided_*``), through the reference model unless a stream brings
  consistent velocity (and acceleration); a stream that stops for GUID_TIMEOUT -> hold. With
  the test aid ``--trajectory`` and no setpoint yet, GUIDED flies that trajectory.
* SURFACE: ascent at SURF_SPEED holding x, y and attitude; thrust off once shallower than
  SURF_DEPTH (the vehicle is positively buoyant and floats).
* AUTO: the loaded mission (``mission_runner.py``); refused without one. Leaving AUTO or
  disarming pauses it; coming back resumes at the current item.

Health (navigation stale, ESC status lost, the ground station's heartbeat) is judged on the
wall clock by ``check_health``; limits and controller sanity at every control step. While
armed, a problem fires its failsafe (``health.py`` judges and fires, ``failsafe.py`` says what
each action does). Mode changes and arming that need health are refused with the reason. The
joystick's buttons act through ``pilot_buttons.py``, the motor test through ``motor_test.py``;
each mode's reference comes from ``mode_reference.py``, and GUIDED's setpoints, the speed and
the pause from ``guided_commands.py``. Links read the vehicle through ``status()``
(``status.py``) and command it through methods that return None or the reason they refuse.
"""

from __future__ import annotations

import numpy as np

from autopilot.core import dynamics as dyn
from autopilot.core import mission as mi
from autopilot.core.allocation import thrust_authority
from autopilot.core.geodesy import Origin
from autopilot.core.model import Vec
from autopilot.core.reference import Reference, ReferenceFn, trajectory
from autopilot.core.reference_model import ReferenceModel
from autopilot.vehicle import config
from autopilot.vehicle.accessories import Accessories
from autopilot.vehicle.control_loop import ControlLoop, ControlOutput
from autopilot.vehicle.failsafe import DISARM, FailsafeSettings, parameter_problems
from autopilot.vehicle.guided import Setpoint
from autopilot.vehicle.guided_commands import GuidedCommands
from autopilot.vehicle.health import Health, HealthChecks
from autopilot.vehicle.joystick import Joystick
from autopilot.vehicle.mission_runner import MissionRunner, Settings
from autopilot.vehicle.mode_reference import PILOT_FORCE_MODES, ModeReferences
from autopilot.vehicle.modes import CLOSED_LOOP, IMPLEMENTED, POSITION_MODES, RTL, Mode
from autopilot.vehicle.motor_test import MotorTest, MotorTestRunner
from autopilot.vehicle.nav_health import NavMonitor, nav_status
from autopilot.vehicle.nav_input import NavSample
from autopilot.vehicle.navigator import INS, Navigator
from autopilot.vehicle.param_registry import ParamSet
from autopilot.vehicle.pilot import PilotInput, PilotSettings, forces
from autopilot.vehicle.pilot_buttons import PilotButtons
from autopilot.vehicle.sensor_input import OdometrySample, PositionSample, Rejection
from autopilot.vehicle.status import VehicleStatus

N_THRUSTERS = 6
DISARMED_ONLY = ("NAV_SOURCE",)
ARM_FORCE_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: skip the checks


class Vehicle(HealthChecks, PilotButtons, MotorTestRunner, ModeReferences,
              GuidedCommands):
    def __init__(self, params: ParamSet, controller: str = "antsmc",
                 trajectory_name: str = "hold") -> None:
        self.params = params
        self.loop = ControlLoop(params, controller, "hold")
        self.trajectory_name = trajectory_name
        self.mode = Mode.MANUAL
        self.armed = False
        self.arm_on_first_sample = False
        self.health = Health()
        self.refmodel = ReferenceModel(config.reference_model_gains(params))
        self._t_prev = 0.0
        self.last_sample: NavSample | None = None
        self.last_output: ControlOutput | None = None
        self.last_ref: Reference | None = None
        self.last_thrust: Vec = np.zeros(N_THRUSTERS)
        self._target: Vec = np.zeros(6)  # hold / reference-model target
        self._stick_moving = np.zeros(6, dtype=bool)  # axes the sticks move (or brake)
        self._acro_w = np.zeros(3)  # ACRO: the body-rate reference (rad/s)
        self.paused = False  # DO_PAUSE_CONTINUE in AUTO or GUIDED
        self._resume_target: Vec = np.zeros(6)
        self.samples = 0
        self.rejected: dict[str, int] = {}
        self.events: list[str] = []
        self.pilot = PilotInput()
        self.setpoint: Setpoint | None = None
        self.home_ned = np.zeros(3)
        self._traj: ReferenceFn | None = None
        self._traj_t0 = 0.0
        self._need_reset = True
        self._surfaced = False
        self.failsafes: dict[str, str] = {}  # active: name -> reason
        self._armed_wall: float | None = None  # first health check of this arming
        self.zero_command = False  # a failsafe wants zero thrust sent now (no nav to answer)
        self.origin = self._origin(params)
        self.mission = MissionRunner(Settings.from_params(params), self.origin, self._set_home)
        self.navigator: Navigator | None = None  # NAV_SOURCE 1, 2: the onboard estimator
        self.nav_monitor = NavMonitor(params["FS_NAV_THRESH"], params["FS_NAV_VEL_TMO"])
        self.joystick = Joystick.from_params(params)
        self.accessories = Accessories(params)
        self.motor_test: MotorTest | None = None
        self._motor_test_thrust: Vec = np.zeros(N_THRUSTERS)
        self._manual_wall: float | None = None  # the latest MANUAL_CONTROL (tilt buttons)
        self._tilt_dir = 0  # a tilt button held at the latest MANUAL_CONTROL: +1 up, -1 down
        self._buttons_said: set[int] = set()  # pressed buttons (a refusal is said once)
        self._attitude_given = False  # GUIDED's latest setpoint gave roll and pitch
        self._apply_params(params)

    # -- parameters -------------------------------------------------------------------------
    def _apply_params(self, p: ParamSet) -> None:
        self.fs = FailsafeSettings.from_params(p)
        self.nav_timeout = p["FS_NAV_TMO"]
        self.esc_timeout = p["FS_ESC_TMO"]
        self.guided_timeout = p["GUID_TIMEOUT"]
        self.guided_traj_tol = p["GUID_TRAJ_TOL"]
        self.surf_speed = p["SURF_SPEED"]
        self.surf_depth = p["SURF_DEPTH"]
        self.man_gain = p["MAN_GAIN"]
        self.man_yaw_rate = p["MAN_YAW_RATE"]
        self.man_timeout = p["MAN_TIMEOUT"]
        self.pilot_settings = PilotSettings(p["PILOT_SPEED_UP"], p["PILOT_SPEED_DN"],
                                            p["PILOT_SPEED_XY"], p["MAN_YAW_RATE"],
                                            p["MAN_DEADBAND"],
                                            p["MAN_EXPO"], p["ACRO_RP_RATE"], p["ACRO_Y_RATE"])
        self.acro_accel = p["REF_DWMAX"]
        self.authority = thrust_authority(config.thruster_geometry(p))
        self.thrust_max = p["THR_MAX"]
        self.origin = self._origin(p)
        self.mission.origin = self.origin
        self.mission.settings = Settings.from_params(p)
        self.joystick.set_params(p)
        self.accessories.set_params(p)
        source = int(p["NAV_SOURCE"])
        if source == INS:
            self.navigator = None
        elif self.navigator is None or self.navigator.source != source:
            self.navigator = Navigator(p)  # switched only while disarmed (param_refusal)
            self.nav_monitor = NavMonitor(p["FS_NAV_THRESH"], p["FS_NAV_VEL_TMO"])

    @staticmethod
    def _origin(p: ParamSet) -> Origin:
        return Origin.from_degrees(p["NAV_ORIGIN_LAT"], p["NAV_ORIGIN_LON"], p["NAV_ORIGIN_ALT"])

    def _set_home(self, home: Vec) -> None:
        self.home_ned = np.array(home, dtype=float)
        self.events.append(f"home set to ({home[0]:.2f}, {home[1]:.2f}, {home[2]:.2f}) m")

    # -- missions ---------------------------------------------------------------------------
    def load_mission(self, items: list[mi.MissionItem]) -> None:
        """A new mission, checked; in AUTO it starts from its first item at the next step."""
        self.mission.load(items)
        if self.mode == Mode.AUTO:
            self._need_reset = True

    def start_mission(self, first: int | None = None) -> str | None:
        """MISSION_START: AUTO from ``first`` (or the current item)."""
        if not self.mission.items:
            return "no mission loaded"
        if first is not None:
            why = self.mission.set_current(first, reset_jumps=True)
            if why is not None:
                return why
        return self.set_mode(Mode.AUTO)

    def param_refusal(self, new: ParamSet) -> str | None:
        """Parameters that may change only while disarmed: the navigation source (the state the
        controller flies on would jump)."""
        for name in DISARMED_ONLY:
            if self.armed and new[name] != self.params[name]:
                return f"{name} can be changed only while disarmed"
        return None

    def set_params(self, params: ParamSet) -> None:
        """Parameters changed (PARAM_SET): effective at the next control step."""
        self.params = params
        self.loop.set_params(params)
        self.refmodel.gains = config.reference_model_gains(params)
        self._apply_params(params)

    # -- arming and modes -------------------------------------------------------------------
    def arm_refusal(self) -> str | None:
        if not self.health.nav_ok:
            return "navigation not healthy"
        nav = self.navigator
        if nav is not None and not nav.attitude_ok():
            return "estimator not converged (attitude, heading, depth)"
        if nav is not None and self.mode in POSITION_MODES and not nav.velocity_aided():
            return f"{self.mode.name} needs velocity aiding (no DVL velocity)"
        if not self.health.escs_ok:
            return "not all ESCs reporting"
        if self.mode == Mode.AUTO and not self.mission.items:
            return "no mission loaded"
        problems = parameter_problems(self.params)
        if problems:
            return f"parameters inconsistent: {problems[0]}"
        if self.health.esc_faulty:
            return f"ESC {min(self.health.esc_faulty)} reports errors"
        if self.last_sample is not None:
            limit = self._limit_crossed(self.last_sample.eta)
            if limit is not None:
                return f"{limit[0]} limit: {limit[1]}"
        if self.failsafes:
            return f"failsafe active: {', '.join(sorted(self.failsafes))}"
        return None

    def arm(self, force: bool = False) -> str | None:
        """Arm; returns the reason when refused."""
        if self.armed:
            return None
        why = None if force else self.arm_refusal()
        if why is not None:
            return why
        if self.motor_test is not None:
            self._end_motor_test("armed")
        self.armed = True
        self._armed_wall = None
        self._need_reset = True
        self.events.append("armed" + (" (forced)" if force else ""))
        return None

    def disarm(self, reason: str = "") -> None:
        if self.armed:
            self.armed = False
            self.joystick.clear_input_hold()
            self.mission.pause()
            self.failsafes.clear()  # conditions are judged while armed; arming checks again
            self.events.append("disarmed" + (f": {reason}" if reason else ""))

    def set_mode(self, mode: Mode | str) -> str | None:
        """Change mode; returns the reason when refused."""
        if mode == RTL:
            return self.return_to_launch()
        assert isinstance(mode, Mode)
        if mode not in IMPLEMENTED:
            return f"{mode.name} is not implemented"
        if mode == Mode.AUTO and not self.mission.items:
            return "no mission loaded"
        if mode in CLOSED_LOOP and not self.health.nav_ok:
            return f"{mode.name} needs a healthy navigation source"
        if mode in POSITION_MODES and self.navigator is not None and \
                not self.navigator.velocity_aided():
            return f"{mode.name} needs velocity aiding (no DVL velocity)"
        if mode != self.mode:
            self.events.append(f"mode {mode.name}")
        if mode != Mode.AUTO or self.mode != Mode.AUTO:
            self.mission.pause()  # leaving AUTO pauses; entering restarts the current item
        self.mode = mode
        self.paused = False
        self._need_reset = True
        self._surfaced = False
        if mode == Mode.GUIDED:
            self.setpoint = None
        return None

    def return_to_launch(self) -> str | None:
        """GUIDED to home (x, y of home at the current depth), then hold there."""
        why = self.set_mode(Mode.GUIDED)
        if why is not None:
            return why
        self._traj = None
        depth = self.last_sample.eta[2] if self.last_sample is not None else 0.0
        yaw = self.last_sample.eta[5] if self.last_sample is not None else 0.0
        pos = np.array([self.home_ned[0], self.home_ned[1], depth, 0.0, 0.0, yaw])
        self.guided_position(pos, stream=False)
        return None

    # -- status -----------------------------------------------------------------------------
    @property
    def escs_reporting(self) -> bool:
        return self.health.escs_ok

    def status(self) -> VehicleStatus:
        """The snapshot telemetry reads (``status.py``)."""
        s, out, ref = self.last_sample, self.last_output, self.last_ref
        acc, js = self.accessories, self.joystick
        goal = ref.eta[:3] if self.mode == Mode.AUTO and ref is not None else self._target[:3]
        pilot = {**acc.report(), "PilotGain": js.gain,
                 "InputHold": float(js.hold_engaged or any(js.hold)),
                 "RollPitch": float(js.roll_pitch)}
        return VehicleStatus(
            t=None if s is None else s.t, mode=self.mode, armed=self.armed,
            nav_ok=self.health.nav_ok, escs_ok=self.health.escs_ok,
            prearm_ok=self.arm_refusal() is None,
            eta=None if s is None else tuple(s.eta.tolist()),
            nu=None if s is None else tuple(s.nu.tolist()),
            ref=None if ref is None else Reference(ref.eta.copy(), ref.eta_dot.copy(),
                                                   ref.eta_ddot.copy()),
            thrust=tuple(self.last_thrust.tolist()),
            K1=None if out is None else tuple(out.K1.tolist()),
            s=None if out is None else tuple(out.s.tolist()),
            home_ned=(float(self.home_ned[0]), float(self.home_ned[1]),
                      float(self.home_ned[2])),
            goal=(float(goal[0]), float(goal[1]), float(goal[2])), origin=self.origin,
            outputs=tuple(acc.pulses()),
            relays=tuple(on if pin >= 0 else None
                         for pin, on in zip(acc.relay_pins, acc.relays, strict=True)),
            pilot=tuple(pilot.items()),
            nav=None if self.navigator is None else nav_status(self.navigator))

    def _tilt_allowed(self) -> bool:
        """The tilt authority (ATT_TILT_ENABLE) acts where a position is flown and nobody
        gives the attitude: POSHOLD, AUTO legs the mission allows (its TILT_PERMIT items),
        GUIDED position targets; not in the pilot's modes, nor after SET_ATTITUDE_TARGET."""
        if self.mode == Mode.GUIDED:
            return not self._attitude_given
        if self.mode == Mode.AUTO:
            return self.mission.tilt_allowed
        return self.mode == Mode.POSHOLD

    @property
    def hold_target(self) -> Vec:
        """The pose the reference model is taking the vehicle to (hold, GUIDED, POSHOLD)."""
        return self._target.copy()

    # -- commands (ArduSub's semantics; GUIDED's, the speed and the pause: guided_commands.py)
    def set_home(self, home_ned: Vec | None = None) -> str | None:
        """DO_SET_HOME: ``home_ned`` (x, y, z), or the current position when None."""
        if home_ned is None:
            if self.last_sample is None:
                return "no navigation yet"
            home_ned = self.last_sample.eta[:3]
        home = np.array(home_ned, dtype=float)
        self.mission.home = home.copy()  # where a mission's RETURN_TO_LAUNCH goes
        self._set_home(home)
        return None

    def on_position_input(self, sample: PositionSample | OdometrySample | Rejection
                          ) -> str | None:
        """A position fix or odometry from a companion computer's driver (MAVLink), or the
        link's rejection of one, for the onboard estimator; the reason when nothing takes it."""
        if self.navigator is None:
            return "NAV_SOURCE 0 flies on the INS solution"
        self.navigator.feed(sample)
        return None

    def pilot_input(self, x: float, y: float, z: float, r: float, wall: float,
                    roll: float = 0.0, pitch: float = 0.0) -> None:
        self.pilot = PilotInput(x, y, z, r, wall, roll, pitch)

    # -- the control step -------------------------------------------------------------------
    def on_nav(self, sample: NavSample, wall: float) -> Vec | None:
        """Thrusts (N) answering this sample, or None when the sample is refused."""
        last = self.last_sample
        if last is not None and sample.t < last.t:
            self.reject_sample("out_of_order")
            return None
        self.health.last_nav_wall = wall
        if last is not None and sample.t == last.t:
            return self.last_thrust  # the same sample again (lockstep start): same answer
        self.last_sample = sample
        self.samples += 1
        if self.arm_on_first_sample and (self.navigator is None
                                         or self.navigator.attitude_ok()):
            # test aid: no checks (the sample proves navigation; an onboard estimator's once
            # its attitude, heading and depth have converged, what arming checks)
            self.arm_on_first_sample = False
            self.mode = Mode.GUIDED
            self.events.append("mode GUIDED (--arm-on-start)")
            self.arm(force=True)
            if self.trajectory_name != "hold":
                self._traj = trajectory(self.trajectory_name, sample.eta)
                self._traj_t0 = sample.t
        if not self.armed:
            self.last_output, self.last_ref = None, None
            self.last_thrust = self._motor_test_output(wall)
            self._need_reset = True
            return self.last_thrust
        out = self._control(sample, wall)
        if out is not None and not out.finite:
            self.last_thrust = np.zeros(N_THRUSTERS)
            self._failsafe("controller", DISARM, f"non-finite command at t = {sample.t:.3f} s")
        elif out is not None and self.loop.adaptive and \
                not all(k <= self.fs.k1_max for k in out.K1.tolist()):  # NaN fails too
            self.last_thrust = np.zeros(N_THRUSTERS)
            self._failsafe("controller", DISARM, f"adaptive gain K1 {np.max(out.K1):.4g} beyond "
                           f"FS_K1_MAX {self.fs.k1_max:g}")
        limit = self._limit_crossed(sample.eta)
        for name in ("depth", "tilt", "fence"):
            if limit is not None and limit[0] == name:
                self._failsafe(name, self.fs.limit_action, limit[1])
            else:
                self._clear(name, "back within the limit")
        return self.last_thrust

    def _pilot(self, wall: float) -> PilotInput:
        return self.pilot if wall - self.pilot.wall <= self.man_timeout else PilotInput()

    def _control(self, s: NavSample, wall: float) -> ControlOutput | None:
        eta, nu = s.eta, s.nu
        eta_dot: Vec | None = None
        if self._need_reset or self.mode in PILOT_FORCE_MODES:
            eta_dot = np.array(dyn.eta_dot(dyn.trig(eta), nu))  # eq. (1)
        if self._need_reset:
            self.refmodel.reset(eta, eta_dot)
            self._target = eta.copy()
            if self.mode != Mode.ACRO:
                self._target[3:5] = 0.0  # level
            self._acro_w = np.array(nu[3:6], dtype=float)  # ACRO slews from the rates it finds
            if self.mode == Mode.SURFACE:
                self._target[2] = min(eta[2], 0.0)
            self._need_reset = False
            self._stick_moving[:] = False
            self._t_prev = s.t
            self.loop.start(s.t, eta)
        dt = s.t - self._t_prev
        self._t_prev = s.t
        pilot = self._pilot(wall)
        gain = self.man_gain * self.authority
        fx, fy, fz, fr = forces(pilot, self.pilot_settings)
        if self.mode == Mode.MANUAL:
            tau = np.array([fx * gain[0], fy * gain[1], fz * gain[2], 0.0, 0.0, fr * gain[5]])
            thrust, _ = self.loop.mix(tau)
            self.last_output, self.last_ref = None, None
            self.last_thrust = thrust
            return None
        ref, override, thrust_off = self._mode_reference(s.t, eta, eta_dot, pilot, dt,
                                                         (fx, fy, fz, fr), gain)
        if thrust_off:  # surfaced, or NAV_LAND done: floating at the surface
            self.last_output, self.last_ref = None, ref
            self.last_thrust = np.zeros(N_THRUSTERS)
            return None
        heading_free = self._heading_free()
        self.loop.allow_tilt(self._tilt_allowed())
        out = self.loop.step_ref(s.t, eta, nu, ref, override or None, heading_free=heading_free)
        if heading_free and self.loop.heading is not None:  # follow the heading flown
            h = self.loop.heading
            if self.mode == Mode.AUTO:
                self.mission.follow_heading(h.psi)
            else:  # GUIDED: a later setpoint with a yaw starts from here, without a jump
                self._target[5] = h.psi
                self.refmodel.set_axis(5, h.psi, h.r, h.r_dot)
        self.last_output, self.last_ref = out, out.ref  # out.ref: with the loop's heading
        self.last_thrust = out.thrust
        return out

    def take_events(self) -> list[str]:
        ev, self.events = self.events + self.mission.take_events(), []
        return ev
