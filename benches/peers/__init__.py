"""Peers of pmlrs's closed loop: what a performance-aware user writes with numba or JAX (issue 15).

Both peers (:mod:`.numba_loop`, :mod:`.jax_loop`) implement the same math as pmlrs
(docs/spec.md §3 tricycle, §4 quadrotor, §5 tracking law, §6 RK4 with the control
re-evaluated at every stage, §7 references), following the NumPy reference
``pmlrs.numpy_reference`` and, where it fixes an order of operations, the Rust core (PML
corner sums reduced one axis at a time, last axis first; μ = A⁻¹(v − b) by Gaussian
elimination with partial pivoting). Float64 throughout.

This module holds what both need from pmlrs at set-up, as plain NumPy arrays
(:func:`setup`): the scenario (initial state, dt, horizon), the plant parameters,
the default LQR gains, the reference path's coefficients and, for the ``pml``
variant, the PML vertex tables of the default grids. The grids come from
``plant.pml_coordinates``; the tables are the primitive functions (and their
analytic partials: derivative PML models, SPEC §1.5) sampled on those vertices,
exactly as ``pmlrs.numpy_reference.primitives.PmlSource`` samples them, grouped by the
coordinates they depend on (one multi-output table per group, as the core does).

Channel layouts (the order of the last table axis and of the exact variant's
primitive vector):

- tricycle, over θ: ``C, C1, C2, S, S1, S2`` (cos θ, sin θ and their first two
  θ-partials); over w: ``K, K1``.
- quadrotor, 42 channels: over (ψ, θ, φ) ``G1`` then ``G2``, each as value, the
  first partials (ψ, θ, φ) and the second partials (ψψ, ψθ, ψφ, θθ, θφ, φφ)
  (channels 0–19); over (θ, φ) ``G3`` (value, θ, φ, θθ, θφ, φφ) then ``a, b, e,
  f`` (value, θ, φ) (20–37); over φ ``c, s`` (value, φ) (38–41).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import pmlrs
from pmlrs import numpy_reference as ref

__all__ = ["CASES", "Setup", "setup", "sample_steps", "batch_initial_states", "QUADROTOR_CHANNELS"]

#: The four timed cases: (scenario, controller variant).
CASES = (
    ("tricycle-ellipse", "exact"),
    ("tricycle-ellipse", "pml"),
    ("quadrotor-spiral-descent", "exact"),
    ("quadrotor-spiral-descent", "pml"),
)

#: Channels of the quadrotor's primitive vector (20 attitude + 18 tilt + 4 roll).
QUADROTOR_CHANNELS = 42

#: The primitives of each table group, in channel order, with their coordinates.
_GROUPS = {
    "tricycle": ((("theta",), ("cos", "sin")), (("w",), ("K",))),
    "quadrotor": (
        (("psi", "theta", "phi"), ("G1", "G2")),
        (("theta", "phi"), ("G3", "a", "b", "e", "f")),
        (("phi",), ("c", "s")),
    ),
}


@dataclass(frozen=True)
class Setup:
    """Everything a peer needs for one case, as plain values and arrays.

    Attributes
    ----------
    name, variant, plant : str
        Scenario, controller variant, ``"tricycle"`` or ``"quadrotor"``.
    x0 : ndarray (n_states,)
    dt, t_end : float
    params : tuple of float
        ``(L, M)`` or ``(m, Ix, Iy, Iz, d, g)``.
    gains : ndarray (n_outputs, 4)
        ``F_i`` per output, zero-padded to 4 entries (``F_i[k]`` multiplies ``e_i^(k)``).
    degrees : tuple of int
        Relative degree of each output.
    path : ndarray (4, n_positions)
        The reference segment's ``c0, c1, a, b``: ``p = c0 + c1 β + a cos β + b sin β``.
    beta0, rate, start : float
        ``β = beta0 + rate (t − start)``.
    rate_powers : ndarray (5,)
        ``rate**k``, k = 0..4.
    yaw : float
        The constant reference of the outputs that are not positions (quadrotor ψ_r).
    grids : tuple of ndarray
        The PML vertices per coordinate: (θ, w) or (ψ, θ, φ).
    periodic : tuple of bool
        Per coordinate; a periodic one has period 2π (``period``).
    period : float
    tables : tuple of ndarray
        The vertex tables of the groups (``pml`` variant; also built for ``exact``,
        unused there): tricycle (13, 6), (13, 2); quadrotor (13, 7, 7, 20), (7, 7, 18), (7, 4).
    """

    name: str
    variant: str
    plant: str
    x0: np.ndarray
    dt: float
    t_end: float
    params: tuple
    gains: np.ndarray
    degrees: tuple
    path: np.ndarray
    beta0: float
    rate: float
    start: float
    rate_powers: np.ndarray
    yaw: float
    grids: tuple
    periodic: tuple
    period: float
    tables: tuple


def sample_steps(dt: float, t_end: float) -> tuple[int, float]:
    """``(n_regular, h_last)`` of SPEC §6: ``n = floor(t_end/dt + 1e-9)`` steps of dt, then
    one step of ``h_last = t_end − n dt`` when that exceeds ``1e-9 dt`` (else 0)."""
    n = math.floor(t_end / dt + 1e-9)
    h_last = t_end - n * dt
    return n, (h_last if h_last > 1e-9 * dt else 0.0)


def _table(functions: dict, names: tuple, axes: tuple, grids: dict) -> np.ndarray:
    """The multi-output vertex table of one group: every primitive's value, analytic first
    and second partials sampled on the grid's vertices (C order), stacked on the last axis."""
    mesh = np.meshgrid(*[grids[a] for a in axes], indexing="ij")
    coords = dict(zip(axes, mesh))
    samplers = []
    for name in names:
        fn = functions[name]
        assert fn.axes == axes, (name, fn.axes, axes)
        samplers += [fn.value, *fn.first.values(), *fn.second.values()]
    return np.ascontiguousarray(
        np.stack([np.broadcast_to(np.asarray(s(coords), dtype=np.float64), mesh[0].shape) for s in samplers], axis=-1)
    )


