"""Reference trajectories with analytic derivatives (SPEC §7, docs/conventions.md).

Every reference supplies, per output i, ``(η_r,i, η_r,i^(1), ..., η_r,i^(r_i))``
up to the plant's relative degree (its ``PlantSpec.relative_degrees``): 3 for
the tricycle's (x, y), 4 for the quadrotor's (x, y, z) and 2 for its yaw. A
reference may carry a state of its own (a *reference model*
``ṙ = f_r(r), η_r = h_r(r)``, integrated with the plant); then its
derivatives are the Lie derivatives of ``h_r`` along ``f_r``.

The common interface::

    ref.plant             # a name in PLANT_SPECS, e.g. "tricycle"
    ref.orders            # relative degree of every output, e.g. (3, 3)
    ref.n_states          # 0 unless it is a reference model
    ref.initial_state     # (n_states,)
    ref.rhs(t, r)         # ṙ, (n_states,)
    ref.derivatives(t, r) # list of (r_i + 1,) arrays
    ref.value(t, r)       # η_r, (n_outputs,)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plants import PLANT_SPECS, plant_spec

__all__ = [
    "Reference",
    "HarmonicSegment",
    "PathReference",
    "QuarterEllipseChain",
    "Lorenz",
    "TricycleChaoticReference",
    "QuadrotorChaoticReference",
    "ellipse_reference",
    "quarter_ellipse_chain",
    "spiral_reference",
    "quadrotor_waypoints_reference",
    "PAPER_WAYPOINTS",
    "PolynomialReference",
    "minimum_snap_coefficients",
]

#: The tricycle's passing points of paper §VI-A-2.
PAPER_WAYPOINTS = ((0.0, 0.0), (10.0, 20.0), (26.0, 30.0), (18.0, 50.0), (2.0, 70.0))


class Reference:
    """Base class: a reference without a state of its own.

    Subclasses set ``plant`` and implement :meth:`derivatives`; reference
    models also set ``initial_state`` and implement :meth:`rhs`.
    """

    plant: str = "tricycle"
    initial_state: NDArray[np.float64] = np.zeros(0)

    @property
    def orders(self) -> tuple[int, ...]:
        """Relative degree of every output (the highest derivative supplied)."""
        return plant_spec(self.plant).relative_degrees

    @property
    def n_outputs(self) -> int:
        """Number of outputs."""
        return len(self.orders)

    @property
    def n_states(self) -> int:
        """Size of the reference model's state (0 for a plain trajectory)."""
        return int(np.size(self.initial_state))

    def rhs(self, t: float, r_state: ArrayLike | None = None) -> NDArray[np.float64]:
        """``ṙ = f_r(r)``; empty for a plain trajectory."""
        return np.zeros(0)

    def derivatives(self, t: float, r_state: ArrayLike | None = None) -> list[NDArray[np.float64]]:
        """Per output i, ``(η_r,i, ..., η_r,i^(r_i))`` at time ``t``."""
        raise NotImplementedError

    def value(self, t: float, r_state: ArrayLike | None = None) -> NDArray[np.float64]:
        """``η_r`` at time ``t``, shape (n_outputs,)."""
        return np.array([d[0] for d in self.derivatives(t, r_state)])


# ---------------------------------------------------------------------------
# harmonic paths: ellipses, spirals and their piecewise chains
# ---------------------------------------------------------------------------
def _cos_derivative(beta: float, k: int) -> float:
    """``d^k/dβ^k cos β``."""
    return (np.cos(beta), -np.sin(beta), -np.cos(beta), np.sin(beta))[k % 4]


def _sin_derivative(beta: float, k: int) -> float:
    """``d^k/dβ^k sin β``."""
    return (np.sin(beta), np.cos(beta), -np.sin(beta), -np.cos(beta))[k % 4]


