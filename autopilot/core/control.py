"""One control step, compiled: observer -> current-aware heading -> ANTSMC or PID -> mixer.

The one implementation of the autopilot's control step. ``autopilot.vehicle.ControlLoop``
calls it once per navigation sample (uuv-autopilot, and the step-by-step simulation), and the
compiled in-process run ``sitl.kernel.run`` calls it in its loop (uuv-sim, the campaigns), so
every path computes the same numbers. Its arguments are float64 arrays:

* ``P``, the configuration vector: the model vector of ``dynamics`` (indices 0..N_MODEL-1,
  so ``P`` itself is the model argument of the dynamics functions) followed by the options
  below (built by ``autopilot.vehicle.config.control_vector``);
* ``G``, the ANTSMC gains matrix (``antsmc.gains_matrix``); ``B``, ``Binv``: eq. (10);
* ``X``, the controller's state: K1 and the rate of (28) found at the last sample, s, the PID
  integral, the observer's and the heading filter's states, the time of the last sample;
* ``ref`` (3, 6): eta_d, eta_dot_d, eta_ddot_d, overwritten with the heading flown when the
  current-aware heading steers it; ``override``: body-frame tau components replacing the
  controller's (pilot inputs), NaN where none; ``T``, ``sat``, ``tau``: the outputs.

Small vectors inside are tuples (``dynamics.V6``): values, not array views, so the compiled
step counts no references and allocates nothing.

The event-driven timing is the one of the old Python loop: ``dt`` is the time since the
previous call, and every internal state (K1, the integral, the observer, the heading filter)
is advanced by forward Euler over it with the rate found at the previous sample.
"""

from __future__ import annotations

import math

from autopilot.core import allocation as alloc
from autopilot.core import antsmc
from autopilot.core import current_heading as hd
from autopilot.core import disturbance_observer as dob
from autopilot.core import dynamics as dyn
from autopilot.core import tilt_authority as ta
from autopilot.core.jit import njit, njit_inline
from autopilot.core.model import Vec
from autopilot.core.pid import pid_tau

Arr = Vec  # float64 arrays (the compiled functions take float64 only)

# configuration vector P (after the model vector)
KIND = dyn.N_MODEL  # ANTSMC or PID
SAT_AWARE = KIND + 1  # ASMC_ADAPT: 1.0 for the saturation-aware law
LEAK = KIND + 2  # ASMC_LEAK, 1/s
DOB_W = KIND + 3  # ASMC_DOB_W, rad/s; 0: no observer
ALLOC = KIND + 4  # THR_ALLOC
THR_MAX = KIND + 5  # N
CUR_HDG = KIND + 6  # GUID_CUR_HDG
HDG_GAINS = KIND + 7  # omega, tau_f, f_min, r_max of the current-aware heading
WEIGHTS = KIND + 11  # THR_W, 6
KP = WEIGHTS + 6  # PID gains, 6 each
KI = KP + 6
KD = KI + 6
TILT = KD + 6  # ATT_TILT_*: the tilt authority's parameters (tilt_authority.ENABLE...)
TILT_ALLOWED = TILT + ta.N_PARAMS  # 1.0 where the mode lets the tilt authority act
N_P = TILT_ALLOWED + 1
ANTSMC, PID = 0, 1

# state vector X
K1 = 0  # adaptive gain of (28), 6
RATE = 6  # K1_dot found at the last sample, 6
HAVE_RATE = 12
S = 13  # sliding variable of the last sample, 6 (NaN for the PID)
K1_K = 19  # K1 used by the last sample, 6 (NaN for the PID)
INTEGRAL = 25  # PID integral of e, 6
PENDING = 31  # PID error of the last sample, integrated at the next, 6
HAVE_PENDING = 37
OBSERVER = 38  # disturbance observer state, N_OBSERVER
HDG_ON = OBSERVER + dob.N_OBSERVER  # 1.0 while the current-aware heading steers
HEADING = HDG_ON + 1  # heading filter state, N_HEADING
T_LAST = HEADING + hd.N_HEADING
HAVE_T = T_LAST + 1
SATURATED = HAVE_T + 1  # the last command was saturated
TILT_STATE = SATURATED + 1  # the tilt authority's state, tilt_authority.N_TILT
N_X = TILT_STATE + ta.N_TILT