def setup(name: str, variant: str) -> Setup:
    """The set-up of case ``(name, variant)``, taken from pmlrs and its NumPy reference."""
    if variant not in ("exact", "pml"):
        raise ValueError(f"the peers implement 'exact' and 'pml', got {variant!r}")
    scenario = pmlrs.Scenario.named(name)
    plant = scenario.plant
    kind = type(plant).__name__.lower()
    parameters = plant.parameters
    if kind == "tricycle":
        params = (float(parameters["L"]), float(parameters["M"]))
        functions = ref.tricycle_functions(ref.TricycleParams(*params))
        # the first-partial dict of each function must be in the layout order of the docstring
        assert list(functions["cos"].first) == ["theta"] and list(functions["K"].first) == ["w"]
    elif kind == "quadrotor":
        params = tuple(float(parameters[k]) for k in ("m", "Ix", "Iy", "Iz", "d", "g"))
        functions = ref.quadrotor_functions(ref.QuadrotorParams(*params))
        assert list(functions["G1"].first) == ["psi", "theta", "phi"]
        assert list(functions["G1"].second) == [
            ("psi", "psi"), ("psi", "theta"), ("psi", "phi"), ("theta", "theta"), ("theta", "phi"), ("phi", "phi")
        ]
        assert list(functions["G3"].second) == [("theta", "theta"), ("theta", "phi"), ("phi", "phi")]
    else:  # pragma: no cover
        raise ValueError(f"no peer for the plant {plant!r}")

    coordinates = plant.pml_coordinates  # {name: (boundary, vertices)}, in coordinate order
    grids = {c: np.ascontiguousarray(v, dtype=np.float64) for c, (_, v) in coordinates.items()}
    periodic = tuple(isinstance(b, tuple) and b[0] == "periodic" for b, _ in coordinates.values())
    periods = {float(b[1]) for b, _ in coordinates.values() if isinstance(b, tuple)}
    assert periods == {2 * math.pi}, periods
    tables = tuple(_table(functions, names, axes, grids) for axes, names in _GROUPS[kind])

    controller = pmlrs.Controller(plant, variant)
    degrees = tuple(len(F) for F in controller.gains)
    gains = np.zeros((len(degrees), 4))
    for i, F in enumerate(controller.gains):
        gains[i, : len(F)] = F

    # the path of the NumPy reference's scenario (the same SPEC §7 coefficients as pmlrs's)
    segments = ref.SCENARIOS[name].reference.segments
    assert len(segments) == 1
    seg = segments[0]
    path = np.array([seg.c0, seg.c1, seg.a, seg.b], dtype=np.float64)
    # the constant yaw as pmlrs has it (π/3 as Rust's FRAC_PI_3, 1 ulp from np.pi / 3)
    live = scenario.reference.derivatives(0.0)
    yaw = float(live[3][0]) if kind == "quadrotor" else 0.0
    out = Setup(
        name=name,
        variant=variant,
        plant=kind,
        x0=np.array(scenario.initial_state, dtype=np.float64),
        dt=float(scenario.dt),
        t_end=float(scenario.t_end),
        params=params,
        gains=gains,
        degrees=degrees,
        path=path,
        beta0=float(seg.beta0),
        rate=float(seg.rate),
        start=float(seg.start),
        rate_powers=np.array([float(seg.rate) ** k for k in range(5)]),
        yaw=yaw,
        grids=tuple(grids.values()),
        periodic=periodic,
        period=2 * math.pi,
        tables=tables,
    )
    _check_reference(out, scenario.reference)
    return out


