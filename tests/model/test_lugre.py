"""LuGre friction, original (7)-(9) and continuous (10)-(18): derivatives, boundedness, the
classic behaviours of Canudas de Wit et al. (1995), the kv -> inf limit and jit equivalence.

Equation numbers are those of ``docs/model.md`` (which follows Sobczyk et al.
2016). "Canudas 1995" is C. Canudas de Wit, H. Olsson, K. J. Astrom, P. Lischinsky, "A new
model for control of systems with friction", IEEE Trans. Automatic Control 40(3), 1995.
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from jit_equivalence import assert_jit_matches_python, public_jitted
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from lugretool.model import lugre
from lugretool.model.lugre import (
    MODEL_CODES,
    continuous_force_rate,
    continuous_z_accel,
    continuous_z_rate,
    lugre_force,
    lugre_g,
    lugre_g_rate,
    lugre_z_rate,
    smooth_sign,
    smooth_sign_rate,
    static_friction_map,
    stribeck_curve,
    z_rate,
)

# (sigma0 [N/m], sigma1 [N s/m], sigma2 [N s/m], Fc [N], Fs [N], vs [m/s])
PAPER_NOMINAL = (4500.0, 93.1, 89.9, 64.3, 75.0, 0.02)  # docs/model.md section 3, initial estimates
BENCH_TRUTH = (5.0e4, 150.0, 89.9, 64.3, 75.0, 0.02)  # docs/model.md section 3, simulated bench
CANUDAS = (1.0e5, math.sqrt(1.0e5), 0.4, 1.0, 1.5, 1.0e-3)  # Canudas 1995, Sec. "simulations"
FRICTION_SETS = (PAPER_NOMINAL, BENCH_TRUTH, CANUDAS)

HYPOTHESIS = settings(max_examples=60, deadline=None)


def _floats(low, high):
    return st.floats(low, high, allow_subnormal=False)


def _signed(smallest, largest):
    """0 or a magnitude in [smallest, largest] of either sign: physical sizes only (1e-300 m/s
    amplitudes merely underflow)."""
    magnitude = st.floats(smallest, largest)
    return st.one_of(st.just(0.0), magnitude, magnitude.map(lambda x: -x))


# ---------------------------------------------------------------------------------------------
# 1. derivatives (12)-(18) against central differences of (9)-(10)
#
# Each rate is compared with the 5-point central difference
#     D = (q(-2h) - 8 q(-h) + 8 q(h) - q(2h)) / (12 h)
# of the quantity q(s) along a smooth trajectory, evaluated at s = 0 (the trajectory is shifted
# so that the point of interest is s = 0: then s = +-h, +-2h are exact and no precision is lost
# in t + h). Its truncation error is h^4/30 |q^(5)|. With T the shortest time scale of the
# trajectory (1/omega of the sinusoids, and the time v takes to cross the velocity scale
# min(vs, |v| + 1/kv) of exp(-(v/vs)^2) and atan(kv v)) we have |q^(5)| ~ C M / T^5 with M the
# magnitude of the terms of q over |s| <= T and C = O(10) (the 5th derivative of atan at 0 is
# 24), so with h = 1e-3 T the truncation error is ~1e-12 M / T. Rounding in q is ~eps M per evaluation,
# i.e. 1.5 eps M / h ~ 3.3e-13 M / T in D. The test asks
#     |D - exact| <= 1e-6 |exact| + 1e-10 M / T,
# i.e. a relative error below 1e-6 wherever the rate is not accidentally tiny compared with its
# natural size M / T (e.g. where vd = 0); the absolute floor is ~300x the rounding bound. The
# continuous model has no singular point (S0, S2 and g are analytic), so no velocity is excluded.


def _five_point(q, h):
    return (q(-2.0 * h) - 8.0 * q(-h) + 8.0 * q(h) - q(2.0 * h)) / (12.0 * h)


def _assert_rate(exact, q, h, time_scale, magnitude):
    """``magnitude(s)``: the size of the terms of q(s). M is its max over the stencil and over
    s in [-T, T] (the neighbourhood whose size sets q^(5); a q that vanishes to high order at
    s = 0 still has its natural size there)."""
    approx = _five_point(q, h)
    points = [k * h for k in (-2.0, -1.0, 1.0, 2.0)]
    points += list(np.linspace(-1.0, 1.0, 9) * time_scale)
    big_m = max(magnitude(s) for s in points)
    tolerance = 1e-6 * abs(exact) + 1e-10 * big_m / time_scale
    assert abs(approx - exact) <= tolerance, (exact, approx, tolerance)


@st.composite
def trajectories(draw):
    """v(s) = a0 + a1 sin(w s + phi) and z(s) = z0 + zd0 sin(w2 s)/w2 + c (1 - cos(w2 s)).

    z'(0) = zd0 is either free or the model's own rate continuous_z_rate(v(0), z0) (z following
    zd at the point of evaluation, which is all a first derivative sees).
    """
    sigma0, sigma1, sigma2, fc, fs, vs = draw(st.sampled_from(FRICTION_SETS))
    kv = 10.0 ** draw(_floats(1.0, 5.0))
    a0 = draw(_signed(1e-9, 0.3))
    a1 = draw(st.one_of(st.just(0.0), _floats(1e-6, 0.3)))
    w = draw(_floats(0.1, 20.0))
    phi = draw(_floats(0.0, 2.0 * math.pi))
    w2 = draw(_floats(0.1, 20.0))
    z_max = fs / sigma0
    z0 = draw(_signed(1e-9, 1.0)) * z_max
    c = draw(_signed(1e-9, 1.0)) * z_max
    v0 = a0 + a1 * math.sin(phi)
    if draw(st.booleans()):
        zd0 = continuous_z_rate(v0, z0, sigma0, fc, fs, vs, kv)
    else:
        zd0 = draw(_signed(1e-9, 1.0)) * z_max * w2
    return dict(
        sigma0=sigma0,
        sigma1=sigma1,
        sigma2=sigma2,
        fc=fc,
        fs=fs,
        vs=vs,
        kv=kv,
        a0=a0,
        a1=a1,
        w=w,
        phi=phi,
        w2=w2,
        z0=z0,
        zd0=zd0,
        c=c,
    )


class _Trajectory:
    def __init__(self, d):
        self.__dict__.update(d)
        self.v0 = self.v(0.0)
        self.vd0 = self.a1 * self.w * math.cos(self.phi)
        velocity_scale = min(self.vs, abs(self.v0) + 1.0 / self.kv)
        scale = min(1.0 / self.w, 1.0 / self.w2)
        if self.a1 * self.w > 0.0:
            scale = min(scale, velocity_scale / (self.a1 * self.w))
        self.time_scale = scale
        self.h = 1e-3 * scale

    def v(self, s):
        return self.a0 + self.a1 * math.sin(self.w * s + self.phi)

    def z(self, s):
        return self.z0 + self.zd0 * math.sin(self.w2 * s) / self.w2 + self.c * (1.0 - math.cos(self.w2 * s))

    def g_args(self):
        return self.sigma0, self.fc, self.fs, self.vs

    def z_rate(self, s):
        return continuous_z_rate(self.v(s), self.z(s), *self.g_args(), self.kv)

    def z_rate_magnitude(self, s):
        v, z = self.v(s), self.z(s)
        s0 = smooth_sign(v, self.kv)
        g = lugre_g(v, *self.g_args())
        return abs(v * s0 * s0) + abs(v * s0 * z / g)


@HYPOTHESIS
@given(trajectories())
def test_smooth_sign_rate_is_derivative_of_smooth_sign(d):
    """(15): S0d = 2 kv vd / (pi (1 + (kv v)^2)) = d/dt (2/pi) atan(kv v(t))."""
    tr = _Trajectory(d)
    exact = smooth_sign_rate(tr.v0, tr.vd0, tr.kv)
    _assert_rate(
        exact, lambda s: smooth_sign(tr.v(s), tr.kv), tr.h, tr.time_scale, lambda s: abs(smooth_sign(tr.v(s), tr.kv))
    )


@HYPOTHESIS
@given(trajectories())
def test_lugre_g_rate_is_derivative_of_g(d):
    """(18): gd = d/dt g(v(t)) with g from (8)."""
    tr = _Trajectory(d)
    exact = lugre_g_rate(tr.v0, tr.vd0, *tr.g_args())
    _assert_rate(
        exact, lambda s: lugre_g(tr.v(s), *tr.g_args()), tr.h, tr.time_scale, lambda s: lugre_g(tr.v(s), *tr.g_args())
    )


@HYPOTHESIS
@given(trajectories())
def test_continuous_z_accel_is_derivative_of_z_rate(d):
    """(13)-(18): zdd = d/dt [v S1 - (S2/g) z] along (v(t), z(t)) with z' = the given z_rate."""
    tr = _Trajectory(d)
    exact = continuous_z_accel(tr.v0, tr.vd0, tr.z0, tr.zd0, *tr.g_args(), tr.kv)
    _assert_rate(exact, tr.z_rate, tr.h, tr.time_scale, tr.z_rate_magnitude)


