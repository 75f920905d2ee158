"""The JAX peer of pmlrs's closed loop: ``jax.jit`` + ``lax.scan`` runs and a ``jax.vmap`` batch (issue 15).

What a performance-aware JAX user writes: the closed-loop field as straight-line
scalar code (XLA fuses what it can), the PML tables and grids as constants of the compiled
graph, one RK4 step per ``lax.scan`` iteration, ``jax.vmap`` of the whole run for a
batch; float64 (``jax_enable_x64``). The math is SPEC §3–§7 as in ``pmlrs.numpy_reference``
(see :mod:`peers`). μ = A⁻¹(v − b) is the core's Gaussian elimination with partial
pivoting, unrolled with selects (no data-dependent control flow under ``jit``/``vmap``).
A run cannot stop early under ``scan``: it carries an ``ok`` flag instead (every stage
|det A| ≥ 1e-9, every state finite with max|X| ≤ 1e6), available as ``case.ok``.

On one core: this module sets (unless ``XLA_FLAGS`` is already set)
``XLA_FLAGS=--xla_force_host_platform_device_count=1 --xla_cpu_multi_thread_eigen=false``
before importing jax: one CPU device, no multi-threaded Eigen kernels.
(``intra_op_parallelism_threads=1``, often quoted alongside, is not an XLA flag: XLA
ignores it.) That is not enough: a ``vmap`` batch still kept 1.4 cores busy (XLA's CPU
thread pool is sized by, and may use, every CPU the process may use).
:func:`use_one_core` does what a jax maintainer advises (jax issue 1539), a CPU affinity mask: it
pins the calling thread to one CPU while jax creates its CPU client, whose thread pool
is sized by that mask and inherits it, then gives the calling thread all its CPUs back.
Call it before jax computes anything (later it changes nothing); the benchmark does, and
prints that a batch then keeps one core busy (process CPU time ≈ wall time).

    from peers import setup
    from peers.jax_loop import make_case
    case = make_case(setup("tricycle-ellipse", "pml"))
    states = case.run(case.setup.x0, 0.01, 63.0)              # (6301, 6)
    traces = case.batch(x0s, 0.01, 10.0)                       # (B, 1001, 6)
"""

from __future__ import annotations

import functools
import os

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=1 --xla_cpu_multi_thread_eigen=false")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax import lax  # noqa: E402

from . import Setup, quadrotor_terms, sample_steps, tricycle_constants, tricycle_terms  # noqa: E402

jax.config.update("jax_enable_x64", True)

__all__ = ["make_case", "JaxCase", "XLA_FLAGS", "use_one_core"]

#: The XLA flags in force (read at jax's first import).
XLA_FLAGS = os.environ.get("XLA_FLAGS", "")

DET_TOLERANCE = 1e-9
DIVERGENCE_BOUND = 1e6


def use_one_core() -> int:
    """Create jax's CPU client with its threads pinned to one CPU (the lowest this thread
    may use), then restore this thread's affinity; returns that CPU. Must come before jax's
    first computation (the client is created once); Linux only."""
    allowed = os.sched_getaffinity(0)
    cpu = min(allowed)
    os.sched_setaffinity(0, {cpu})  # this thread only: the threads it starts inherit the mask
    try:
        jax.devices()
        jnp.zeros(1).block_until_ready()
    finally:
        os.sched_setaffinity(0, allowed)
    return cpu


# ---------------------------------------------------------------------------
# PML lookups (SPEC §1.2–1.3), corner sums reduced last axis first
# ---------------------------------------------------------------------------
def locate(d: np.ndarray, x, periodic: bool, period: float):
    """Cell σ and local coordinate t of ``x`` on the axis with vertices ``d`` (a constant)."""
    lo, hi = float(d[0]), float(d[-1])
    if periodic:
        wrapped = lo + jnp.mod(x - lo, period)  # floor remainder, as numpy's
        wrapped = jnp.where(wrapped >= lo + period, lo, wrapped)
        x = jnp.where((x >= lo) & (x < hi), x, wrapped)
    vertices = jnp.asarray(d)
    s = jnp.sum(jnp.asarray(d[1:-1]) <= x)  # σ = max{j ≤ n-2 : d[j] ≤ x}, 0 below and for NaN
    low = vertices[s]
    return s, (x - low) / (vertices[s + 1] - low)


def lerp1(T, s, t):
    block = lax.dynamic_slice(T, (s, 0), (2, T.shape[1]))
    return (1.0 - t) * block[0] + t * block[1]