def reference_derivatives(s: Setup, t: float) -> list[np.ndarray]:
    """The peers' reference at ``t`` in Python (per output ``η_r^(0..r)``), to check against pmlrs's."""
    beta = s.beta0 + s.rate * (t - s.start)
    sn, cs = math.sin(beta), math.cos(beta)
    dcos, dsin = (cs, -sn, -cs, sn), (sn, cs, -sn, -cs)
    c0, c1, a, b = s.path
    out = []
    for i, r in enumerate(s.degrees):
        if i < len(c0):
            row = [c0[i] + c1[i] * beta + a[i] * cs + b[i] * sn]
            for k in range(1, r + 1):
                shape = a[i] * dcos[k % 4] + b[i] * dsin[k % 4]
                row.append(s.rate_powers[k] * (shape + c1[i] if k == 1 else shape))
        else:
            row = [s.yaw] + [0.0] * r
        out.append(np.array(row))
    return out


def _check_reference(s: Setup, live) -> None:
    """The peers' reference formula and coefficients agree with pmlrs's reference to 1e-12."""
    for t in np.linspace(0.0, s.t_end, 11):
        for mine, theirs in zip(reference_derivatives(s, float(t)), live.derivatives(float(t))):
            np.testing.assert_allclose(mine, np.asarray(theirs), rtol=1e-12, atol=1e-12)