@HYPOTHESIS
@given(trajectories())
def test_continuous_force_rate_is_derivative_of_force(d):
    """(12): fd = sigma0 zd + sigma1 zdd + sigma2 vd = d/dt of (9) f = sigma0 z + sigma1 zd +
    sigma2 v, with zd from (10) and zdd from (13)."""
    tr = _Trajectory(d)
    s1, s2 = tr.sigma1, tr.sigma2
    z_accel = continuous_z_accel(tr.v0, tr.vd0, tr.z0, tr.zd0, *tr.g_args(), tr.kv)
    exact = continuous_force_rate(tr.zd0, z_accel, tr.vd0, tr.sigma0, s1, s2)

    def force(s):
        return lugre_force(tr.z(s), tr.z_rate(s), tr.v(s), tr.sigma0, s1, s2)

    def magnitude(s):
        return tr.sigma0 * abs(tr.z(s)) + s1 * tr.z_rate_magnitude(s) + s2 * abs(tr.v(s))

    _assert_rate(exact, force, tr.h, tr.time_scale, magnitude)


def test_derivative_check_detects_a_wrong_formula():
    """The tolerance of the finite-difference checks is tight enough to see a formula error:
    dropping the Gd z term of (13) is caught at a generic point."""
    tr = _Trajectory(
        dict(
            sigma0=4500.0,
            sigma1=93.1,
            sigma2=89.9,
            fc=64.3,
            fs=75.0,
            vs=0.02,
            kv=1000.0,
            a0=0.01,
            a1=0.05,
            w=3.0,
            phi=0.4,
            w2=2.0,
            z0=0.01,
            zd0=0.003,
            c=0.0,
        )
    )
    exact = continuous_z_accel(tr.v0, tr.vd0, tr.z0, tr.zd0, *tr.g_args(), tr.kv)
    s0 = smooth_sign(tr.v0, tr.kv)
    g = lugre_g(tr.v0, *tr.g_args())
    s2_rate = smooth_sign_rate(tr.v0, tr.vd0, tr.kv) * tr.v0 + s0 * tr.vd0
    g_rate = lugre_g_rate(tr.v0, tr.vd0, *tr.g_args())
    big_g_rate = (s2_rate * g - tr.v0 * s0 * g_rate) / (g * g)
    wrong = exact + big_g_rate * tr.z0
    _assert_rate(exact, tr.z_rate, tr.h, tr.time_scale, tr.z_rate_magnitude)
    with pytest.raises(AssertionError):
        _assert_rate(wrong, tr.z_rate, tr.h, tr.time_scale, tr.z_rate_magnitude)


