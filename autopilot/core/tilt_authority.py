"""Tilt authority: roll and pitch as actuators when the current overpowers level flight
(issue 18).

Why. Of the VTec U-IV's thrust, the heave direction carries most (eq. (10), ERRATA 12: Z
106 N, Y only 34 N). Tilted by phi, the heave thrusters push sideways: the NED force of a
body force tau_lin is R(Theta) tau_lin, so a roll of 30 degrees turns up to 53 N of heave
thrust into sway. The price is the restoring moment of eq. (9), -r_bz B sin(phi) cos(theta)
in roll (13 N m at 30 degrees, roll authority 25 N m) and -r_bz B sin(theta) in pitch (13 N m
at 30 degrees, beyond the pitch authority of 6.8 N m): so the vehicle mostly rolls, and
pitches only a little.

The law, each control step (state in, reference out; no I/O):

1. **Demand.** The force the controller asked for at the last sample, tau = u - d_hat (the
   ANTSMC's (26)-(27) with the observer's feed-forward), is kept as the NED force
   F = R(Theta) tau_lin and the moment M0 = tau_rot - g_rot(Theta) (the restoring moment of
   (9) at the attitude flown taken out): ``store_demand``. What the vehicle must produce is
   fixed in the inertial frame, apart from the restoring moment, which depends on the tilt.
2. **Outer allocation over the tilt.** For a candidate (phi, theta) at the heading psi flown,
   the body wrench is tau(phi, theta) = [R(phi, theta, psi)^T F; M0 + g_rot(phi, theta)] and
   its thrusts T = B^-1 tau (eq. (10), B square). The target tilt minimises

       c(phi, theta) = sum_j max(0, |T_j| - m T_max)^2 + w ((phi - phi_d)^2 + (theta - theta_d)^2)

   over |phi|, |theta| <= ATT_TILT_MAX: the thrust beyond the share m (ATT_TILT_MARG) of the
   limit, the unmet force of level flight, against a small pull w (ATT_TILT_REG) back to the
   reference's attitude. Where level flight can deliver the demand the excess is zero and the
   optimum is the reference attitude itself (no tilt); the tilt grows only as the demand
   exceeds what level flight can give. Solved by Gauss-Newton on the residual vector
   (max(0, |T_j| - m T_max), sqrt(w) (phi - phi_d), sqrt(w) (theta - theta_d)) with a
   finite-difference Jacobian, a Levenberg damping and projection on the box, from the last
   solution and from the best point of a coarse grid (whichever is lower): a few
   microseconds.
3. **Smooth reference.** The tilt offset o (from the reference's roll and pitch) follows the
   target through a second-order filter with the rate and acceleration limited: the desired
   rate v* = sign(e) min(omega |e|, r_max, sqrt(2 a_max |e|)) (the last term brakes in time,
   no overshoot under the acceleration limit), o_ddot = clip(2 omega (v* - o_dot), +-a_max),
   integrated by forward Euler over each sample interval (as the controller's own states).
   The reference becomes (phi_d + o, phi_dot_d + o_dot, phi_ddot_d + o_ddot) and likewise in
   pitch, so the sliding surface (24) sees a consistent reference and its derivatives.

The ANTSMC then tracks the tilted attitude, and J^-1 in (26) rotates the inertial force
demand into the tilted body frame, where the heave thrusters carry part of it.

4. **Attitude envelope.** Where the demand exceeds even the tilted authority, the
   least-squares mixer (THR_ALLOC 2) trades the attitude for position, and the current's
   Munk moment (Z_w_dot - X_u_dot) u_r w_r (up to 13 N m on the paper's seeds, against a
   pitch authority of 6.8 N m) swings the pitch. So the mixer's roll and pitch weights get a
   wall: w_i (1 + k ((|angle_i + WALL_LEAD rate_i| - ATT_TILT_MAX) / 5 deg)^2) where the
   attitude predicted WALL_LEAD = 0.6 s ahead is beyond the bound (k = ATT_TILT_WALL):
   ``envelope_weights``. Within the bound the weights are THR_W unchanged.

Pitch gets its own, smaller bound ATT_TILT_PMAX: its authority is a quarter of roll's.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.core import dynamics as dyn
from autopilot.core.jit import njit, njit_inline
from autopilot.core.model import Vec

Arr = Vec

# parameters, from an offset in the configuration vector P
ENABLE, MAX, RATE, ACC, OMEGA, MARGIN, REG, WM, WALL, PMAX = range(10)
N_PARAMS = 10

# state vector
FX, FY, FZ, M0X, M0Y, M0Z = range(6)  # the demand of the last sample (NED force, moment)
HAVE_DEMAND = 6
TARGET_PHI, TARGET_THETA = 7, 8  # the allocation's last solution (absolute angles)
O_PHI, O_PHI_DOT, O_PHI_DDOT = 9, 10, 11  # filter: tilt offset from the reference, roll
O_THETA, O_THETA_DOT, O_THETA_DDOT = 12, 13, 14  # and pitch
ON = 15
N_TILT = 16

GRID = 7  # coarse grid per axis for the global start
FD = 1e-4  # rad, finite-difference step of the Jacobian
ITERATIONS = 4


@njit_inline
def _g_rot(m: Arr, cf: float, sf: float, ct: float, st: float
           ) -> tuple[float, float, float]:
    """The restoring moment of eq. (9) (fully submerged)."""
    g = dyn.restoring(m[dyn.WEIGHT], m[dyn.BUOY], m[dyn.RBZ], cf, sf, ct, st, 1.0)
    return g[3], g[4], g[5]


@njit_inline
def _residual(m: Arr, Binv: Arr, d: Arr, psi_c: float, psi_s: float, phi: float,
              theta: float, phi_d: float, theta_d: float, lim: float, sw: float, swm: float,
              r: Arr) -> float:
    """The residual vector r (4) of the cost at (phi, theta), and the cost |r|^2.

    T_m = B^-1 [0; M0 + g_rot(phi, theta)] are the thrusts that hold the tilt, T_f = B^-1
    [R(phi, theta, psi)^T F; 0] those of the force; lambda is the largest share of the force
    that fits on top of the moment, |T_m + lambda T_f| <= lim (the priority allocation's
    step, attitude first); r = (1 - lambda, swm * excess of T_m / lim, sw (phi - phi_d),
    sw (theta - theta_d))."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    R = dyn.rotation(cf, sf, ct, st, psi_c, psi_s)
    f0 = R[0] * d[FX] + R[3] * d[FY] + R[6] * d[FZ]  # R^T F
    f1 = R[1] * d[FX] + R[4] * d[FY] + R[7] * d[FZ]
    f2 = R[2] * d[FX] + R[5] * d[FY] + R[8] * d[FZ]
    g = _g_rot(m, cf, sf, ct, st)
    m0, m1, m2 = d[M0X] + g[0], d[M0Y] + g[1], d[M0Z] + g[2]
    lam, excess = 1.0, 0.0
    for j in range(6):
        tm = Binv[j, 3] * m0 + Binv[j, 4] * m1 + Binv[j, 5] * m2
        tf = Binv[j, 0] * f0 + Binv[j, 1] * f1 + Binv[j, 2] * f2
        over = abs(tm) - lim
        if over > 0.0:
            excess += over * over
            lam = 0.0
        elif tf != 0.0:
            room = (lim - tm) if tf > 0.0 else (-lim - tm)  # signed distance to the bound
            if abs(room) < lam * abs(tf):
                lam = abs(room) / abs(tf)
    r[0] = 1.0 - lam
    r[1] = swm * math.sqrt(excess) / lim
    r[2] = sw * (phi - phi_d)
    r[3] = sw * (theta - theta_d)
    return r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]