@njit
def init_state(P: Arr, G: Arr, X: Arr) -> None:
    """A fresh controller (arming): K1 = K1_0 (ERRATA 10), everything else empty."""
    for i in range(N_X):
        X[i] = 0.0
    for i in range(6):
        X[K1 + i] = G[antsmc.K1_0, i]
        if P[KIND] == ANTSMC:
            X[K1_K + i] = X[K1 + i]
        else:
            X[K1_K + i] = math.nan  # no adaptive gain, no sliding variable: logged as NaN
            X[S + i] = math.nan


@njit
def _into_current(P: Arr, X: Arr, tr: dyn.Trig, ref: Arr, d_hat: dyn.V6, dt: float) -> None:
    """ref's heading, rate and acceleration from the current-aware heading, which steers the
    strong surge axis along the observer's force estimate R(Theta) d_hat[:3]."""
    h = X[HEADING:HEADING + hd.N_HEADING]
    if X[HDG_ON] == 0.0:  # starts from the reference's heading: no jump
        X[HDG_ON] = 1.0
        for i in range(hd.N_HEADING):
            h[i] = 0.0
        h[hd.PSI] = ref[0, 5]
        dt = 0.0
    R = dyn.rotation(tr[0], tr[1], tr[2], tr[3], tr[4], tr[5])
    fx = R[0] * d_hat[0] + R[1] * d_hat[1] + R[2] * d_hat[2]
    fy = R[3] * d_hat[0] + R[4] * d_hat[1] + R[5] * d_hat[2]
    hd.heading_step(h, P[HDG_GAINS], P[HDG_GAINS + 1], P[HDG_GAINS + 2], P[HDG_GAINS + 3],
                    fx, fy, dt)
    ref[0, 5], ref[1, 5], ref[2, 5] = h[hd.PSI], h[hd.R], h[hd.R_DOT]


@njit_inline
def control_step(P: Arr, G: Arr, B: Arr, Binv: Arr, X: Arr, eta: Arr, nu: Arr, ref: Arr,
                 t: float, heading_free: bool, override: Arr, T: Arr, sat: Arr, tau: Arr
                 ) -> bool:
    """One control step at time t for the state (eta, nu) toward ``ref``: thrusts (after the
    mixer) into ``T``, per-thruster saturation flags (1.0) into ``sat``, the controller's tau
    into ``tau``; K1 and s of this sample in X[K1_K:], X[S:]. False: the controller's tau was
    not finite, and the thrusts are those of tau = 0."""
    return control_step_trig(P, G, B, Binv, X, dyn.trig(eta), eta, nu, ref, t, heading_free,
                             override, T, sat, tau)