# ---------------------------------------------------------------------------------------------
# 2. boundedness: |z(0)| <= Fs/sigma0 implies |z(t)| <= Fs/sigma0 (docs/model.md section 3)
#
# Why it holds: g(v) <= Fs/sigma0, so at z = Fs/sigma0 the original rate v - |v| z/g is <= 0
# for either sign of v, and the continuous rate v S0 (S0 - z/g) is <= 0 since v S0 >= 0 and
# |S0| < 1 <= z/g (and symmetrically at -Fs/sigma0). Fixed-step RK4 keeps this property up to
# rounding: with frozen v a step multiplies z - g(v) sign(v) by the 4th-order Taylor polynomial of
# exp(-x), which lies in (0, 1) for x = dt |v|/g > 0 (the step is chosen with x <= 0.2). Allowed
# margin: 1e-12 relative (a few ulps of accumulated rounding over the steps near the bound).


@numba.njit(cache=False)
def _rk4_peak_abs_z(
    model, z0, durations, offsets, amplitudes, omegas, phases, sigma0, coulomb, static, stribeck_velocity, kv, dt_max
):
    """RK4 of zd = z_rate(model, v(t), z) with v piecewise v_k(t) = c0 + c1 sin(w t + phi)
    (jumps between pieces; steps end on piece boundaries). Returns max |z| over the steps."""
    z = z0
    peak = abs(z0)
    for k in range(durations.size):
        n = int(math.ceil(durations[k] / dt_max))
        dt = durations[k] / n
        for i in range(n):
            t = i * dt
            va = offsets[k] + amplitudes[k] * math.sin(omegas[k] * t + phases[k])
            vm = offsets[k] + amplitudes[k] * math.sin(omegas[k] * (t + 0.5 * dt) + phases[k])
            vb = offsets[k] + amplitudes[k] * math.sin(omegas[k] * (t + dt) + phases[k])
            k1 = z_rate(model, va, z, sigma0, coulomb, static, stribeck_velocity, kv)
            k2 = z_rate(model, vm, z + 0.5 * dt * k1, sigma0, coulomb, static, stribeck_velocity, kv)
            k3 = z_rate(model, vm, z + 0.5 * dt * k2, sigma0, coulomb, static, stribeck_velocity, kv)
            k4 = z_rate(model, vb, z + dt * k3, sigma0, coulomb, static, stribeck_velocity, kv)
            z += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            peak = max(peak, abs(z))
    return peak