def lerp2(T, s0, t0, s1, t1):
    block = lax.dynamic_slice(T, (s0, s1, 0), (2, 2, T.shape[2]))
    along1 = (1.0 - t1) * block[:, 0] + t1 * block[:, 1]
    return (1.0 - t0) * along1[0] + t0 * along1[1]


def lerp3(T, s0, t0, s1, t1, s2, t2):
    block = lax.dynamic_slice(T, (s0, s1, s2, 0), (2, 2, 2, T.shape[3]))
    along2 = (1.0 - t2) * block[:, :, 0] + t2 * block[:, :, 1]
    along1 = (1.0 - t1) * along2[:, 0] + t1 * along2[:, 1]
    return (1.0 - t0) * along1[0] + t0 * along1[1]


def eliminate(A: list, r: list):
    """The core's Gaussian elimination with partial pivoting, unrolled: ``(A⁻¹ r, det A)``
    for ``A`` a list of rows of scalars. The pivot is the first row with the largest
    |entry| (strictly larger replaces), as the core's fold."""
    n = len(r)
    A = [list(row) for row in A]
    r = list(r)
    det = jnp.float64(1.0)
    for col in range(n):
        if col < n - 1:
            pivot = jnp.int32(col)
            best = jnp.abs(A[col][col])
            for row in range(col + 1, n):
                better = jnp.abs(A[row][col]) > best
                best = jnp.where(better, jnp.abs(A[row][col]), best)
                pivot = jnp.where(better, row, pivot)
            # swap rows col and pivot
            top = [A[col][k] for k in range(n)]
            top_r = r[col]
            for row in range(col + 1, n):
                here = pivot == row
                A[col] = [jnp.where(here, A[row][k], A[col][k]) for k in range(n)]
                r[col] = jnp.where(here, r[row], r[col])
                A[row] = [jnp.where(here, top[k], A[row][k]) for k in range(n)]
                r[row] = jnp.where(here, top_r, r[row])
            det = jnp.where(pivot != col, -det, det)
        p = A[col][col]
        det = det * p
        for row in range(col + 1, n):
            factor = A[row][col] / p
            for k in range(col, n):
                A[row][k] = A[row][k] - factor * A[col][k]
            r[row] = r[row] - factor * r[col]
    mu = [None] * n
    for row in range(n - 1, -1, -1):
        tail = 0.0
        for k in range(row + 1, n):
            tail = tail + A[row][k] * mu[k]
        mu[row] = (r[row] - tail) / A[row][row]
    return mu, det


# ---------------------------------------------------------------------------
# tricycle (SPEC §3)
# ---------------------------------------------------------------------------
def _tricycle_field(s: Setup):
    L, M = s.params
    path, gains = tricycle_constants(s)
    beta0, rate, start = s.beta0, s.rate, s.start
    g_theta, g_w = s.grids
    t_theta, t_w = (jnp.asarray(T) for T in s.tables)
    period = s.period

    if s.variant == "exact":

        def primitives(theta, w):
            sn, cs = jnp.sin(theta), jnp.cos(theta)
            psi = M * jnp.tanh(w)
            K = jnp.tan(psi) / L
            K1 = M / jnp.cosh(w) ** 2 / jnp.cos(psi) ** 2 / L
            return cs, -sn, -cs, sn, cs, -sn, K, K1

    else:

        def primitives(theta, w):
            s0, u0 = locate(g_theta, theta, True, period)
            s1, u1 = locate(g_w, w, False, period)
            head = lerp1(t_theta, s0, u0)
            steer = lerp1(t_w, s1, u1)
            return (*(head[i] for i in range(6)), steer[0], steer[1])

    def field(t, X):
        x, y, theta, w, u, nu = (X[i] for i in range(6))
        beta = beta0 + rate * (t - start)
        (a00, a01, a10, a11), rhs = tricycle_terms(
            x, y, u, nu, primitives(theta, w), jnp.sin(beta), jnp.cos(beta), beta, path, gains)
        (mu1, mu2), det = eliminate([[a00, a01], [a10, a11]], list(rhs))
        dX = jnp.stack([u * jnp.cos(theta), u * jnp.sin(theta), u * (jnp.tan(M * jnp.tanh(w)) / L), mu2, nu, mu1])
        return dX, det

    return field


