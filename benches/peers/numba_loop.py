"""The numba peer of pmlrs's closed loop: ``@njit`` single runs and a ``prange`` batch (issue 15).

What a performance-aware numba user writes: scalar code, no allocation inside the step
loop (stage buffers and a work vector allocated once per run), the primitive function
and the PML tables bound at compile time (closure variables are compile-time
constants in numba), ``fastmath`` off so that the float64 arithmetic is IEEE's, as
pmlrs's is. The math is SPEC §3–§7 as in ``pmlrs.numpy_reference`` (see
:mod:`peers`); the status checks are pmlrs's singular (|det A| < 1e-9 or NaN) and
divergence (non-finite or max|X| > 1e6) stops.

    from peers import setup
    from peers.numba_loop import make_case
    case = make_case(setup("tricycle-ellipse", "pml"))
    states = case.run(case.setup.x0, 0.01, 63.0)              # (6301, 6)
    traces = case.batch(x0s, 0.01, 10.0)                       # (B, 1001, 6)
    finals = case.batch(x0s, 0.01, 10.0, traces=False)         # (B, 6)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import QUADROTOR_CHANNELS, Setup, quadrotor_terms, sample_steps, tricycle_constants, tricycle_terms

__all__ = ["make_case", "NumbaCase"]

DET_TOLERANCE = 1e-9
DIVERGENCE_BOUND = 1e6
OK, SINGULAR, DIVERGED = 0, 1, 2


# ---------------------------------------------------------------------------
# PML lookups (SPEC §1.2–1.3): cell search, periodic wrap, corner sum reduced
# one axis at a time, last axis first
# ---------------------------------------------------------------------------
@njit(inline="always")
def locate(d, x, periodic, period):
    """Cell σ and local coordinate t of ``x`` on the axis with vertices ``d``."""
    n = d.shape[0]
    lo = d[0]
    if periodic and not (x >= lo and x < d[n - 1]):
        wrapped = lo + (x - lo) % period  # Python's % is the floor remainder
        if wrapped >= lo + period:
            wrapped = lo
        x = wrapped
    s = 0
    for j in range(1, n - 1):  # σ = max{j ≤ n-2 : d[j] ≤ x}, 0 below (and for NaN)
        if d[j] <= x:
            s = j
    return s, (x - d[s]) / (d[s + 1] - d[s])


@njit(inline="always")
def lerp1(T, s, t, out, o):
    for c in range(T.shape[1]):
        out[o + c] = (1.0 - t) * T[s, c] + t * T[s + 1, c]


@njit(inline="always")
def lerp2(T, s0, t0, s1, t1, out, o):
    for c in range(T.shape[2]):
        lo = (1.0 - t1) * T[s0, s1, c] + t1 * T[s0, s1 + 1, c]
        hi = (1.0 - t1) * T[s0 + 1, s1, c] + t1 * T[s0 + 1, s1 + 1, c]
        out[o + c] = (1.0 - t0) * lo + t0 * hi


@njit(inline="always")
def lerp3(T, s0, t0, s1, t1, s2, t2, out, o):
    for c in range(T.shape[3]):
        a = (1.0 - t2) * T[s0, s1, s2, c] + t2 * T[s0, s1, s2 + 1, c]
        b = (1.0 - t2) * T[s0, s1 + 1, s2, c] + t2 * T[s0, s1 + 1, s2 + 1, c]
        c_ = (1.0 - t2) * T[s0 + 1, s1, s2, c] + t2 * T[s0 + 1, s1, s2 + 1, c]
        d = (1.0 - t2) * T[s0 + 1, s1 + 1, s2, c] + t2 * T[s0 + 1, s1 + 1, s2 + 1, c]
        lo = (1.0 - t1) * a + t1 * b
        hi = (1.0 - t1) * c_ + t1 * d
        out[o + c] = (1.0 - t0) * lo + t0 * hi


@njit(inline="always")
def eliminate(A, r, n):
    """Gaussian elimination with partial pivoting on ``A`` (n×n) and ``r`` in place, as the
    core's: ``r`` becomes A⁻¹ r; returns det A (0 for an exactly zero pivot)."""
    det = 1.0
    for col in range(n):
        pivot = col
        for row in range(col, n):
            if abs(A[row, col]) > abs(A[pivot, col]):
                pivot = row
        if pivot != col:
            for k in range(n):
                A[col, k], A[pivot, k] = A[pivot, k], A[col, k]
            r[col], r[pivot] = r[pivot], r[col]
            det = -det
        p = A[col, col]
        if p == 0.0:
            return 0.0
        det *= p
        for row in range(col + 1, n):
            factor = A[row, col] / p
            for k in range(col, n):
                A[row, k] -= factor * A[col, k]
            r[row] -= factor * r[col]
    for row in range(n - 1, -1, -1):
        tail = 0.0
        for k in range(row + 1, n):
            tail += A[row, k] * r[k]
        r[row] = (r[row] - tail) / A[row, row]
    return det