@st.composite
def velocity_histories(draw):
    n = draw(st.integers(1, 6))
    pieces = [
        (
            draw(st.floats(0.01, 0.2)),
            draw(st.floats(-0.5, 0.5)),
            draw(st.floats(0.0, 0.5)),
            draw(st.floats(0.0, 60.0)),
            draw(st.floats(0.0, 2.0 * math.pi)),
        )
        for _ in range(n)
    ]
    return tuple(np.array(column, dtype=np.float64) for column in zip(*pieces, strict=True))


@settings(max_examples=100, deadline=None)
@given(
    model=st.sampled_from(sorted(MODEL_CODES)),
    history=velocity_histories(),
    sigma0=st.floats(1e3, 1e5),
    coulomb=st.floats(1.0, 100.0),
    static_ratio=st.floats(1.0, 3.0),
    stribeck_velocity=st.floats(1e-4, 0.1),
    log_kv=st.floats(1.0, 5.0),
    start=st.one_of(st.sampled_from([-1.0, 1.0, 0.0]), st.floats(-1.0, 1.0)),
)
def test_bristle_deflection_stays_bounded(
    model, history, sigma0, coulomb, static_ratio, stribeck_velocity, log_kv, start
):
    static = coulomb * static_ratio
    bound = static / sigma0
    durations, offsets, amplitudes, omegas, phases = history
    v_max = float(np.max(np.abs(offsets) + amplitudes))
    g_min = coulomb / sigma0
    dt_max = 1e-4 if v_max == 0.0 else min(1e-4, 0.2 * g_min / v_max)
    peak = _rk4_peak_abs_z(
        MODEL_CODES[model],
        start * bound,
        durations,
        offsets,
        amplitudes,
        omegas,
        phases,
        sigma0,
        coulomb,
        static,
        stribeck_velocity,
        10.0**log_kv,
        dt_max,
    )
    assert peak <= bound * (1.0 + 1e-12)


# ---------------------------------------------------------------------------------------------
# 3. Canudas 1995 behaviours of the original model (and (a) of the continuous one)

SIGMA0, SIGMA1, SIGMA2, FC, FS, VS = CANUDAS
Z_STATIC = FS / SIGMA0  # 1.5e-5 m


def _canudas_map(v):
    """Canudas 1995, eq. (5) with sigma2 v: Fc + (Fs - Fc) exp(-(v/vs)^2), signed, + sigma2 v."""
    return math.copysign(FC + (FS - FC) * math.exp(-((v / VS) ** 2)), v) + SIGMA2 * v


def _steady_z(rate, v):
    """Integrate zd = rate(v, z) at constant v from z = 0 over 60 time constants g/|v|."""
    tau = lugre_g(v, SIGMA0, FC, FS, VS) / abs(v)
    sol = solve_ivp(lambda t, y: [rate(v, y[0])], (0.0, 60.0 * tau), [0.0], method="LSODA", rtol=1e-12, atol=1e-20)
    assert sol.success
    return float(sol.y[0, -1])