@njit
def target_tilt(m: Arr, Binv: Arr, thr_max: float, q: Arr, d: Arr, psi: float,
                phi_d: float, theta_d: float, phi0: float, theta0: float
                ) -> tuple[float, float, float]:
    """(phi, theta, cost): the tilt of least cost c (module docstring, step 2) within
    |phi|, |theta| <= q[MAX], from the warm start (phi0, theta0) and the best point of a
    GRID x GRID grid. ``q``: the parameters (ENABLE...), ``d``: the demand (FX...M0Z)."""
    lim = q[MARGIN] * thr_max
    sw = math.sqrt(q[REG])
    swm = math.sqrt(q[WM])
    tmax, pmax = q[MAX], min(q[PMAX], q[MAX])
    pc, ps = math.cos(psi), math.sin(psi)
    r, r1, r2 = np.empty(4), np.empty(4), np.empty(4)
    x = min(max(phi0, -tmax), tmax)
    y = min(max(theta0, -pmax), pmax)
    best = _residual(m, Binv, d, pc, ps, x, y, phi_d, theta_d, lim, sw, swm, r)
    for a in range(GRID):
        ga = -tmax + 2.0 * tmax * a / (GRID - 1)
        for b in range(GRID):
            gb = -pmax + 2.0 * pmax * b / (GRID - 1)
            c = _residual(m, Binv, d, pc, ps, ga, gb, phi_d, theta_d, lim, sw, swm, r1)
            if c < best * 0.999 - 1e-9:  # a clearly better basin only: no needless jumps
                best, x, y = c, ga, gb
    lam = 1e-3
    for _ in range(ITERATIONS):
        c = _residual(m, Binv, d, pc, ps, x, y, phi_d, theta_d, lim, sw, swm, r)
        _residual(m, Binv, d, pc, ps, x + FD, y, phi_d, theta_d, lim, sw, swm, r1)
        _residual(m, Binv, d, pc, ps, x, y + FD, phi_d, theta_d, lim, sw, swm, r2)
        a11 = a12 = a22 = g1 = g2 = 0.0
        for j in range(4):  # J^T J and J^T r, J by forward differences
            j1, j2 = (r1[j] - r[j]) / FD, (r2[j] - r[j]) / FD
            a11 += j1 * j1
            a12 += j1 * j2
            a22 += j2 * j2
            g1 += j1 * r[j]
            g2 += j2 * r[j]
        improved = False
        for _ls in range(6):  # Levenberg damping: raise it until the step lowers the cost
            b11, b22 = a11 * (1.0 + lam) + 1e-12, a22 * (1.0 + lam) + 1e-12
            det = b11 * b22 - a12 * a12
            if det <= 0.0:
                lam *= 10.0
                continue
            dx = -(b22 * g1 - a12 * g2) / det
            dy = -(b11 * g2 - a12 * g1) / det
            nx = min(max(x + dx, -tmax), tmax)
            ny = min(max(y + dy, -pmax), pmax)
            cn = _residual(m, Binv, d, pc, ps, nx, ny, phi_d, theta_d, lim, sw, swm, r1)
            if cn < c:
                x, y, best = nx, ny, cn
                lam = max(lam * 0.1, 1e-6)
                improved = True
                break
            lam *= 10.0
        if not improved:
            break
    return x, y, best