# ---------------------------------------------------------------------------
# the RK4 driver (SPEC §6): the control at every stage, every sample recorded
# ---------------------------------------------------------------------------
def _driver(field, n_x, n_work):
    """``integrate(x0, dt, n_regular, h_last, out, record) -> (samples, status)`` and the
    ``prange`` batch over it, for the closed-loop ``field(t, X, dX, work) -> det A``."""

    @njit
    def integrate(x0, dt, n_regular, h_last, out, record):
        X = x0.copy()
        k1 = np.empty(n_x)
        k2 = np.empty(n_x)
        k3 = np.empty(n_x)
        k4 = np.empty(n_x)
        stage = np.empty(n_x)
        work = np.empty(n_work)
        n_steps = n_regular + (1 if h_last > 0.0 else 0)
        if record:
            for j in range(n_x):
                out[0, j] = X[j]
        status = OK
        samples = n_steps + 1
        for k in range(n_steps):
            t = k * dt
            h = dt if k < n_regular else h_last
            half = h / 2.0
            det = field(t, X, k1, work)
            if not abs(det) >= DET_TOLERANCE:
                status, samples = SINGULAR, k
                break
            for j in range(n_x):
                stage[j] = X[j] + half * k1[j]
            det = field(t + half, stage, k2, work)
            if not abs(det) >= DET_TOLERANCE:
                status, samples = SINGULAR, k + 1
                break
            for j in range(n_x):
                stage[j] = X[j] + half * k2[j]
            det = field(t + half, stage, k3, work)
            if not abs(det) >= DET_TOLERANCE:
                status, samples = SINGULAR, k + 1
                break
            for j in range(n_x):
                stage[j] = X[j] + h * k3[j]
            det = field(t + h, stage, k4, work)
            if not abs(det) >= DET_TOLERANCE:
                status, samples = SINGULAR, k + 1
                break
            sixth = h / 6.0
            big = 0.0
            for j in range(n_x):
                X[j] += sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
                a = abs(X[j])
                if not a <= big:  # NaN propagates into big
                    big = a
            if not big <= DIVERGENCE_BOUND:
                status, samples = DIVERGED, k + 1
                break
            if record:
                for j in range(n_x):
                    out[k + 1, j] = X[j]
        if not record:
            for j in range(n_x):
                out[0, j] = X[j]
        return samples, status

    @njit(parallel=True)
    def batch(x0s, dt, n_regular, h_last, out, record, samples, status):
        for i in prange(x0s.shape[0]):
            samples[i], status[i] = integrate(x0s[i], dt, n_regular, h_last, out[i], record)

    return integrate, batch