VELOCITIES = (1e-4, 5e-4, 1e-3, 2e-3, 1e-2, 0.1, 1.0)


@pytest.mark.parametrize("v", VELOCITIES + tuple(-v for v in VELOCITIES))
def test_canudas_steady_sliding_force_original(v):
    """Canudas 1995 eq. (5): at constant v the steady force of (7)-(9) is the static map."""
    expected = _canudas_map(v)
    assert static_friction_map(v, FC, FS, VS, SIGMA2) == pytest.approx(expected, rel=1e-14)
    # z_ss = g(v) sign(v) makes (7) vanish
    z_ss = math.copysign(lugre_g(v, SIGMA0, FC, FS, VS), v)
    assert abs(lugre_z_rate(v, z_ss, SIGMA0, FC, FS, VS)) <= 1e-15 * abs(v)
    # and is where integration of (7) from z = 0 ends up (error exp(-60) + solver tolerance)
    z = _steady_z(lambda vel, zz: lugre_z_rate(vel, zz, SIGMA0, FC, FS, VS), v)
    force = lugre_force(z, lugre_z_rate(v, z, SIGMA0, FC, FS, VS), v, SIGMA0, SIGMA1, SIGMA2)
    assert force == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("v", (1e-4, 1e-3, 1e-2, 0.1, -1e-3, -0.1))
def test_canudas_steady_sliding_force_continuous_large_kv(v):
    """Continuous model (10) with kv = 1e6: its steady z is g S0 (zd = 0), so the steady force
    differs from the map by sigma0 g (1 - |S0|) = sigma0 g (2/pi) atan(1/(kv |v|))
    <= 2 Fs / (pi kv |v|) (at most 0.95 % of Fs here)."""
    kv = 1e6
    expected = _canudas_map(v)
    z = _steady_z(lambda vel, zz: continuous_z_rate(vel, zz, SIGMA0, FC, FS, VS, kv), v)
    zd = continuous_z_rate(v, z, SIGMA0, FC, FS, VS, kv)
    force = lugre_force(z, zd, v, SIGMA0, SIGMA1, SIGMA2)
    bound = 2.0 * FS / (math.pi * kv * abs(v))
    assert abs(force - expected) <= bound + 1e-9 * abs(expected)
    assert abs(force - expected) <= 0.01 * FS


def _mass_with_friction(force):
    """x'' = F(t) - f (unit mass) with f from (7)-(9); state (x, v, z)."""

    def rhs(t, y):
        x, v, z = y
        zd = lugre_z_rate(v, z, SIGMA0, FC, FS, VS)
        f = lugre_force(z, zd, v, SIGMA0, SIGMA1, SIGMA2)
        return [v, force(t, x) - f, zd]

    return rhs


def test_canudas_force_ramp_below_breakaway_gives_presliding_only():
    """Canudas 1995 (pre-sliding): a force slowly ramped to 0.95 Fs and held moves the unit mass
    by a bounded displacement of the order of Fs/sigma0 only.

    Expected size, by hand: while the mass creeps (v << vs, so g ~ Fs/sigma0 = zs), (7) gives
    dz = dx (1 - z/zs), i.e. x = -zs ln(1 - z/zs); at rest sigma0 z = F = 0.95 Fs, so
    x_end = zs ln(20) = 2.996 zs. The creep velocity (< 3e-5 m/s = 0.03 vs) and the mass
    dynamics shift this by well under 2 %. The ramp takes 10 s: a 1 s ramp breaks away (the
    creep velocity reaches ~vs/3, where g has dropped below z).
    """
    ramp_time, level = 10.0, 0.95 * FS
    rhs = _mass_with_friction(lambda t, x: level * min(t / ramp_time, 1.0))
    tolerances = dict(method="LSODA", rtol=1e-10, atol=[1e-15, 1e-13, 1e-15], dense_output=True)
    ramp = solve_ivp(rhs, (0.0, ramp_time), [0.0, 0.0, 0.0], **tolerances)
    hold = solve_ivp(rhs, (ramp_time, 3.0 * ramp_time), ramp.y[:, -1], **tolerances)
    assert ramp.success and hold.success
    x_ramp = ramp.sol(np.linspace(0.0, ramp_time, 2001))[0]
    hold_t = np.linspace(ramp_time, 3.0 * ramp_time, 4001)
    x_hold, v_hold = hold.sol(hold_t)[:2]
    peak = max(np.max(np.abs(x_ramp)), np.max(np.abs(x_hold)))
    assert peak < 3.1 * Z_STATIC
    assert x_hold[-1] == pytest.approx(math.log(20.0) * Z_STATIC, rel=0.02)
    # bounded over time: after settling the mass does not creep on
    settled = hold_t >= 1.5 * ramp_time
    assert np.ptp(x_hold[settled]) < 1e-6 * Z_STATIC
    assert np.max(np.abs(v_hold[settled])) < 1e-9


