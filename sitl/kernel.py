"""Compiled kernel of an in-process run: plant, water current, ANTSMC and mixer in one loop.

The same equations, written in the same order, as the scalar fast paths of
``autopilot/core/scalar.py`` (plant with the free surface, forward Euler, ERRATA 13; the
ANTSMC of eqs. (24)-(28) with ERRATA 6, 9, 10, 14, 15; the clipping mixer of eq. (10)) and
the metric accumulators of ``sitl/batch.py``, compiled by numba to machine code, once, and
cached on disk (``__pycache__``). Scope: the ANTSMC as printed with the paper's mixer (no
saturation-aware options), forward Euler, the ``paper-helix`` and ``hold`` scenarios; the
callers fall back to the Python paths for anything else.

Why a new dependency (numba, with llvmlite): the Python per-step overhead of the fast paths,
about 70 us per step, is the whole cost of a run; a compiled loop removes it (figures in the
README, "Performance"). Results equal the Python fast path to rounding (tests: 1e-9 relative
along the trajectory; libm is the same, numba only reorders nothing it is not told to).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

try:
    from numba import njit

    AVAILABLE = True
except ImportError:  # the Python fast paths remain; callers check AVAILABLE
    AVAILABLE = False

    def njit(*args: object, **kwargs: object) -> object:  # type: ignore[no-redef]
        def wrap(f: object) -> object:
            return f
        return wrap

from autopilot.core.allocation import thrust_authority
from autopilot.core.currents import CurrentModel
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet

SCENARIOS = {"paper-helix": 0, "hold": 1}
# rmse, max, att x3, reach, sat, chatter, T^2, peak x6, exceeded, final eta x6
N_METRICS = 1 + 1 + 3 + 1 + 1 + 1 + 1 + 6 + 1 + 6


def supported(params: ParamSet, controller: str, scenario: str) -> bool:
    from sitl.batch import vectorised  # the same scope as the vectorised batch

    return AVAILABLE and scenario in SCENARIOS and vectorised(params, controller)


@njit(cache=True, inline="always")
def _sig(x: float, a: float) -> float:
    return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0


@njit(cache=True, inline="always")
def _wrap(a: float) -> float:
    w = np.fmod(a + math.pi, 2.0 * math.pi)  # (C fmod, exact, as math.fmod)
    if w < 0.0:
        w += 2.0 * math.pi
    w -= math.pi
    return w + 2.0 * math.pi if w <= -math.pi else w


@njit(cache=True)
def run(md: np.ndarray, inertia: np.ndarray, added: np.ndarray, lin: np.ndarray,
        quad: np.ndarray, mass: float, weight: float, buoy: float, rbz: float, height: float,
        free_surface: bool, al: np.ndarray, be: np.ndarray, K2: np.ndarray, ka: np.ndarray,
        mu_s: np.ndarray, kmin: np.ndarray, K10: np.ndarray, Binv: np.ndarray, Bm: np.ndarray,
        lim: float, cur_model: int, kappa: float, cur_mu: float, cur_ab: np.ndarray,
        w: np.ndarray, n: int, dt: float, scenario: int, eta0: np.ndarray, nu0: np.ndarray,
        authority: np.ndarray, t_settle: float, s_band: float, log: bool,
        L_eta: np.ndarray, L_nu: np.ndarray, L_ref: np.ndarray, L_T: np.ndarray,
        L_sat: np.ndarray, L_K1: np.ndarray, L_s: np.ndarray, L_vc: np.ndarray,
        metrics: np.ndarray) -> int:
    """One run of n steps; returns the number of steps done (< n: diverged there)."""
    eta = eta0.copy()
    nu = nu0.copy()
    K1 = K10.copy()
    rate = np.zeros(6)
    have_rate = False
    U = 0.0
    tau = np.zeros(6)
    s = np.zeros(6)
    T = np.zeros(6)
    T_prev = np.zeros(6)
    sat = np.zeros(6, dtype=np.bool_)
    ref = np.zeros(6)
    ref_d = np.zeros(6)
    ref_dd = np.zeros(6)
    ed = np.zeros(6)
    acc = np.zeros(6)
    f = np.zeros(6)
    wv = np.zeros(6)
    h = np.zeros(6)
    wr = np.zeros(6)
    vc = np.zeros(3)
    sq_err, late_n, max_err = 0.0, 0, 0.0
    sq_all, max_all = 0.0, 0.0
    max_att = np.zeros(3)
    att_all = np.zeros(3)
    reach = np.nan
    sat_steps, chatter, t_sq = 0.0, 0.0, 0.0
    peak = np.zeros(6)
    exceeded = False
    # 0.5 as a value the compiler cannot see: pow(x, 0.5) stays a libm pow call, as in Python,
    # instead of being rewritten as sqrt (which may differ by one unit in the last place)
    half = 0.5 + 0.0 * al[0]
    for k in range(n):
        t = k * dt
        # reference: eq. (29) with ERRATA 11, or hold the initial pose
        if scenario == 0:
            s4, c4 = math.sin(t / 4.0), math.cos(t / 4.0)
            s80, c80 = math.sin(t / 80.0), math.cos(t / 80.0)
            ref[0], ref[1], ref[2] = 2.0 * s4 + 0.5, 2.0 * c4, 2.0 * s80 + 0.5
            ref[3] = ref[4] = ref[5] = 0.0
            ref_d[0], ref_d[1], ref_d[2] = 0.5 * c4, -0.5 * s4, c80 / 40.0
            ref_dd[0], ref_dd[1], ref_dd[2] = -0.125 * s4, -0.125 * c4, -s80 / 3200.0
        else:
            for i in range(6):
                ref[i] = eta0[i]
        # ANTSMC: K1 advanced over the interval with the rate of the previous sample
        if have_rate:
            dtc = t - (k - 1) * dt  # the interval the controller sees (as ControlLoop)
            for i in range(6):
                K1[i] = K1[i] + dtc * rate[i]
        cf, sf = math.cos(eta[3]), math.sin(eta[3])
        ct, st = math.cos(eta[4]), math.sin(eta[4])
        cp, sp = math.cos(eta[5]), math.sin(eta[5])
        R0, R1, R2 = cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st
        R3, R4, R5 = sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf
        R6, R7, R8 = -st, ct * sf, ct * cf
        u, v, ww, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
        tt = st / ct
        ed[0] = R0 * u + R1 * v + R2 * ww
        ed[1] = R3 * u + R4 * v + R5 * ww
        ed[2] = R6 * u + R7 * v + R8 * ww
        ed[3] = p + sf * tt * q + cf * tt * r
        ed[4] = cf * q - sf * r
        ed[5] = (sf * q + cf * r) / ct
        a0, a1, a2 = md[0] * u, md[1] * v, md[2] * ww
        b0, b1, b2 = md[3] * p, md[4] * q, md[5] * r
        c0 = q * a2 - r * a1
        c1 = r * a0 - p * a2
        c2_ = p * a1 - q * a0
        c3 = v * a2 - ww * a1 + q * b2 - r * b1
        c4_ = ww * a0 - u * a2 + r * b0 - p * b2
        c5 = u * a1 - v * a0 + p * b1 - q * b0
        wb = weight - buoy
        g0, g1, g2 = wb * st, -wb * ct * sf, -wb * ct * cf
        g3, g4 = -rbz * buoy * ct * sf, -rbz * buoy * st
        acc[0] = (-c0 + (lin[0] + quad[0] * abs(u)) * u - g0) / md[0]
        acc[1] = (-c1 + (lin[1] + quad[1] * abs(v)) * v - g1) / md[1]
        acc[2] = (-c2_ + (lin[2] + quad[2] * abs(ww)) * ww - g2) / md[2]
        acc[3] = (-c3 + (lin[3] + quad[3] * abs(p)) * p - g3) / md[3]
        acc[4] = (-c4_ + (lin[4] + quad[4] * abs(q)) * q - g4) / md[4]
        acc[5] = (-c5 + (lin[5] + quad[5] * abs(r)) * r - 0.0) / md[5]
        wx0, wx1, wx2 = q * ww - r * v, r * u - p * ww, p * v - q * u
        phd, thd = ed[3], ed[4]
        cc = ct * ct
        jd3 = (cf * tt * q - sf * tt * r) * phd + (sf / cc * q + cf / cc * r) * thd
        jd4 = (-sf * q - cf * r) * phd
        jd5 = (cf / ct * q - sf / ct * r) * phd + (sf * st / cc * q + cf * st / cc * r) * thd
        f[0] = (R0 * acc[0] + R1 * acc[1] + R2 * acc[2] + R0 * wx0 + R1 * wx1 + R2 * wx2)
        f[1] = (R3 * acc[0] + R4 * acc[1] + R5 * acc[2] + R3 * wx0 + R4 * wx1 + R5 * wx2)
        f[2] = (R6 * acc[0] + R7 * acc[1] + R8 * acc[2] + R6 * wx0 + R7 * wx1 + R8 * wx2)
        f[3] = acc[3] + sf * tt * acc[4] + cf * tt * acc[5] + jd3
        f[4] = cf * acc[4] - sf * acc[5] + jd4
        f[5] = (sf * acc[4] + cf * acc[5]) / ct + jd5
        for i in range(6):
            e = ref[i] - eta[i]
            if i >= 3:
                e = _wrap(e)
            e_dot = ref_d[i] - ed[i]
            si = e + al[i] * _sig(e_dot, be[i])
            s[i] = si
            delta = _sig(e_dot, 2.0 - be[i]) / (al[i] * be[i])
            u_a = -K1[i] * _sig(si, half) - K2[i] * si
            wv[i] = ref_dd[i] - f[i] + delta - u_a
        x0 = R0 * wv[0] + R3 * wv[1] + R6 * wv[2]
        x1 = R1 * wv[0] + R4 * wv[1] + R7 * wv[2]
        x2 = R2 * wv[0] + R5 * wv[1] + R8 * wv[2]
        x3 = wv[3] - st * wv[5]
        x4 = cf * wv[4] + ct * sf * wv[5]
        x5 = -sf * wv[4] + ct * cf * wv[5]
        tau[0], tau[1], tau[2] = md[0] * x0, md[1] * x1, md[2] * x2
        tau[3], tau[4], tau[5] = md[3] * x3, md[4] * x4, md[5] * x5
        # adaptation law (28) as printed (ERRATA 9)
        for i in range(6):
            if K1[i] > kmin[i]:
                d = abs(s[i]) - mu_s[i]
                rate[i] = ka[i] * (1.0 if d > 0 else -1.0 if d < 0 else 0.0)
            else:
                rate[i] = kmin[i]
        have_rate = True
        finite = True
        for i in range(6):
            if not math.isfinite(tau[i]):
                finite = False
        if not finite:
            for i in range(6):
                tau[i] = 0.0
        # mixer: T = B^-1 tau, clipped
        any_sat = False
        for j in range(6):
            x = (Binv[j, 0] * tau[0] + Binv[j, 1] * tau[1] + Binv[j, 2] * tau[2]
                 + Binv[j, 3] * tau[3] + Binv[j, 4] * tau[4] + Binv[j, 5] * tau[5])
            if x > lim:
                T[j], sat[j] = lim, True
            elif x < -lim:
                T[j], sat[j] = -lim, True
            else:
                T[j], sat[j] = x, False
            any_sat = any_sat or sat[j]
        # current over this step: V_c = U_c + kappa (or kappa, or 0)
        Vc = 0.0 if cur_model == 0 else kappa if cur_model == 1 else U + kappa
        vc[0] = Vc * cur_ab[0] * cur_ab[1]  # (autopilot.core.currents.current_ned)
        vc[1] = Vc * cur_ab[2]
        vc[2] = Vc * cur_ab[3] * cur_ab[1]
        if log:
            for i in range(6):
                L_eta[k, i], L_nu[k, i], L_ref[k, i] = eta[i], nu[i], ref[i]
                L_T[k, i], L_sat[k, i], L_K1[k, i], L_s[k, i] = T[i], sat[i], K1[i], s[i]
            for i in range(3):
                L_vc[k, i] = vc[i]
        # metrics of row k (sitl.metrics / sitl.batch definitions)
        d2 = 0.0
        for i in range(3):
            d2 += (ref[i] - eta[i]) ** 2
        dist = math.sqrt(d2)
        if t >= t_settle - 1e-9:
            sq_err += d2
            late_n += 1
            max_err = max(max_err, dist)
            for i in range(3):
                max_att[i] = max(max_att[i], abs(_wrap(ref[3 + i] - eta[3 + i])))
        sq_all += d2
        max_all = max(max_all, dist)
        for i in range(3):
            att_all[i] = max(att_all[i], abs(_wrap(ref[3 + i] - eta[3 + i])))
        if math.isnan(reach):
            inside = True
            for i in range(6):
                if not abs(s[i]) < s_band:
                    inside = False
            if inside:
                reach = t
        if any_sat:
            sat_steps += 1.0
        if k > 0:
            for i in range(6):
                chatter += abs(T[i] - T_prev[i])
        for i in range(6):
            T_prev[i] = T[i]
            t_sq += T[i] * T[i]
        # gamma of eq. (20) for an irrotational current, body frame (sitl.batch._disturbance)
        bv0 = R0 * vc[0] + R3 * vc[1] + R6 * vc[2]
        bv1 = R1 * vc[0] + R4 * vc[1] + R7 * vc[2]
        bv2 = R2 * vc[0] + R5 * vc[1] + R8 * vc[2]
        gam0 = -(lin[0] + quad[0] * abs(bv0)) * bv0
        gam1 = -(lin[1] + quad[1] * abs(bv1)) * bv1
        gam2 = -(lin[2] + quad[2] * abs(bv2)) * bv2
        aa0, aa1, aa2 = added[0] * bv0, added[1] * bv1, added[2] * bv2
        gam3, gam4, gam5 = bv1 * aa2 - bv2 * aa1, bv2 * aa0 - bv0 * aa2, bv0 * aa1 - bv1 * aa0
        gam = (gam0, gam1, gam2, gam3, gam4, gam5)
        for i in range(6):
            peak[i] = max(peak[i], abs(gam[i]))
            if abs(gam[i]) > authority[i]:
                exceeded = True
        # plant: eq. (19) with the body-frame current and the free surface; forward Euler
        for j in range(6):
            wr[j] = (Bm[j, 0] * T[0] + Bm[j, 1] * T[1] + Bm[j, 2] * T[2] + Bm[j, 3] * T[3]
                     + Bm[j, 4] * T[4] + Bm[j, 5] * T[5])
        ur = u - (R0 * vc[0] + R3 * vc[1] + R6 * vc[2])
        vr = v - (R1 * vc[0] + R4 * vc[1] + R7 * vc[2])
        wr_ = ww - (R2 * vc[0] + R5 * vc[1] + R8 * vc[2])
        a0, a1, a2 = mass * u, mass * v, mass * ww
        b0, b1, b2 = inertia[0] * p, inertia[1] * q, inertia[2] * r
        h[0] = q * a2 - r * a1
        h[1] = r * a0 - p * a2
        h[2] = p * a1 - q * a0
        h[3] = q * b2 - r * b1
        h[4] = r * b0 - p * b2
        h[5] = p * b1 - q * b0
        a0, a1, a2 = added[0] * ur, added[1] * vr, added[2] * wr_
        b0, b1, b2 = added[3] * p, added[4] * q, added[5] * r
        h[0] += q * a2 - r * a1
        h[1] += r * a0 - p * a2
        h[2] += p * a1 - q * a0
        h[3] += vr * a2 - wr_ * a1 + q * b2 - r * b1
        h[4] += wr_ * a0 - ur * a2 + r * b0 - p * b2
        h[5] += ur * a1 - vr * a0 + p * b1 - q * b0
        nr = (ur, vr, wr_, p, q, r)
        for i in range(6):
            x = nr[i]
            h[i] -= (lin[i] + quad[i] * abs(x)) * x
        sub = 1.0
        if free_surface:
            sub = 1.0 if eta[2] >= 0.0 else max(0.0, 1.0 + eta[2] / height)
        Bs = buoy * sub
        wbs = weight - Bs
        h[0] += wbs * st
        h[1] += -wbs * ct * sf
        h[2] += -wbs * ct * cf
        h[3] += -rbz * Bs * ct * sf
        h[4] += -rbz * Bs * st
        e0, e1, e2, e3, e4, e5 = ed[0], ed[1], ed[2], ed[3], ed[4], ed[5]
        for i in range(6):
            nu[i] = nu[i] + dt * ((wr[i] - h[i]) / md[i])
        eta[0] += dt * e0
        eta[1] += dt * e1
        eta[2] += dt * e2
        eta[3] += dt * e3
        eta[4] += dt * e4
        eta[5] += dt * e5
        if cur_model == 2:
            U = U + dt * (-cur_mu * U + w[k])
        ok = True
        for i in range(6):
            if not (math.isfinite(eta[i]) and math.isfinite(nu[i])):
                ok = False
        if not ok:
            return k + 1
    if late_n == 0:
        sq_err, late_n, max_err = sq_all, n, max_all
        for i in range(3):
            max_att[i] = att_all[i]
    metrics[0] = math.sqrt(sq_err / late_n)
    metrics[1] = max_err
    metrics[2], metrics[3], metrics[4] = max_att[0], max_att[1], max_att[2]
    metrics[5] = reach
    metrics[6] = sat_steps / n
    metrics[7] = chatter / max(n - 1, 1)
    metrics[8] = t_sq / (6 * n)
    for i in range(6):
        metrics[9 + i] = peak[i]
    metrics[15] = 1.0 if exceeded else 0.0
    for i in range(6):
        metrics[16 + i] = eta[i]
    return n


def constants(params: ParamSet) -> tuple[Any, ...]:
    m = config.vehicle_model(params)
    geom = config.thruster_geometry(params)
    g = config.antsmc_gains(params)
    c = config.current_params(params)

    def f(x: object) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(x, dtype=float))

    code = {CurrentModel.OFF: 0, CurrentModel.CONSTANT: 1, CurrentModel.GAUSS_MARKOV: 2}
    ab = f([math.cos(c.alpha_c), math.cos(c.beta_c), math.sin(c.beta_c), math.sin(c.alpha_c)])
    return (f(np.diag(m.M)), f(m.inertia), f(m.added_mass), f(m.lin_damping),
            f(m.quad_damping), float(m.mass), float(m.weight), float(m.buoyancy),
            float(m.r_bz), float(m.height), bool(m.free_surface), f(g.alpha), f(g.beta),
            f(g.K2), f(g.k_alpha), f(g.mu), f(g.K_min), f(g.K1_0), f(geom.B_inv), f(geom.B),
            float(geom.thrust_max), code[c.model], float(c.kappa), float(c.mu), ab,
            thrust_authority(geom).astype(float))


def noise(params: ParamSet, seed: int, n: int) -> np.ndarray:
    """w_k of the run: the draws of sitl.current_source.CurrentSource (default_rng(seed))."""
    c = config.current_params(params)
    if c.model != CurrentModel.GAUSS_MARKOV:
        return np.zeros(n)
    return c.sigma * np.random.default_rng(seed).standard_normal(n)


def run_one(params: ParamSet, n: int, scenario: str, seed: int, eta0: np.ndarray,
            nu0: np.ndarray, log: bool, consts: tuple[Any, ...] | None = None
            ) -> tuple[int, np.ndarray, dict[str, np.ndarray]]:
    """(steps done, metrics vector, logs) of one run; logs are empty arrays without ``log``.
    ``consts``: ``constants(params)`` when many runs share the parameters."""
    from sitl.metrics import S_BAND, T_SETTLE

    rows = n if log else 1
    logs = {k: np.zeros((rows, 6)) for k in ("eta", "nu", "eta_d", "thrust", "K1", "s")}
    logs["saturated"] = np.zeros((rows, 6), dtype=np.bool_)
    logs["vc_ned"] = np.zeros((rows, 3))
    metrics = np.zeros(N_METRICS)
    c = constants(params) if consts is None else consts
    done = run(*c[:-1], noise(params, seed, n), n, float(params["SIM_DT"]),  # type: ignore[call-arg]
               SCENARIOS[scenario], np.asarray(eta0, dtype=float), np.asarray(nu0, dtype=float),
               c[-1], T_SETTLE, S_BAND, log, logs["eta"],
               logs["nu"], logs["eta_d"], logs["thrust"], logs["saturated"], logs["K1"],
               logs["s"], logs["vc_ned"], metrics)
    return int(done), metrics, logs