# ---------------------------------------------------------------------------
# tricycle (SPEC §3)
# ---------------------------------------------------------------------------
def _tricycle_field(s: Setup):
    L, M = s.params
    path, gains = tricycle_constants(s)
    beta0, rate, start = s.beta0, s.rate, s.start
    terms = njit(inline="always")(tricycle_terms)
    g_theta, g_w = s.grids
    t_theta, t_w = s.tables
    period = s.period

    if s.variant == "exact":

        @njit(inline="always")
        def primitives(theta, w):
            sn, cs = math.sin(theta), math.cos(theta)
            psi = M * math.tanh(w)
            K = math.tan(psi) / L
            K1 = M / math.cosh(w) ** 2 / math.cos(psi) ** 2 / L
            return cs, -sn, -cs, sn, cs, -sn, K, K1

    else:

        @njit(inline="always")
        def primitives(theta, w):
            s0, u0 = locate(g_theta, theta, True, period)
            s1, u1 = locate(g_w, w, False, period)
            a0 = 1.0 - u0
            a1 = 1.0 - u1
            T, V = t_theta, t_w
            return (
                a0 * T[s0, 0] + u0 * T[s0 + 1, 0],
                a0 * T[s0, 1] + u0 * T[s0 + 1, 1],
                a0 * T[s0, 2] + u0 * T[s0 + 1, 2],
                a0 * T[s0, 3] + u0 * T[s0 + 1, 3],
                a0 * T[s0, 4] + u0 * T[s0 + 1, 4],
                a0 * T[s0, 5] + u0 * T[s0 + 1, 5],
                a1 * V[s1, 0] + u1 * V[s1 + 1, 0],
                a1 * V[s1, 1] + u1 * V[s1 + 1, 1],
            )

    @njit
    def field(t, X, dX, work):
        x, y, theta, w, u, nu = X[0], X[1], X[2], X[3], X[4], X[5]
        beta = beta0 + rate * (t - start)
        (a00, a01, a10, a11), (r0, r1) = terms(
            x, y, u, nu, primitives(theta, w), math.sin(beta), math.cos(beta), beta, path, gains)
        # μ = A⁻¹ (v − b), 2×2 elimination with partial pivoting
        det = 1.0
        if abs(a10) > abs(a00):
            a00, a01, a10, a11 = a10, a11, a00, a01
            r0, r1 = r1, r0
            det = -det
        if a00 == 0.0:
            return 0.0
        det *= a00
        f = a10 / a00
        a11 -= f * a01
        r1 -= f * r0
        det *= a11
        mu2 = r1 / a11
        mu1 = (r0 - a01 * mu2) / a00
        # the exact plant (SPEC §3)
        dX[0] = u * math.cos(theta)
        dX[1] = u * math.sin(theta)
        dX[2] = u * (math.tan(M * math.tanh(w)) / L)
        dX[3] = mu2
        dX[4] = nu
        dX[5] = mu1
        return det

    return field, 6, 1