@dataclass(frozen=True)
class HarmonicSegment:
    """A path ``p(t) = c0 + c1 β + a cos β + b sin β`` with ``β = beta0 + rate (t - start)``.

    Ellipses, quarter ellipses, helices and the paper's quadrotor segments
    are all of this form; its k-th time derivative is ``rate^k d^k p/dβ^k``.

    Parameters
    ----------
    start : float
        Time at which the segment starts (β = beta0 there).
    beta0, rate : float
        Angle at ``start`` and its constant rate [rad/s].
    c0, c1, a, b : array_like, shape (d,)
        Per-coordinate coefficients.
    """

    start: float
    beta0: float
    rate: float
    c0: NDArray[np.float64]
    c1: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]

    def angle(self, t: float) -> float:
        """β at time ``t``."""
        return self.beta0 + self.rate * (t - self.start)

    def derivatives(self, t: float, order: int) -> NDArray[np.float64]:
        """``(p, p', ..., p^(order))`` at ``t``, shape (order + 1, d)."""
        beta = self.angle(t)
        c0, c1, a, b = (np.asarray(v, dtype=np.float64) for v in (self.c0, self.c1, self.a, self.b))
        rows = [c0 + c1 * beta + a * np.cos(beta) + b * np.sin(beta)]
        for k in range(1, order + 1):
            shape = a * _cos_derivative(beta, k) + b * _sin_derivative(beta, k)
            if k == 1:
                shape = shape + c1
            rows.append(self.rate**k * shape)
        return np.array(rows)


class PathReference(Reference):
    """A piecewise harmonic path of the plant's positions; its other outputs constant.

    The path's coordinates are the plant's ``PlantSpec.position_outputs``, in
    that order (2-D for the tricycle, 3-D for the quadrotor); every other
    output (the quadrotor's yaw) is held at ``yaw``. Segment i is active on
    ``[T_i, T_{i+1})`` with ``T_i = segments[i].start``; the first segment is
    used before ``T_0`` and the last one past the last joint (so
    ``t = t_end`` uses the last one). The derivatives jump at the joints
    (SPEC §6).

    Parameters
    ----------
    plant : str
        A name in ``PLANT_SPECS``.
    segments : sequence of HarmonicSegment
        Ordered by ``start``.
    yaw : float, default 0.0
        The constant reference of the outputs that are not positions (the
        quadrotor's ψ_r).
    """

    def __init__(self, plant: str, segments: Sequence[HarmonicSegment], yaw: float = 0.0) -> None:
        names = tuple(PLANT_SPECS)
        if plant not in names:
            raise ValueError(f"plant must be {' or '.join(map(repr, names))}, got {plant!r}")
        if len(segments) == 0:
            raise ValueError("segments must not be empty")
        starts = [s.start for s in segments]
        if any(b <= a for a, b in zip(starts, starts[1:])):
            raise ValueError(f"segment starts must be increasing, got {starts}")
        n_positions = len(PLANT_SPECS[plant].position_outputs)
        for i, s in enumerate(segments):
            shapes = {np.shape(v) for v in (s.c0, s.c1, s.a, s.b)}
            if shapes != {(n_positions,)}:
                raise ValueError(
                    f"segments[{i}]: a {plant} path has {n_positions} coordinates, "
                    f"got coefficient shapes {sorted(shapes)}"
                )
        self.plant = plant
        self.n_positions = n_positions
        self.segments = tuple(segments)
        self.yaw = float(yaw)

    @property
    def joints(self) -> tuple[float, ...]:
        """The segment start times ``T_i``."""
        return tuple(s.start for s in self.segments)

    def active_segment(self, t: float) -> int:
        """Index i of the segment active at ``t`` (``T_i <= t < T_{i+1}``)."""
        i = 0
        for j, segment in enumerate(self.segments):
            if segment.start <= t:
                i = j
        return i

    def derivatives(self, t: float, r_state: ArrayLike | None = None) -> list[NDArray[np.float64]]:
        """Per output, the derivatives of the active segment or of the constant (SPEC §7)."""
        orders = self.orders
        positions = PLANT_SPECS[self.plant].position_outputs
        order = max(orders[j] for j in positions)
        path = self.segments[self.active_segment(t)].derivatives(t, order)  # (order + 1, d)
        out = []
        for j, r in enumerate(orders):
            if j in positions:
                out.append(path[: r + 1, positions.index(j)].copy())
            else:
                constant = np.zeros(r + 1)
                constant[0] = self.yaw
                out.append(constant)
        return out