@njit_inline
def control_step_trig(P: Arr, G: Arr, B: Arr, Binv: Arr, X: Arr, tr: dyn.Trig, eta: Arr,
                      nu: Arr, ref: Arr, t: float, heading_free: bool, override: Arr, T: Arr,
                      sat: Arr, tau: Arr) -> bool:
    """``control_step`` with tr = dynamics.trig(eta) given: a loop that also steps the plant
    from eta computes it once (the libm calls are a tenth of a step)."""
    dt = t - X[T_LAST] if X[HAVE_T] != 0.0 else 0.0
    X[T_LAST], X[HAVE_T] = t, 1.0
    lam = P[DOB_W]
    d_hat = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if lam > 0.0:
        d_hat = dob.observer_estimate(P, lam, X, OBSERVER, nu, dt)
    else:
        X[OBSERVER + dob.HAVE_Z] = X[OBSERVER + dob.HAVE_DRIVE] = 0.0
    if lam > 0.0 and heading_free and P[CUR_HDG] == 1.0:
        _into_current(P, X, tr, ref, d_hat, dt)
    else:
        X[HDG_ON] = 0.0
    tilt = P[TILT + ta.ENABLE] == 1.0
    if tilt:  # roll and pitch as actuators: the tilted attitude into ref (issue 18)
        ta.tilt_reference(P, TILT, X[TILT_STATE:TILT_STATE + ta.N_TILT], eta[5], ref, Binv,
                          P[THR_MAX], dt, P[TILT_ALLOWED] == 1.0)
    if P[KIND] == ANTSMC:
        if X[HAVE_RATE] != 0.0:  # K1[k] = K1[k-1] + dt K1_dot[k-1], then used for tau[k]
            for i in range(6):
                X[K1 + i] = X[K1 + i] + dt * X[RATE + i]
        gain = dyn.take6(X, K1)
        u, s = antsmc.antsmc_tau(P, G, tr, eta, nu, ref, gain)
        rate = antsmc.K1_rate(G, gain, s)
        for i in range(6):
            X[S + i], X[RATE + i], X[K1_K + i] = s[i], rate[i], gain[i]
        X[HAVE_RATE] = 1.0
    else:
        if X[HAVE_PENDING] != 0.0 and X[SATURATED] == 0.0:  # anti-windup: not after a clip
            for i in range(6):
                X[INTEGRAL + i] = X[INTEGRAL + i] + dt * X[PENDING + i]
        u, e = pid_tau(P, dyn.take6(P, KP), dyn.take6(P, KI), dyn.take6(P, KD), tr, eta, nu, ref,
                       dyn.take6(X, INTEGRAL))
        for i in range(6):
            X[PENDING + i] = e[i]
        X[HAVE_PENDING] = 1.0
    finite = True
    for i in range(6):
        # the observer's estimate of the current's force, fed forward
        tau[i] = u[i] - d_hat[i] if lam > 0.0 else u[i]
        if not math.isfinite(tau[i]):
            finite = False
    for i in range(6):
        if not finite:
            tau[i] = 0.0
        if not math.isnan(override[i]):
            tau[i] = override[i]
    if tilt:
        ta.store_demand(X[TILT_STATE:TILT_STATE + ta.N_TILT], tr, tau, d_hat)
    weights = dyn.take6(P, WEIGHTS)
    if tilt and P[TILT_ALLOWED] == 1.0:  # a wall on roll and pitch beyond ATT_TILT_MAX
        weights = ta.envelope_weights(P, TILT, weights, eta, nu)
    saturated = alloc.allocate(int(P[ALLOC]), B, Binv, P[THR_MAX], weights, tau, T, sat)
    X[SATURATED] = 1.0 if saturated else 0.0
    if saturated and P[KIND] == ANTSMC and P[SAT_AWARE] == 1.0:
        # per axis: what of tau the thrusters could not deliver; K1 does not rise there
        met = alloc.wrench(B, T)
        unmet = (_unmet(met[0], tau[0]), _unmet(met[1], tau[1]), _unmet(met[2], tau[2]),
                 _unmet(met[3], tau[3]), _unmet(met[4], tau[4]), _unmet(met[5], tau[5]))
        rate = antsmc.K1_rate_saturation_aware(G, P[LEAK], dyn.take6(X, K1), dyn.take6(X, S),
                                               unmet)
        for i in range(6):
            X[RATE + i] = rate[i]
    if lam > 0.0:
        dob.observer_applied(P, lam, X, OBSERVER, tr, nu,
                             alloc.wrench(B, T))
    return finite


@njit_inline
def _unmet(met: float, tau: float) -> float:
    return 1.0 if abs(met - tau) > 1e-9 * (1.0 + abs(tau)) else 0.0


@njit
def mix_only(P: Arr, B: Arr, Binv: Arr, tau: Arr, T: Arr, sat: Arr) -> bool:
    """The mixer alone (MANUAL: pilot forces straight to the thrusters)."""
    return alloc.allocate(int(P[ALLOC]), B, Binv, P[THR_MAX], dyn.take6(P, WEIGHTS), tau, T,
                          sat)