# ---------------------------------------------------------------------------
# quadrotor (SPEC §4)
# ---------------------------------------------------------------------------
def _quadrotor_field(s: Setup):
    m, Ix, Iy, Iz, dd, g = s.params
    F = s.gains
    c0, c1, pa, pb = (np.ascontiguousarray(row) for row in s.path)
    beta0, rate, start = s.beta0, s.rate, s.start
    rp = s.rate_powers
    yaw = s.yaw
    g_psi, g_theta, g_phi = s.grids
    t_att, t_tilt, t_roll = s.tables
    period = s.period
    # ω̇0 coefficients and D = diag(d/Ix, d/Iy, 1/Iz)
    k_p, k_q, k_r = k = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    D0, D1, D2 = dd / Ix, dd / Iy, 1.0 / Iz
    terms = njit(inline="always")(quadrotor_terms)
    n_ch = QUADROTOR_CHANNELS
    o_A, o_r, o_ref = n_ch, n_ch + 16, n_ch + 20  # work: channels, A (4×4), r (4), reference (3×5)

    if s.variant == "exact":

        @njit(inline="always")
        def primitives(psi, theta, phi, P):
            sps, cps = math.sin(psi), math.cos(psi)
            sth, cth = math.sin(theta), math.cos(theta)
            sph, cph = math.sin(phi), math.cos(phi)
            tth = math.tan(theta)
            # G1: value, (ψ, θ, φ), (ψψ, ψθ, ψφ, θθ, θφ, φφ)
            P[0] = -(cph * cps * sth + sph * sps) / m
            P[1] = (cph * sps * sth - sph * cps) / m
            P[2] = -(cph * cps * cth) / m
            P[3] = (sph * cps * sth - cph * sps) / m
            P[4] = (cph * cps * sth + sph * sps) / m
            P[5] = (cph * sps * cth) / m
            P[6] = -(sph * sps * sth + cph * cps) / m
            P[7] = (cph * cps * sth) / m
            P[8] = (sph * cps * cth) / m
            P[9] = (cph * cps * sth + sph * sps) / m
            # G2
            P[10] = -(cph * sth * sps - sph * cps) / m
            P[11] = -(cph * sth * cps + sph * sps) / m
            P[12] = -(cph * cth * sps) / m
            P[13] = (sph * sth * sps + cph * cps) / m
            P[14] = (cph * sth * sps - sph * cps) / m
            P[15] = -(cph * cth * cps) / m
            P[16] = (sph * sth * cps - cph * sps) / m
            P[17] = (cph * sth * sps) / m
            P[18] = (sph * cth * sps) / m
            P[19] = (cph * sth * sps - sph * cps) / m
            # G3: value, (θ, φ), (θθ, θφ, φφ)
            P[20] = -(cth * cph) / m
            P[21] = (sth * cph) / m
            P[22] = (cth * sph) / m
            P[23] = (cth * cph) / m
            P[24] = -(sth * sph) / m
            P[25] = (cth * cph) / m
            # a, b, e, f: value, θ, φ
            P[26] = sph / cth
            P[27] = sph * sth / cth**2
            P[28] = cph / cth
            P[29] = cph / cth
            P[30] = cph * sth / cth**2
            P[31] = -sph / cth
            P[32] = sph * tth
            P[33] = sph / cth**2
            P[34] = cph * tth
            P[35] = cph * tth
            P[36] = cph / cth**2
            P[37] = -sph * tth
            # c, s: value, φ
            P[38] = cph
            P[39] = -sph
            P[40] = sph
            P[41] = cph

    else:

        @njit(inline="always")
        def primitives(psi, theta, phi, P):
            # one cell search per coordinate, shared by the groups on that axis
            s0, u0 = locate(g_psi, psi, True, period)
            s1, u1 = locate(g_theta, theta, False, period)
            s2, u2 = locate(g_phi, phi, False, period)
            lerp3(t_att, s0, u0, s1, u1, s2, u2, P, 0)
            lerp2(t_tilt, s1, u1, s2, u2, P, 20)
            lerp1(t_roll, s2, u2, P, 38)

    @njit
    def field(t, X, dX, work):
        psi, theta, phi = X[3], X[4], X[5]
        v1, v2, v3 = X[6], X[7], X[8]
        p, q, r = X[9], X[10], X[11]
        zeta, xi = X[12], X[13]
        P = work
        primitives(psi, theta, phi, P)
        acc, jerk, drift, b_psi, ad0, Gs, Js, (a, b, c, sn, e, f) = terms(P, p, q, r, zeta, xi, k, g)
        # the reference (SPEC §7): a harmonic path for (x, y, z), a constant yaw
        beta = beta0 + rate * (t - start)
        sb, cb = math.sin(beta), math.cos(beta)
        R = work[o_ref:]
        for i in range(3):
            R[5 * i] = c0[i] + c1[i] * beta + pa[i] * cb + pb[i] * sb
            R[5 * i + 1] = rp[1] * (pa[i] * -sb + pb[i] * cb + c1[i])
            R[5 * i + 2] = rp[2] * (pa[i] * -cb + pb[i] * -sb)
            R[5 * i + 3] = rp[3] * (pa[i] * sb + pb[i] * -cb)
            R[5 * i + 4] = rp[4] * (pa[i] * cb + pb[i] * sb)
        # v = η_r^(r) − Σ_k F_k e^(k), per output
        r_ = work[o_r : o_r + 4]
        pos = (X[0], X[1], X[2])
        vel = (v1, v2, v3)
        for i in range(3):
            fb = (
                F[i, 0] * (pos[i] - R[5 * i])
                + F[i, 1] * (vel[i] - R[5 * i + 1])
                + F[i, 2] * (acc[i] - R[5 * i + 2])
                + F[i, 3] * (jerk[i] - R[5 * i + 3])
            )
            r_[i] = (R[5 * i + 4] - fb) - drift[i]
        r_[3] = (0.0 - (F[3, 0] * (psi - yaw) + F[3, 1] * (ad0 - 0.0))) - b_psi
        # A = [[G | ζ J W D], [0 | W_1 D]]; (J W)[i, k] with W's columns (0,0,1), (a,c,e), (b,-s,f)
        A = work[o_A : o_A + 16].reshape((4, 4))
        for i in range(3):
            Ji0, Ji1, Ji2 = Js[i]
            A[i, 0] = Gs[i]
            A[i, 1] = Ji2 * D0 * zeta
            A[i, 2] = (Ji0 * a + Ji1 * c + Ji2 * e) * D1 * zeta
            A[i, 3] = (Ji0 * b + Ji1 * -sn + Ji2 * f) * D2 * zeta
        A[3, 0] = 0.0
        A[3, 1] = 0.0
        A[3, 2] = a * D1
        A[3, 3] = b * D2
        det = eliminate(A, r_, 4)
        mu1, mu2, mu3, mu4 = r_[0], r_[1], r_[2], r_[3]
        # the exact plant (SPEC §4)
        sps, cps = math.sin(psi), math.cos(psi)
        sth, cth = math.sin(theta), math.cos(theta)
        sph, cph = math.sin(phi), math.cos(phi)
        tth = math.tan(theta)
        dX[0] = v1
        dX[1] = v2
        dX[2] = v3
        dX[3] = (sph / cth) * q + (cph / cth) * r
        dX[4] = cph * q + -sph * r
        dX[5] = p + (sph * tth) * q + (cph * tth) * r
        dX[6] = (-(cph * cps * sth + sph * sps) / m) * zeta
        dX[7] = (-(cph * sth * sps - sph * cps) / m) * zeta
        dX[8] = g + (-(cth * cph) / m) * zeta
        dX[9] = k_p * q * r + D0 * mu2
        dX[10] = k_q * r * p + D1 * mu3
        dX[11] = k_r * p * q + D2 * mu4
        dX[12] = xi
        dX[13] = mu1
        return det

    return field, 14, n_ch + 16 + 4 + 15