def test_canudas_spring_pull_shows_stick_slip():
    """Canudas 1995 (stick-slip): unit mass pulled through a spring k = 2 N/m whose end moves
    at 0.1 m/s. The mass sticks (|v| < 1e-4 m/s) until the spring force nears Fs, i.e. for
    about Fs/(k vp) = 7.5 s, then slips faster than the pulling speed, and the cycle repeats.
    """
    k, vp, t_end = 2.0, 0.1, 30.0
    rhs = _mass_with_friction(lambda t, x: k * (vp * t - x))
    sol = solve_ivp(
        rhs, (0.0, t_end), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-9, atol=[1e-11, 1e-11, 1e-13], dense_output=True
    )
    assert sol.success
    t = np.linspace(0.0, t_end, 30001)  # 1 ms
    v = sol.sol(t)[1]
    phase = np.where(np.abs(v) < 1e-3 * vp, "stick", np.where(v > vp, "slip", "other"))
    runs = [(name, len(list(group))) for name, group in itertools.groupby(phase)]
    # first sticking phase: ends a little before the spring force reaches Fs at 7.5 s
    assert runs[0][0] == "stick" and 7000 <= runs[0][1] <= 7500
    long_runs = [name for name, length in runs if length >= 100 and name != "other"]
    cycles = sum(1 for a, b in itertools.pairwise(long_runs) if (a, b) == ("stick", "slip"))
    assert cycles >= 4
    assert np.max(v) > 1.5 * vp


# ---------------------------------------------------------------------------------------------
# 4. kv -> inf: the continuous steady force converges to the original's


@pytest.mark.parametrize("params", (PAPER_NOMINAL, CANUDAS), ids=("paper", "canudas"))
@pytest.mark.parametrize("v", (1e-3, 5e-3, 0.02, 0.1, -0.01))
def test_continuous_steady_force_converges_to_original(params, v):
    """Steady z of (10): the root of continuous_z_rate(v, z) = 0 is z = v S1 g / S2 = g S0 (found
    here by root bracketing, not by the formula). Its force error against the original steady
    force sigma0 g sign(v) + sigma2 v is sigma0 g (2/pi) atan(1/(kv |v|)): it decreases strictly
    with kv, is below 2 sigma0 g / (pi kv |v|) <= 2 Fs / (pi kv |v|) (at kv = 1e5 and
    |v| >= 1e-3: <= 0.48 N for the paper's Fs = 75 N, 9.5e-3 N for Canudas' 1.5 N), and falls
    like 1/kv once kv |v| >> 1."""
    sigma0, sigma1, sigma2, fc, fs, vs = params
    g = lugre_g(v, sigma0, fc, fs, vs)
    z_orig = math.copysign(g, v)
    f_orig = lugre_force(z_orig, lugre_z_rate(v, z_orig, sigma0, fc, fs, vs), v, sigma0, sigma1, sigma2)
    assert f_orig == pytest.approx(static_friction_map(v, fc, fs, vs, sigma2), rel=1e-14)
    kvs = (1e2, 1e3, 1e4, 1e5)
    errors = []
    for kv in kvs:

        def rate(z, kv=kv):
            return continuous_z_rate(v, z, sigma0, fc, fs, vs, kv)

        z_ss = brentq(rate, -2.0 * fs / sigma0, 2.0 * fs / sigma0, xtol=1e-22, rtol=1e-15)
        assert z_ss == pytest.approx(g * smooth_sign(v, kv), rel=1e-12)
        f_cont = lugre_force(z_ss, rate(z_ss), v, sigma0, sigma1, sigma2)
        errors.append(abs(f_cont - f_orig))
    assert all(a > b for a, b in itertools.pairwise(errors))
    assert errors[-1] <= 2.0 * sigma0 * g / (math.pi * kvs[-1] * abs(v)) * (1.0 + 1e-9)
    if kvs[-2] * abs(v) >= 10.0:  # asymptotic regime: atan(1/x) = 1/x (1 + O(x^-2))
        assert errors[-2] / errors[-1] == pytest.approx(10.0, rel=0.01)