@njit_inline
def _follow(o: Arr, i: int, target: float, omega: float, r_max: float, a_max: float,
            dt: float) -> None:
    """Advance the filter state o[i:i+3] (offset, rate, acceleration) by dt and choose the
    acceleration toward ``target`` (step 3 of the module docstring)."""
    if dt > 0.0:
        o[i] += dt * o[i + 1]
        o[i + 1] += dt * o[i + 2]
        o[i + 1] = min(max(o[i + 1], -r_max), r_max)
    e = target - o[i]
    v = min(omega * abs(e), r_max, math.sqrt(2.0 * a_max * abs(e)))
    v = math.copysign(v, e)
    o[i + 2] = min(max(2.0 * omega * (v - o[i + 1]), -a_max), a_max)


@njit
def tilt_reference(P: Arr, at: int, x: Arr, psi: float, ref: Arr, Binv: Arr,
                   thr_max: float, dt: float, allowed: bool = True) -> None:
    """One step of the tilt authority: the target tilt for the last demand, the filter
    advanced by dt, and the tilted roll and pitch (with their derivatives) written into
    ``ref`` (3, 6). ``P[at:at + N_PARAMS]`` are the parameters, ``x`` the state (N_TILT),
    ``psi`` the heading flown. Not ``allowed`` (a mode where the pilot or a setpoint gives
    the attitude): the target is the reference itself, so a tilt in progress returns to it
    through the same rate- and acceleration-limited filter, without a jump."""
    q = P[at:at + N_PARAMS]
    if x[ON] == 0.0:  # a fresh start: no tilt, the filter at rest
        for i in range(N_TILT):
            x[i] = 0.0
        x[ON] = 1.0
        x[TARGET_PHI], x[TARGET_THETA] = ref[0, 3], ref[0, 4]
        dt = 0.0
    phi_d, theta_d = ref[0, 3], ref[0, 4]
    if x[HAVE_DEMAND] != 0.0 and allowed:
        phi, theta, _ = target_tilt(P, Binv, thr_max, q, x, psi, phi_d, theta_d,
                                    x[TARGET_PHI], x[TARGET_THETA])
    else:
        phi, theta = phi_d, theta_d
    x[TARGET_PHI], x[TARGET_THETA] = phi, theta
    tmax = q[MAX]
    # the offset's target keeps the absolute tilt within the bound
    op = min(max(phi, -tmax), tmax) - phi_d
    pmax = min(q[PMAX], tmax)
    ot = min(max(theta, -pmax), pmax) - theta_d
    _follow(x, O_PHI, op, q[OMEGA], q[RATE], q[ACC], dt)
    _follow(x, O_THETA, ot, q[OMEGA], q[RATE], q[ACC], dt)
    ref[0, 3] += x[O_PHI]
    ref[1, 3] += x[O_PHI_DOT]
    ref[2, 3] += x[O_PHI_DDOT]
    ref[0, 4] += x[O_THETA]
    ref[1, 4] += x[O_THETA_DOT]
    ref[2, 4] += x[O_THETA_DDOT]