def ellipse_reference(
    semi_axes: tuple[float, float] = (10.0, 25.0),
    omega: float = 0.1,
    centre: tuple[float, float] = (0.0, 0.0),
) -> PathReference:
    """``x_r = cx + A cos ωt, y_r = cy + B sin ωt`` for the tricycle (SPEC §7).

    The defaults are the ``tricycle-ellipse`` scenario (A = 10, B = 25,
    ω = 0.1 rad/s).
    """
    A, B = semi_axes
    segment = HarmonicSegment(
        start=0.0,
        beta0=0.0,
        rate=float(omega),
        c0=np.array(centre, dtype=np.float64),
        c1=np.zeros(2),
        a=np.array([A, 0.0]),
        b=np.array([0.0, B]),
    )
    return PathReference("tricycle", [segment])


class QuarterEllipseChain(PathReference):
    """Quarter ellipses through passing points (SPEC §7, docs/conventions.md).

    Between ``P_i`` and ``P_{i+1}`` an axis-aligned quarter ellipse with
    semi-axes ``|Δx|, |Δy|``. The first segment starts with a vertical
    tangent and tangents alternate: a segment that starts vertical has centre
    ``(x_{i+1}, y_i)``, one that starts horizontal has centre
    ``(x_i, y_{i+1})``. The ellipse angle starts at φ0 (the start point) and
    moves a quarter turn towards φ1 (the end point) at ``±rate``, so each
    segment lasts ``(π/2)/rate`` seconds.

    Parameters
    ----------
    waypoints : array_like, shape (n, 2)
        At least 2 passing points.
    rate : float, default 0.1
        The ellipse angle's rate [rad/s].

    Raises
    ------
    ValueError
        A segment with Δx = 0 or Δy = 0, or one that would reverse the
        direction of motion at a joint; the message names the waypoint's index
        and coordinates. Also fewer than 2 points, a wrong shape, non-finite
        coordinates or a non-positive rate.
    """

    def __init__(self, waypoints: ArrayLike, rate: float = 0.1) -> None:
        points = np.asarray(waypoints, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2:
            raise ValueError(f"waypoints must have shape (n, 2), got {points.shape}")
        if points.shape[0] < 2:
            raise ValueError(f"waypoints must hold at least 2 points, got {points.shape[0]}")
        bad = np.argwhere(~np.isfinite(points))
        if bad.size:
            i = int(bad[0, 0])
            raise ValueError(f"waypoint {i} at {_point(points[i])} is not finite")
        if not (np.isfinite(rate) and rate > 0):
            raise ValueError(f"rate must be finite and positive, got {rate!r}")
        self.waypoints = points
        self.rate = float(rate)
        self.duration = 0.5 * np.pi / self.rate
        segments = []
        starts_vertical = True
        for i in range(points.shape[0] - 1):
            (x0, y0), (x1, y1) = points[i], points[i + 1]
            dx, dy = x1 - x0, y1 - y0
            for name, delta in (("Δx", dx), ("Δy", dy)):
                if delta == 0:
                    raise ValueError(
                        f"waypoint {i + 1} at {_point(points[i + 1])} cannot be joined to "
                        f"waypoint {i} at {_point(points[i])} by a quarter ellipse: {name} = 0"
                    )
            if i > 0:
                # the previous segment started horizontal (vertical) iff this one
                # starts vertical (horizontal); it arrived moving along y (along x)
                # with the sign of its Δy (Δx), and this one must leave that way.
                prev_dx, prev_dy = points[i] - points[i - 1]
                arrive, leave, axis = (
                    (prev_dy, dy, "y") if starts_vertical else (prev_dx, dx, "x")
                )
                if np.sign(arrive) != np.sign(leave):
                    raise ValueError(
                        f"waypoint {i} at {_point(points[i])}: the quarter ellipse to waypoint "
                        f"{i + 1} at {_point(points[i + 1])} would reverse the direction of "
                        f"motion (arriving along {_sign(arrive)}{axis}, leaving along "
                        f"{_sign(leave)}{axis})"
                    )
            if starts_vertical:
                centre = (x1, y0)
                phi0 = 0.0 if x0 > x1 else np.pi  # start at an x-extreme
                phi1 = 0.5 * np.pi if dy > 0 else -0.5 * np.pi
            else:
                centre = (x0, y1)
                phi0 = 0.5 * np.pi if y0 > y1 else -0.5 * np.pi  # start at a y-extreme
                phi1 = 0.0 if x1 > x0 else np.pi
            turn = np.mod(phi1 - phi0 + np.pi, 2 * np.pi) - np.pi  # ±π/2
            segments.append(
                HarmonicSegment(
                    start=i * self.duration,
                    beta0=phi0,
                    rate=float(np.sign(turn)) * self.rate,
                    c0=np.array(centre),
                    c1=np.zeros(2),
                    a=np.array([abs(dx), 0.0]),
                    b=np.array([0.0, abs(dy)]),
                )
            )
            # this segment starts vertical iff the previous one started horizontal
            starts_vertical = not starts_vertical
        super().__init__("tricycle", segments)

    @property
    def t_end(self) -> float:
        """Time at which the last segment reaches the last waypoint."""
        return len(self.segments) * self.duration


def _point(p: ArrayLike) -> str:
    return "(" + ", ".join(f"{float(v):g}" for v in np.ravel(p)) + ")"


def _sign(v: float) -> str:
    return "+" if v > 0 else "-"


def quarter_ellipse_chain(
    waypoints: ArrayLike = PAPER_WAYPOINTS, rate: float = 0.1
) -> QuarterEllipseChain:
    """The quarter-ellipse chain through ``waypoints`` (default: the paper's)."""
    return QuarterEllipseChain(waypoints, rate)


def spiral_reference(
    vertical_rate: float = -0.1,
    radius: float = 0.5,
    angular_rate: float = 0.5,
    z0: float = -1.0,
    yaw: float = np.pi / 3,
) -> PathReference:
    """The quadrotor spiral of paper eq. 28 (SPEC §7).

    ``x_r = R cos(ω t), y_r = R sin(ω t), z_r = z0 + vz t, ψ_r = yaw`` with
    R = 1/2, ω = 1/2. ``vertical_rate = -0.1`` is ``quadrotor-spiral-descent``
    (which, z pointing down, climbs), ``+0.1`` is ``quadrotor-spiral-ascent``.
    """
    segment = HarmonicSegment(
        start=0.0,
        beta0=0.0,
        rate=float(angular_rate),
        c0=np.array([0.0, 0.0, z0]),
        c1=np.array([0.0, 0.0, vertical_rate / angular_rate]),  # z0 + vz t = z0 + (vz/ω) β
        a=np.array([radius, 0.0, 0.0]),
        b=np.array([0.0, radius, 0.0]),
    )
    return PathReference("quadrotor", [segment], yaw=yaw)


def quadrotor_waypoints_reference() -> PathReference:
    """The three segments of paper eq. 30–32 with SPEC §7's rates, ψ_r = 0.

    1. ``(5 sin β, 0, 2 cos β + 2)``, β = π − 0.2 t, for 0 ≤ t < 2.5π;
    2. ``(½ cos s + 9/2, ½ sin s, 2 + s/(5π))``, s = 0.5 (t − 2.5π), for 10π s;
    3. ``(4 sin β + 4, 0, 3 cos β)``, β = −0.2 (t − 12.5π), from 12.5π on.
    """
    zero = np.zeros(3)
    segments = [
        HarmonicSegment(0.0, np.pi, -0.2, np.array([0.0, 0.0, 2.0]), zero,
                        np.array([0.0, 0.0, 2.0]), np.array([5.0, 0.0, 0.0])),
        HarmonicSegment(2.5 * np.pi, 0.0, 0.5, np.array([4.5, 0.0, 2.0]),
                        np.array([0.0, 0.0, 1.0 / (5 * np.pi)]),
                        np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.5, 0.0])),
        HarmonicSegment(12.5 * np.pi, 0.0, -0.2, np.array([4.0, 0.0, 0.0]), zero,
                        np.array([0.0, 0.0, 3.0]), np.array([4.0, 0.0, 0.0])),
    ]
    return PathReference("quadrotor", segments, yaw=0.0)