# ---------------------------------------------------------------------------
# the public interface
# ---------------------------------------------------------------------------
class NumbaCase:
    """One case (scenario, variant) compiled with numba; compiles on the first call."""

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        build = _tricycle_field if setup.plant == "tricycle" else _quadrotor_field
        field, self.n_states, n_work = build(setup)
        self._integrate, self._batch = _driver(field, self.n_states, n_work)
        self.status = "ok"

    def run(self, x0: np.ndarray, dt: float, t_end: float) -> np.ndarray:
        """The state at every sample, ``(K, n_states)`` (fewer rows if the run stopped)."""
        n_regular, h_last = sample_steps(dt, t_end)
        out = np.empty((n_regular + (2 if h_last else 1), self.n_states))
        samples, status = self._integrate(np.asarray(x0, dtype=np.float64), float(dt), n_regular, h_last, out, True)
        self.status = ("ok", "singular", "diverged")[status]
        return out[:samples]

    def batch(self, x0s: np.ndarray, dt: float, t_end: float, traces: bool = True) -> np.ndarray:
        """``prange`` over the runs (``numba.set_num_threads`` sets the threads): the traces
        ``(B, K, n_states)``, or the final states ``(B, n_states)`` with ``traces=False``.
        ``self.samples`` and ``self.statuses`` hold each run's sample count and status."""
        x0s = np.ascontiguousarray(x0s, dtype=np.float64)
        n_regular, h_last = sample_steps(dt, t_end)
        rows = n_regular + (2 if h_last else 1) if traces else 1
        out = np.empty((x0s.shape[0], rows, self.n_states))
        self.samples = np.empty(x0s.shape[0], dtype=np.int64)
        self.statuses = np.empty(x0s.shape[0], dtype=np.int64)
        self._batch(x0s, float(dt), n_regular, h_last, out, traces, self.samples, self.statuses)
        return out if traces else out[:, 0]


def make_case(setup: Setup) -> NumbaCase:
    """The numba peer of one case."""
    return NumbaCase(setup)