# ---------------------------------------------------------------------------------------------
# 7. jitted and plain-Python execution agree

_S0, _S1, _S2, _FC, _FS, _VS = PAPER_NOMINAL
_VELS = (-0.3, -0.02, -1e-4, 0.0, 3e-5, 0.015, 0.4)
JIT_TABLE = {
    "stribeck_curve": [(v, _FC, _FS, _VS) for v in _VELS],
    "stribeck_decay": [(v, _VS) for v in _VELS + (27.3 * _VS, 27.4 * _VS, -30 * _VS)],
    "static_friction_map": [(v, _FC, _FS, _VS, _S2) for v in _VELS],
    "lugre_g": [(v, _S0, _FC, _FS, _VS) for v in _VELS],
    "lugre_g_rate": [(v, 1.7, _S0, _FC, _FS, _VS) for v in _VELS],
    "lugre_z_rate": [(v, 0.011, _S0, _FC, _FS, _VS) for v in _VELS],
    "lugre_force": [(0.012, -0.03, v, _S0, _S1, _S2) for v in _VELS],
    "smooth_sign": [(v, kv) for v in _VELS for kv in (10.0, 1e3, 1e5)],
    "smooth_sign_rate": [(v, -2.3, kv) for v in _VELS for kv in (10.0, 1e3, 1e5)],
    "continuous_z_rate": [(v, -0.009, _S0, _FC, _FS, _VS, 1e3) for v in _VELS],
    "continuous_z_accel": [(v, 0.8, 0.013, -0.04, _S0, _FC, _FS, _VS, 1e3) for v in _VELS],
    "continuous_force_rate": [(0.02, -1.3, a, _S0, _S1, _S2) for a in (-2.0, 0.0, 5.0)],
    "z_rate": [(m, v, 0.007, _S0, _FC, _FS, _VS, 1e3) for m in (0, 1) for v in _VELS],
}


def test_jit_table_covers_every_public_function():
    assert sorted(JIT_TABLE) == public_jitted(lugre)


@pytest.mark.parametrize("name", sorted(JIT_TABLE))
def test_jitted_equals_python(name):
    """numba (fastmath off) and the interpreter evaluate the same IEEE operations."""
    assert_jit_matches_python(lugre, name, JIT_TABLE[name])


def test_stribeck_and_map_by_hand():
    """(8) and the static map at v = vs for the paper's values: exp(-1) = 0.36787944117144233."""
    e1 = 0.36787944117144233
    assert stribeck_curve(0.02, 64.3, 75.0, 0.02) == pytest.approx(64.3 + 10.7 * e1, rel=1e-15)
    assert static_friction_map(-0.02, 64.3, 75.0, 0.02, 89.9) == pytest.approx(
        -(64.3 + 10.7 * e1) - 89.9 * 0.02, rel=1e-15
    )
    assert static_friction_map(0.0, 64.3, 75.0, 0.02, 89.9) == 0.0
    assert lugre_g(0.0, 4500.0, 64.3, 75.0, 0.02) == pytest.approx(75.0 / 4500.0, rel=1e-15)


def test_stribeck_decay_equals_exp_across_the_underflow():
    """The shortcut past (v/vs)^2 = 746 returns exactly what exp returns there (0.0), and
    agrees with math.exp bit for bit on both sides of the subnormal range."""
    import math

    from lugretool.model.lugre import stribeck_decay

    for ratio in np.linspace(0.0, 40.0, 4001):
        assert stribeck_decay(ratio * 0.02, 0.02) == math.exp(-((ratio * 0.02 / 0.02) ** 2))