@njit
def store_demand(x: Arr, tr: dyn.Trig, tau: Arr, d_hat: dyn.V6) -> None:
    """Keep the demand of this sample (step 1 of the module docstring): the NED force
    R(Theta) tau_lin of the controller's tau, and the moment the current's estimate d_hat
    (disturbance observer, zero without one) asks for, M0 = -d_hat_rot. Not the controller's
    own moment: it holds the attitude flown, and the restoring moment that cancels its
    feedback would look like a free tilt (a loop that tilts on its own)."""
    cf, sf, ct, st, cp, sp = tr
    R = dyn.rotation(cf, sf, ct, st, cp, sp)
    x[FX] = R[0] * tau[0] + R[1] * tau[1] + R[2] * tau[2]
    x[FY] = R[3] * tau[0] + R[4] * tau[1] + R[5] * tau[2]
    x[FZ] = R[6] * tau[0] + R[7] * tau[1] + R[8] * tau[2]
    x[M0X], x[M0Y], x[M0Z] = -d_hat[3], -d_hat[4], -d_hat[5]
    x[HAVE_DEMAND] = 1.0 if (math.isfinite(x[FX]) and math.isfinite(x[FY])
                             and math.isfinite(x[FZ]) and math.isfinite(x[M0X])
                             and math.isfinite(x[M0Y]) and math.isfinite(x[M0Z])) else 0.0


@njit_inline
def _wall(angle: float, tmax: float, k: float) -> float:
    e = (abs(angle) - tmax) / WALL_WIDTH
    return 1.0 + k * e * e if e > 0.0 else 1.0


WALL_WIDTH = 0.0873  # rad (5 degrees): beyond ATT_TILT_MAX the weight grows over this


@njit_inline
def envelope_weights(P: Arr, at: int, w: dyn.V6, eta: Arr, nu: Arr) -> dyn.V6:
    """The allocation's weights (THR_W) with a wall on roll and pitch: where the attitude
    predicted WALL_LEAD ahead (phi + WALL_LEAD p, theta + WALL_LEAD q) is beyond
    ATT_TILT_MAX, the weight grows as 1 + k ((|angle| - max) / 5 deg)^2 (k = ATT_TILT_WALL),
    so the least-squares mixer gives position up before it lets the vehicle tilt further
    (the current's Munk moment alone can exceed the pitch authority)."""
    tmax, k = P[at + MAX], P[at + WALL]
    return (w[0], w[1], w[2], w[3] * _wall(eta[3] + WALL_LEAD * nu[3], tmax, k),
            w[4] * _wall(eta[4] + WALL_LEAD * nu[4], tmax, k), w[5])


WALL_LEAD = 0.6  # s