# ---------------------------------------------------------------------------
# quadrotor (SPEC §4)
# ---------------------------------------------------------------------------
def _quadrotor_field(s: Setup):
    m, Ix, Iy, Iz, dd, g = s.params
    F = [[float(v) for v in row] for row in s.gains]
    c0, c1, pa, pb = ([float(v) for v in row] for row in s.path)
    beta0, rate, start = s.beta0, s.rate, s.start
    rp = [float(v) for v in s.rate_powers]
    yaw = s.yaw
    g_psi, g_theta, g_phi = s.grids
    t_att, t_tilt, t_roll = (jnp.asarray(T) for T in s.tables)
    period = s.period
    k_p, k_q, k_r = k = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    D0, D1, D2 = dd / Ix, dd / Iy, 1.0 / Iz

    if s.variant == "exact":

        def primitives(psi, theta, phi):
            sps, cps = jnp.sin(psi), jnp.cos(psi)
            sth, cth = jnp.sin(theta), jnp.cos(theta)
            sph, cph = jnp.sin(phi), jnp.cos(phi)
            tth = jnp.tan(theta)
            return [
                -(cph * cps * sth + sph * sps) / m,
                (cph * sps * sth - sph * cps) / m,
                -(cph * cps * cth) / m,
                (sph * cps * sth - cph * sps) / m,
                (cph * cps * sth + sph * sps) / m,
                (cph * sps * cth) / m,
                -(sph * sps * sth + cph * cps) / m,
                (cph * cps * sth) / m,
                (sph * cps * cth) / m,
                (cph * cps * sth + sph * sps) / m,
                -(cph * sth * sps - sph * cps) / m,
                -(cph * sth * cps + sph * sps) / m,
                -(cph * cth * sps) / m,
                (sph * sth * sps + cph * cps) / m,
                (cph * sth * sps - sph * cps) / m,
                -(cph * cth * cps) / m,
                (sph * sth * cps - cph * sps) / m,
                (cph * sth * sps) / m,
                (sph * cth * sps) / m,
                (cph * sth * sps - sph * cps) / m,
                -(cth * cph) / m,
                (sth * cph) / m,
                (cth * sph) / m,
                (cth * cph) / m,
                -(sth * sph) / m,
                (cth * cph) / m,
                sph / cth,
                sph * sth / cth**2,
                cph / cth,
                cph / cth,
                cph * sth / cth**2,
                -sph / cth,
                sph * tth,
                sph / cth**2,
                cph * tth,
                cph * tth,
                cph / cth**2,
                -sph * tth,
                cph,
                -sph,
                sph,
                cph,
            ]

    else:

        def primitives(psi, theta, phi):
            s0, u0 = locate(g_psi, psi, True, period)
            s1, u1 = locate(g_theta, theta, False, period)
            s2, u2 = locate(g_phi, phi, False, period)
            P = jnp.concatenate(
                [lerp3(t_att, s0, u0, s1, u1, s2, u2), lerp2(t_tilt, s1, u1, s2, u2), lerp1(t_roll, s2, u2)]
            )
            return [P[i] for i in range(42)]

    def field(t, X):
        psi, theta, phi = X[3], X[4], X[5]
        v1, v2, v3 = X[6], X[7], X[8]
        p, q, r = X[9], X[10], X[11]
        zeta, xi = X[12], X[13]
        P = primitives(psi, theta, phi)
        acc, jerk, drift, b_psi, ad0, Gs, Js, (a, b, c, sn, e, f) = quadrotor_terms(P, p, q, r, zeta, xi, k, g)
        beta = beta0 + rate * (t - start)
        sb, cb = jnp.sin(beta), jnp.cos(beta)
        rhs = []
        for i in range(3):
            ref = (
                c0[i] + c1[i] * beta + pa[i] * cb + pb[i] * sb,
                rp[1] * (pa[i] * -sb + pb[i] * cb + c1[i]),
                rp[2] * (pa[i] * -cb + pb[i] * -sb),
                rp[3] * (pa[i] * sb + pb[i] * -cb),
                rp[4] * (pa[i] * cb + pb[i] * sb),
            )
            own = (X[i], X[6 + i], acc[i], jerk[i])
            fb = F[i][0] * (own[0] - ref[0]) + F[i][1] * (own[1] - ref[1]) + F[i][2] * (own[2] - ref[2])
            fb = fb + F[i][3] * (own[3] - ref[3])
            rhs.append((ref[4] - fb) - drift[i])
        rhs.append((0.0 - (F[3][0] * (psi - yaw) + F[3][1] * (ad0 - 0.0))) - b_psi)
        A = []
        for i in range(3):
            Ji0, Ji1, Ji2 = Js[i]
            A.append([
                Gs[i],
                Ji2 * D0 * zeta,
                (Ji0 * a + Ji1 * c + Ji2 * e) * D1 * zeta,
                (Ji0 * b + Ji1 * -sn + Ji2 * f) * D2 * zeta,
            ])
        A.append([jnp.float64(0.0), jnp.float64(0.0), a * D1, b * D2])
        (mu1, mu2, mu3, mu4), det = eliminate(A, rhs)
        sps, cps = jnp.sin(psi), jnp.cos(psi)
        sth, cth = jnp.sin(theta), jnp.cos(theta)
        sph, cph = jnp.sin(phi), jnp.cos(phi)
        tth = jnp.tan(theta)
        dX = jnp.stack([
            v1,
            v2,
            v3,
            (sph / cth) * q + (cph / cth) * r,
            cph * q + -sph * r,
            p + (sph * tth) * q + (cph * tth) * r,
            (-(cph * cps * sth + sph * sps) / m) * zeta,
            (-(cph * sth * sps - sph * cps) / m) * zeta,
            g + (-(cth * cph) / m) * zeta,
            k_p * q * r + D0 * mu2,
            k_q * r * p + D1 * mu3,
            k_r * p * q + D2 * mu4,
            xi,
            mu1,
        ])
        return dX, det

    return field