# ---------------------------------------------------------------------------
# chaotic reference models (docs/conventions.md)
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Lorenz:
    """The Lorenz system ``f(λ) = (σ(λ2 − λ1), λ1(ρ − λ3) − λ2, λ1 λ2 − β λ3)``.

    f is quadratic, so its derivatives stop at :meth:`hessian_form`.
    """

    sigma: float = 10.0
    rho: float = 28.0
    beta: float = 8.0 / 3.0

    def f(self, lam: ArrayLike) -> NDArray[np.float64]:
        """``f(λ)``."""
        l1, l2, l3 = np.asarray(lam, dtype=np.float64)
        return np.array(
            [self.sigma * (l2 - l1), l1 * (self.rho - l3) - l2, l1 * l2 - self.beta * l3]
        )

    def jacobian(self, lam: ArrayLike) -> NDArray[np.float64]:
        """``Df(λ)``, shape (3, 3)."""
        l1, l2, l3 = np.asarray(lam, dtype=np.float64)
        return np.array(
            [
                [-self.sigma, self.sigma, 0.0],
                [self.rho - l3, -1.0, -l1],
                [l2, l1, -self.beta],
            ]
        )

    def hessian_form(self, u: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """``D²f[u, v]`` (constant in λ): ``(0, −(u1 v3 + u3 v1), u1 v2 + u2 v1)``."""
        u1, u2, u3 = np.asarray(u, dtype=np.float64)
        v1, v2, v3 = np.asarray(v, dtype=np.float64)
        return np.array([0.0, -(u1 * v3 + u3 * v1), u1 * v2 + u2 * v1])

    def time_derivatives(self, lam: ArrayLike, tau: float, order: int) -> list[NDArray[np.float64]]:
        """``λ, λ⁽¹⁾, ..., λ⁽order⁾`` along ``λ̇ = τ f(λ)`` (order <= 4).

        ``λ⁽¹⁾ = τ f``, ``λ⁽²⁾ = τ Df λ⁽¹⁾``, ``λ⁽³⁾ = τ (D²f[λ⁽¹⁾, λ⁽¹⁾] + Df λ⁽²⁾)``,
        ``λ⁽⁴⁾ = τ (3 D²f[λ⁽¹⁾, λ⁽²⁾] + Df λ⁽³⁾)``.
        """
        if order > 4:
            raise ValueError(f"order must be at most 4, got {order}")
        lam = np.asarray(lam, dtype=np.float64)
        Df = self.jacobian(lam)
        d = [lam, tau * self.f(lam)]
        d.append(tau * (Df @ d[1]))
        d.append(tau * (self.hessian_form(d[1], d[1]) + Df @ d[2]))
        d.append(tau * (3 * self.hessian_form(d[1], d[2]) + Df @ d[3]))
        return d[: order + 1]


def _reference_state(r_state: ArrayLike | None, n: int) -> NDArray[np.float64]:
    r = np.asarray(r_state, dtype=np.float64) if r_state is not None else None
    if r is None or r.shape != (n,):
        raise ValueError(
            f"this reference model needs its state r of shape ({n},), got "
            f"{None if r is None else r.shape}"
        )
    return r


class TricycleChaoticReference(Reference):
    """A unicycle whose turn rate is driven by a time-scaled Lorenz system.

    State ``r = (x_r, y_r, θ_r, λ1, λ2, λ3)``,
    ``ẋ_r = V cos θ_r, ẏ_r = V sin θ_r, θ̇_r = k λ1, λ̇ = τ f(λ)``,
    output ``(x_r, y_r)`` (docs/conventions.md).

    Parameters
    ----------
    V, k, tau : float
        Speed, turn-rate gain and Lorenz time scale (1, 0.02, 0.1).
    lorenz : Lorenz
    initial_state : array_like, shape (6,)
        Default ``(0, 0, π/2, 1, 1, 1)``.
    """

    plant = "tricycle"

    def __init__(
        self,
        V: float = 1.0,
        k: float = 0.02,
        tau: float = 0.1,
        lorenz: Lorenz = Lorenz(),
        initial_state: ArrayLike = (0.0, 0.0, np.pi / 2, 1.0, 1.0, 1.0),
    ) -> None:
        self.V, self.k, self.tau, self.lorenz = float(V), float(k), float(tau), lorenz
        self.initial_state = np.array(initial_state, dtype=np.float64)
        if self.initial_state.shape != (6,):
            raise ValueError(f"initial_state must have shape (6,), got {self.initial_state.shape}")

    def rhs(self, t: float, r_state: ArrayLike | None = None) -> NDArray[np.float64]:
        """``ṙ = f_r(r)``."""
        r = _reference_state(r_state, 6)
        theta, lam = r[2], r[3:6]
        return np.concatenate(
            [[self.V * np.cos(theta), self.V * np.sin(theta), self.k * lam[0]],
             self.tau * self.lorenz.f(lam)]
        )

    def derivatives(self, t: float, r_state: ArrayLike | None = None) -> list[NDArray[np.float64]]:
        """Lie derivatives of ``(x_r, y_r)`` along ``f_r``, up to order 3.

        With ``θ̇ = k λ1`` and ``θ̈ = k τ f1(λ)``: ``η̇ = V (cos θ, sin θ)``,
        ``η̈ = V θ̇ (−sin θ, cos θ)``,
        ``η''' = V θ̈ (−sin θ, cos θ) − V θ̇² (cos θ, sin θ)``.
        """
        r = _reference_state(r_state, 6)
        x, y, theta, lam = r[0], r[1], r[2], r[3:6]
        c, s = np.cos(theta), np.sin(theta)
        theta_dot = self.k * lam[0]
        theta_ddot = self.k * self.tau * self.lorenz.f(lam)[0]
        V = self.V
        return [
            np.array([x, V * c, -V * theta_dot * s, -V * theta_ddot * s - V * theta_dot**2 * c]),
            np.array([y, V * s, V * theta_dot * c, V * theta_ddot * c - V * theta_dot**2 * s]),
        ]


class QuadrotorChaoticReference(Reference):
    """The quadrotor's position follows a scaled, time-scaled Lorenz state.

    State ``r = λ``, ``λ̇ = τ f(λ)``; ``p_r = p0 + s (λ − λ(0))``, ``ψ_r = 0``
    (docs/conventions.md).

    Parameters
    ----------
    tau, scale : float
        Lorenz time scale and position scale (0.05, 0.05).
    origin : array_like, shape (3,)
        ``p0``, default ``(0, 0, −1)``.
    lorenz : Lorenz
    initial_state : array_like, shape (3,)
        ``λ(0)``, default ``(1, 1, 1)``.
    """

    plant = "quadrotor"

    def __init__(
        self,
        tau: float = 0.05,
        scale: float = 0.05,
        origin: ArrayLike = (0.0, 0.0, -1.0),
        lorenz: Lorenz = Lorenz(),
        initial_state: ArrayLike = (1.0, 1.0, 1.0),
    ) -> None:
        self.tau, self.scale, self.lorenz = float(tau), float(scale), lorenz
        self.origin = np.array(origin, dtype=np.float64)
        self.initial_state = np.array(initial_state, dtype=np.float64)
        if self.initial_state.shape != (3,):
            raise ValueError(f"initial_state must have shape (3,), got {self.initial_state.shape}")

    def rhs(self, t: float, r_state: ArrayLike | None = None) -> NDArray[np.float64]:
        """``λ̇ = τ f(λ)``."""
        return self.tau * self.lorenz.f(_reference_state(r_state, 3))

    def derivatives(self, t: float, r_state: ArrayLike | None = None) -> list[NDArray[np.float64]]:
        """``p_r^(k) = s λ^(k)`` for k <= 4 and ``ψ_r = 0``."""
        lam = _reference_state(r_state, 3)
        d = self.lorenz.time_derivatives(lam, self.tau, 4)
        position = [self.origin + self.scale * (lam - self.initial_state)]
        position += [self.scale * dk for dk in d[1:]]
        out = [np.array([position[k][i] for k in range(5)]) for i in range(3)]
        out.append(np.zeros(3))
        return out


# ---------------------------------------------------------------------------
# piecewise polynomials and minimum-snap trajectories (SPEC §7.1)
# ---------------------------------------------------------------------------
class PolynomialReference(Reference):
    """Per output, one polynomial per segment between knots ``t_0 < … < t_K`` (SPEC §7.1).

    Segment k is ``p_k(t) = Σ_j c[i, k, j] (t − t_k)^j``, active on
    ``[t_k, t_{k+1})`` (the last one up to ``t_K``). Before ``t_0`` and after
    ``t_K`` output i is the Taylor polynomial of degree ``extrapolation[i]`` of
    its end segment at the end knot.

    Parameters
    ----------
    plant : str
        The plant it is for (a name in ``PLANT_SPECS`` to drive :func:`simulate`).
    knots : array_like, shape (K + 1,)
    coefficients : array_like, shape (n_outputs, K, n_coefficients)
    orders : sequence of int
        The highest derivative supplied per output.
    extrapolation : sequence of int
        The degree of each output's continuation outside the knots.
    """

    def __init__(self, plant: str, knots: ArrayLike, coefficients: ArrayLike,
                 orders: Sequence[int], extrapolation: Sequence[int]) -> None:
        self.plant = plant
        self.knots = np.asarray(knots, dtype=np.float64)
        self.coefficients = np.asarray(coefficients, dtype=np.float64)
        self._orders = tuple(int(r) for r in orders)
        self.extrapolation = tuple(int(e) for e in extrapolation)
        n_outputs, segments, _ = self.coefficients.shape
        if self.knots.shape != (segments + 1,) or len(self._orders) != n_outputs:
            raise ValueError(f"knots {self.knots.shape} and orders {self._orders} do not fit "
                             f"coefficients {self.coefficients.shape}")

    @property
    def orders(self) -> tuple[int, ...]:
        """The highest derivative supplied per output."""
        return self._orders

    def derivatives(self, t: float, r_state: ArrayLike | None = None) -> list[NDArray[np.float64]]:
        """Per output, ``p^(m)(t)`` for ``m = 0..orders[i]`` of the piece active at ``t``."""
        segments = len(self.knots) - 1
        t_0, t_end = self.knots[0], self.knots[-1]
        k = 0 if t < t_0 else segments - 1 if t >= t_end else int(np.searchsorted(self.knots, t, "right")) - 1
        out = []
        for i, r in enumerate(self._orders):
            segment = np.polynomial.Polynomial(self.coefficients[i, k])
            if t < t_0 or t > t_end:
                # the Taylor polynomial of the end segment at its end knot
                origin = t_0 if t < t_0 else t_end
                at = origin - self.knots[k]
                e = self.extrapolation[i]
                taylor = [segment.deriv(m)(at) / math.factorial(m) for m in range(e + 1)]
                segment = np.polynomial.Polynomial(taylor)
                tau = t - origin
            else:
                tau = t - self.knots[k]
            out.append(np.array([segment.deriv(m)(tau) for m in range(r + 1)]))
        return out


def minimum_snap_coefficients(waypoints: ArrayLike, times: ArrayLike, order: int,
                              start: ArrayLike | None = None, end: ArrayLike | None = None,
                              ) -> NDArray[np.float64]:
    """The minimum-snap QP of SPEC §7.1, solved as written: coefficients (n_outputs, K, 2n).

    Per output, over polynomials of degree ``2n − 1`` per segment, minimise
    ``Σ_k ∫ (p_k^(n))² dt`` subject to ``p_k(t_k) = y_k``, ``p_k(t_{k+1}) = y_{k+1}``,
    derivatives 1..n−1 continuous at interior knots and given at both ends
    (``start``/``end``, shape (n − 1, n_outputs), default 0). The KKT system
    ``[[2H, Aᵀ], [A, 0]] [c; λ] = [0; b]`` is solved densely in the normalised
    time ``s = (t − t_k)/h_k`` of each segment.
    """
    points = np.asarray(waypoints, dtype=np.float64)
    knots = np.asarray(times, dtype=np.float64)
    h = np.diff(knots)
    segments, n_outputs, width = len(h), points.shape[1], 2 * order
    given = {"start": start, "end": end}
    ends = {k: np.zeros((order - 1, n_outputs)) if v is None else np.asarray(v, dtype=np.float64).reshape(order - 1, n_outputs)
            for k, v in given.items()}

    def row(m: int, s: float, scale: float) -> NDArray[np.float64]:
        """``d^m/dt^m`` of ``Σ_j a_j s^j`` at ``s``, times ``scale``, as a row over ``a``."""
        j = np.arange(width)
        falling = np.array([math.perm(int(p), m) for p in j], dtype=np.float64)
        return scale * falling * np.where(j >= m, s ** np.maximum(j - m, 0), 0.0)

    hessian = np.zeros((segments * width, segments * width))
    for k in range(segments):
        block = np.zeros((width, width))
        for i in range(order, width):
            for j in range(order, width):
                block[i, j] = math.perm(i, order) * math.perm(j, order) / (i + j - 2 * order + 1)
        hessian[k * width:(k + 1) * width, k * width:(k + 1) * width] = block * h[k] ** (1 - 2 * order)
    constraints, data = [], []

    def constrain(parts: list[tuple[int, NDArray[np.float64]]], value: NDArray[np.float64]) -> None:
        line = np.zeros(segments * width)
        for k, r in parts:
            line[k * width:(k + 1) * width] += r
        constraints.append(line)
        data.append(value)

    for k in range(segments):
        constrain([(k, row(0, 0.0, 1.0))], points[k])
        constrain([(k, row(0, 1.0, 1.0))], points[k + 1])
    for k in range(1, segments):
        for m in range(1, order):
            constrain([(k - 1, row(m, 1.0, h[k - 1] ** -m)), (k, -row(m, 0.0, h[k] ** -m))], np.zeros(n_outputs))
    for m in range(1, order):
        constrain([(0, row(m, 0.0, h[0] ** -m))], ends["start"][m - 1])
        constrain([(segments - 1, row(m, 1.0, h[-1] ** -m))], ends["end"][m - 1])
    a_matrix, b = np.array(constraints), np.array(data)
    kkt = np.block([[2 * hessian, a_matrix.T], [a_matrix, np.zeros((len(b), len(b)))]])
    solution = np.linalg.solve(kkt, np.vstack([np.zeros((segments * width, n_outputs)), b]))
    a = solution[: segments * width].T.reshape(n_outputs, segments, width)
    return a / h[None, :, None] ** np.arange(width)