def batch_initial_states(x0: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """``count`` tricycle initial states around ``x0`` (as benches/bench_simulation.py draws them)."""
    rng = np.random.default_rng(seed)
    return x0 + rng.normal(scale=[1.0, 1.0, 0.1, 0.1, 0.2, 0.1], size=(count, 6))


def quadrotor_terms(P, p, q, r, zeta, xi, k, g):
    """The quadrotor's Lie-term arithmetic (SPEC §4, §5) from its 42 primitive channels
    ``P`` (layout above), the body rates, ``ζ, ξ``, the gyroscopic coefficients ``k``
    and gravity: scalar Python that both peers compile (numba ``njit``, JAX tracing).

    Returns ``(acc, jerk, drift, b_psi, ad0, G, J, W)``: the position outputs' second
    and third derivatives and drift, the yaw drift, ψ̇, ``G = (G1, G2, G3)``, its
    Jacobian rows ``J`` and ``W``'s entries ``(a, b, c, s, e, f)``.
    """
    G0, G1, G2 = P[0], P[10], P[20]
    # J = ∂G/∂α (columns ψ, θ, φ)
    J00, J01, J02 = P[1], P[2], P[3]
    J10, J11, J12 = P[11], P[12], P[13]
    J21, J22 = P[21], P[22]
    # W, W_θ, W_φ: [[0, a, b], [0, c, -s], [1, e, f]]
    a, a_t, a_f = P[26], P[27], P[28]
    b, b_t, b_f = P[29], P[30], P[31]
    e, e_t, e_f = P[32], P[33], P[34]
    f, f_t, f_f = P[35], P[36], P[37]
    c, c_f = P[38], P[39]
    sn, s_f = P[40], P[41]
    # ω̇0
    w0 = k[0] * q * r
    w1 = k[1] * r * p
    w2 = k[2] * p * q
    # α̇ = W ω
    ad0 = a * q + b * r
    ad1 = c * q + -sn * r
    ad2 = p + e * q + f * r
    # Ẇ = W_θ θ̇ + W_φ φ̇ (W_θ's c, s entries are 0)
    Wd01 = a_t * ad1 + a_f * ad2
    Wd02 = b_t * ad1 + b_f * ad2
    Wd11 = c_f * ad2
    Wd12 = -s_f * ad2
    Wd21 = e_t * ad1 + e_f * ad2
    Wd22 = f_t * ad1 + f_f * ad2
    # Ġ = J α̇
    gd0 = J00 * ad0 + J01 * ad1 + J02 * ad2
    gd1 = J10 * ad0 + J11 * ad1 + J12 * ad2
    gd2 = J21 * ad1 + J22 * ad2
    # y = Ẇ ω + W ω̇0 (column 0 of Ẇ is 0, of W is (0, 0, 1))
    y0 = Wd01 * q + Wd02 * r + (a * w1 + b * w2)
    y1 = Wd11 * q + Wd12 * r + (c * w1 + -sn * w2)
    y2 = Wd21 * q + Wd22 * r + (w0 + e * w1 + f * w2)
    # [α̇ᵀ H_i α̇]_i, H_i symmetric (H_3 over θ, φ only)
    h1 = (
        ad0 * (P[4] * ad0 + P[5] * ad1 + P[6] * ad2)
        + ad1 * (P[5] * ad0 + P[7] * ad1 + P[8] * ad2)
        + ad2 * (P[6] * ad0 + P[8] * ad1 + P[9] * ad2)
    )
    h2 = (
        ad0 * (P[14] * ad0 + P[15] * ad1 + P[16] * ad2)
        + ad1 * (P[15] * ad0 + P[17] * ad1 + P[18] * ad2)
        + ad2 * (P[16] * ad0 + P[18] * ad1 + P[19] * ad2)
    )
    h3 = ad1 * (P[23] * ad1 + P[24] * ad2) + ad2 * (P[24] * ad1 + P[25] * ad2)
    acc = (G0 * zeta, G1 * zeta, g + G2 * zeta)
    jerk = (G0 * xi + gd0 * zeta, G1 * xi + gd1 * zeta, G2 * xi + gd2 * zeta)
    drift = (
        gd0 * (2.0 * xi) + ((J00 * y0 + J01 * y1 + J02 * y2) + h1) * zeta,
        gd1 * (2.0 * xi) + ((J10 * y0 + J11 * y1 + J12 * y2) + h2) * zeta,
        gd2 * (2.0 * xi) + ((J21 * y1 + J22 * y2) + h3) * zeta,
    )
    b_psi = (Wd01 * q + Wd02 * r) + (a * w1 + b * w2)
    J = ((J00, J01, J02), (J10, J11, J12), (0.0, J21, J22))
    return acc, jerk, drift, b_psi, ad0, (G0, G1, G2), J, (a, b, c, sn, e, f)


def tricycle_constants(s: Setup) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The path coefficients and gains :func:`tricycle_terms` takes, as tuples of floats."""
    (c0x, c0y), (c1x, c1y), (ax, ay), (bx, by) = (tuple(float(v) for v in row) for row in s.path)
    rp = tuple(float(v) for v in s.rate_powers[1:4])
    gains = tuple(float(v) for row in s.gains for v in row[:3])
    return (c0x, c0y, c1x, c1y, ax, ay, bx, by, *rp), gains


def tricycle_terms(x, y, u, nu, P, sb, cb, beta, path, F):
    """The tricycle's tracking law (SPEC §3, §5, §7) from its primitives ``P = (C, C1, C2,
    S, S1, S2, K, K1)``, ``sin β, cos β, β`` of the reference path, the path's
    coefficients ``(c0x, c0y, c1x, c1y, ax, ay, bx, by, rp1, rp2, rp3)`` and the gains
    ``(Fx0, Fx1, Fx2, Fy0, Fy1, Fy2)``: scalar Python that both peers compile.

    Returns ``(A, v − b)``: the decoupling matrix row-major and the right-hand side.
    """
    C, C1, C2, S, S1, S2, K, K1 = P
    c0x, c0y, c1x, c1y, ax, ay, bx, by, rp1, rp2, rp3 = path
    Fx0, Fx1, Fx2, Fy0, Fy1, Fy2 = F
    u2 = u * u
    u3 = u * u * u
    # the reference path and its derivatives (SPEC §7)
    xr0 = c0x + c1x * beta + ax * cb + bx * sb
    xr1 = rp1 * (ax * -sb + bx * cb + c1x)
    xr2 = rp2 * (ax * -cb + bx * -sb)
    xr3 = rp3 * (ax * sb + bx * -cb)
    yr0 = c0y + c1y * beta + ay * cb + by * sb
    yr1 = rp1 * (ay * -sb + by * cb + c1y)
    yr2 = rp2 * (ay * -cb + by * -sb)
    yr3 = rp3 * (ay * sb + by * -cb)
    # the tracking law (SPEC §5) on the Lie terms (SPEC §3)
    vx = xr3 - (Fx0 * (x - xr0) + Fx1 * (C * u - xr1) + Fx2 * (C * nu + C1 * K * u2 - xr2))
    vy = yr3 - (Fy0 * (y - yr0) + Fy1 * (S * u - yr1) + Fy2 * (S * nu + S1 * K * u2 - yr2))
    b0 = C2 * K * K * u3 + 3.0 * C1 * K * u * nu
    b1 = S2 * K * K * u3 + 3.0 * S1 * K * u * nu
    return (C, C1 * K1 * u2, S, S1 * K1 * u2), (vx - b0, vy - b1)