# ---------------------------------------------------------------------------
# RK4 (SPEC §6) under lax.scan, and the public interface
# ---------------------------------------------------------------------------
def _stepper(field):
    def step(t, X, h):
        """One RK4 step and whether it was regular (every |det A| ≥ 1e-9, the state bounded)."""
        half = h / 2.0
        k1, d1 = field(t, X)
        k2, d2 = field(t + half, X + half * k1)
        k3, d3 = field(t + half, X + half * k2)
        k4, d4 = field(t + h, X + h * k3)
        X = X + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        dets = jnp.stack([d1, d2, d3, d4])
        good = jnp.all(jnp.abs(dets) >= DET_TOLERANCE) & (jnp.max(jnp.abs(X)) <= DIVERGENCE_BOUND)
        return X, good

    return step


class JaxCase:
    """One case (scenario, variant) for JAX; each horizon compiles on its first call."""

    def __init__(self, setup: Setup, unroll: int = 1) -> None:
        self.setup = setup
        self.unroll = unroll  # RK4 steps per lax.scan iteration
        self.n_states = setup.x0.size
        build = _tricycle_field if setup.plant == "tricycle" else _quadrotor_field
        self._step = _stepper(build(setup))
        self.ok = True

    def trajectory(self, n_regular: int, has_last: bool, traces: bool):
        """The un-jitted run ``(x0, dt, h_last) -> (states, ok)`` for a horizon."""
        step = self._step

        def run(x0, dt, h_last):
            def body(carry, k):
                X, ok = carry
                X, good = step(k * dt, X, dt)
                return (X, ok & good), (X if traces else None)

            (X, ok), xs = lax.scan(
                body, (x0, jnp.bool_(True)), jnp.arange(n_regular, dtype=jnp.float64), unroll=self.unroll
            )
            if has_last:
                X, good = step(n_regular * dt, X, h_last)
                ok = ok & good
                xs = jnp.concatenate([xs, X[None]]) if traces else None
            if traces:
                return jnp.concatenate([x0[None], xs]), ok
            return X, ok

        return run

    @functools.lru_cache(maxsize=None)
    def _single(self, n_regular: int, has_last: bool):
        return jax.jit(self.trajectory(n_regular, has_last, True))

    @functools.lru_cache(maxsize=None)
    def _vmapped(self, n_regular: int, has_last: bool, traces: bool):
        return jax.jit(jax.vmap(self.trajectory(n_regular, has_last, traces), in_axes=(0, None, None)))

    def run(self, x0, dt: float, t_end: float) -> np.ndarray:
        """The state at every sample, ``(K, n_states)``; ``self.ok`` says whether the run was regular."""
        n_regular, h_last = sample_steps(dt, t_end)
        states, ok = self._single(n_regular, bool(h_last))(jnp.asarray(x0, dtype=jnp.float64), dt, h_last)
        states.block_until_ready()
        self.ok = bool(ok)
        return np.asarray(states)

    def batch(self, x0s, dt: float, t_end: float, traces: bool = True) -> np.ndarray:
        """``jax.vmap`` over the runs: traces ``(B, K, n_states)`` or finals ``(B, n_states)``;
        ``self.oks`` holds each run's flag."""
        n_regular, h_last = sample_steps(dt, t_end)
        out, oks = self._vmapped(n_regular, bool(h_last), bool(traces))(jnp.asarray(x0s, dtype=jnp.float64), dt, h_last)
        out.block_until_ready()
        self.oks = np.asarray(oks)
        return np.asarray(out)


def make_case(setup: Setup, unroll: int = 1) -> JaxCase:
    """The JAX peer of one case."""
    return JaxCase(setup, unroll)
