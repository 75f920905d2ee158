"""The built-in plants as symbolic plants (SPEC §3, §4, §8.6).

:func:`tricycle` and :func:`quadrotor` write SPEC §3's and §4's equations in
SymPy the way a user would (SPEC §8.1), with the built-ins' default grids and
names, so that ``pmlrs.plants.tricycle()`` describes itself like
``pmlrs.Tricycle()`` and gives the same controllers (SPEC §8.6).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from pmlrs import _core
from pmlrs.symbolic.grid import Grid, as_grid
from pmlrs.symbolic.plant import SymbolicPlant

__all__ = ["tricycle", "quadrotor", "unicycle", "pvtol"]


def _grids(builtin: _core.Plant, symbols: Mapping[str, sp.Symbol], grids: Mapping[str, Grid | ArrayLike] | None) -> dict:
    """The built-in's default grids, with ``grids`` overriding some coordinates
    (plain vertices keep the coordinate's boundary policy)."""
    defaults = builtin.pml_coordinates
    if grids is not None:
        if not isinstance(grids, Mapping):
            raise TypeError(f"grids must be a mapping {{coordinate name: Grid or vertices}}, got {type(grids).__name__}")
        unknown = [k for k in grids if k not in defaults]
        if unknown:
            raise ValueError(f"grids: unknown coordinate {unknown[0]!r}; the {builtin.name}'s PML coordinates are {tuple(defaults)}")
    result = {}
    for name, (boundary, vertices) in defaults.items():
        value = vertices if grids is None or name not in grids else grids[name]
        result[symbols[name]] = as_grid(value, f"grids[{name!r}]", boundary)
    return result


def tricycle(L: float = 1.0, M: float = np.pi / 3, grids: Mapping[str, Grid | ArrayLike] | None = None) -> SymbolicPlant:
    """The tricycle of SPEC §3, written as in SPEC §8.1.

    Parameters
    ----------
    L : float, default 1.0
        Wheel base [m].
    M : float, default pi/3
        Steering bound [rad] (``ψ = M tanh w``).
    grids : mapping, optional
        ``{"theta": ..., "w": ...}``: a :class:`~pmlrs.Grid` or vertices
        (which keep the default policy: θ periodic, w extrapolated).

    Returns
    -------
    SymbolicPlant
        States ``(x, y, theta, w, u, nu)``, inputs ``(mu1, mu2)``, outputs
        ``(x, y)`` of relative degree (3, 3); atoms cos θ, sin θ, tan(M tanh w)/L.
    """
    _core.Tricycle(L, M)  # the built-in's parameter checks
    x, y, th, w, u, mu2 = sp.symbols("x y theta w u mu2")
    L_, M_ = sp.symbols("L M", positive=True)
    K = sp.tan(M_ * sp.tanh(w)) / L_
    return SymbolicPlant(
        states=[x, y, th, w],
        inputs=[u, mu2],
        dynamics=[u * sp.cos(th), u * sp.sin(th), u * K, mu2],
        outputs=[x, y],
        extension={u: 2},
        parameters={L_: float(L), M_: float(M)},
        pml=_grids(_core.Tricycle(L, M), {"theta": th, "w": w}, grids),
        # driving speed v_s = u / cos ψ and steering rate u2 = ψ̇ = M sech²(w) μ2, ψ = M tanh w
        physical_inputs={"v_s": u / sp.cos(M_ * sp.tanh(w)), "u2": M_ / sp.cosh(w) ** 2 * mu2},
        name="tricycle",
        state_names=["x", "y", "theta", "w", "u", "nu"],
        input_names=["mu1", "mu2"],
    )


def quadrotor(
    m: float = 0.7,
    Ix: float = 1.242,
    Iy: float = 1.242,
    Iz: float = 1.242,
    d: float = 0.3,
    g: float = 9.81,
    grids: Mapping[str, Grid | ArrayLike] | None = None,
) -> SymbolicPlant:
    """The quadrotor of SPEC §4 (z down), written as in SPEC §8.1.

    The thrust ``u1`` is extended by two integrators (``ζ = u1``, ``ξ = u̇1``).

    Parameters
    ----------
    m, Ix, Iy, Iz, d, g : float
        Mass, moments of inertia, rotor arm and gravity (SPEC §4's defaults).
    grids : mapping, optional
        ``{"psi": ..., "theta": ..., "phi": ...}``: a :class:`~pmlrs.Grid` or
        vertices (which keep the default policy: ψ periodic, θ and φ extrapolated).

    Returns
    -------
    SymbolicPlant
        States ``(x, y, z, psi, theta, phi, v1, v2, v3, p, q, r, zeta, xi)``,
        inputs ``(mu1, ..., mu4)``, outputs ``(x, y, z, psi)`` of relative
        degree (4, 4, 4, 2); yaw has metrics of its own.
    """
    builtin = _core.Quadrotor(m, Ix, Iy, Iz, d, g)  # the built-in's parameter checks
    x, y, z, psi, th, ph = sp.symbols("x y z psi theta phi")
    v1, v2, v3, p, q, r = sp.symbols("v1 v2 v3 p q r")
    u1, u2, u3, u4 = sp.symbols("u1 u2 u3 u4")
    m_, Ix_, Iy_, Iz_, d_, g_ = sp.symbols("m Ix Iy Iz d g", positive=True)
    sin, cos, tan = sp.sin, sp.cos, sp.tan
    # α̇ = W(θ, φ) ω
    W = sp.Matrix([
        [0, sin(ph) / cos(th), cos(ph) / cos(th)],
        [0, cos(ph), -sin(ph)],
        [1, sin(ph) * tan(th), cos(ph) * tan(th)],
    ])
    # v̇ = g e3 + ζ G(α)
    G = sp.Matrix([
        -(cos(ph) * cos(psi) * sin(th) + sin(ph) * sin(psi)) / m_,
        -(cos(ph) * sin(th) * sin(psi) - sin(ph) * cos(psi)) / m_,
        -(cos(th) * cos(ph)) / m_,
    ])
    alpha_dot = W * sp.Matrix([p, q, r])
    dynamics = [
        v1, v2, v3,
        *alpha_dot,
        u1 * G[0], u1 * G[1], g_ + u1 * G[2],
        (Iy_ - Iz_) / Ix_ * q * r + d_ / Ix_ * u2,
        (Iz_ - Ix_) / Iy_ * r * p + d_ / Iy_ * u3,
        (Ix_ - Iy_) / Iz_ * p * q + u4 / Iz_,
    ]
    return SymbolicPlant(
        states=[x, y, z, psi, th, ph, v1, v2, v3, p, q, r],
        inputs=[u1, u2, u3, u4],
        dynamics=dynamics,
        outputs=[x, y, z, psi],
        extension={u1: 2},
        parameters={m_: float(m), Ix_: float(Ix), Iy_: float(Iy), Iz_: float(Iz), d_: float(d), g_: float(g)},
        pml=_grids(builtin, {"psi": psi, "theta": th, "phi": ph}, grids),
        position_outputs=["x", "y", "z"],
        name="quadrotor",
        state_names=["x", "y", "z", "psi", "theta", "phi", "v1", "v2", "v3", "p", "q", "r", "zeta", "xi"],
        input_names=["mu1", "mu2", "mu3", "mu4"],
        metric_outputs={"yaw": "psi"},
        downward_outputs=["z"],
    )


def unicycle(grids: Mapping[str, Grid | ArrayLike] | None = None) -> SymbolicPlant:
    """A unicycle, written as in SPEC §8.1: not a built-in plant (scenario ``unicycle-ellipse``).

    ``ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω`` with the speed ``v`` extended by one
    integrator (SPEC §8.1's ``extension``), so that both inputs appear in the
    second derivatives of ``(x, y)``; the decoupling matrix
    ``[[cos θ, −v sin θ], [sin θ, v cos θ]]`` is singular only at ``v = 0``.

    Parameters
    ----------
    grids : mapping, optional
        ``{"theta": ...}``: a :class:`~pmlrs.Grid` or vertices (periodic on
        ``[−π, π]``); default 13 uniform vertices, as the tricycle's θ.

    Returns
    -------
    SymbolicPlant
        States ``(x, y, theta, v)``, inputs ``(v_d1, omega)``, outputs
        ``(x, y)`` of relative degree (2, 2); atoms cos θ, sin θ.
    """
    x, y, th, v, om = sp.symbols("x y theta v omega")
    default = {"theta": Grid(np.linspace(-np.pi, np.pi, 13), ("periodic", 2 * np.pi))}
    return SymbolicPlant(
        states=[x, y, th],
        inputs=[v, om],
        dynamics=[v * sp.cos(th), v * sp.sin(th), om],
        outputs=[x, y],
        extension={v: 1},
        pml=_own_grids("unicycle", default, {"theta": th}, grids),
        physical_inputs={"v": v, "omega": om},
        name="unicycle",
    )


#: The PVTOL's default tilt grid: the quadrotor's θ/φ vertices (SPEC §4), dense near hover.
PVTOL_TILT = (-5 * np.pi / 12, -np.pi / 100, -np.pi / 200, 0.0, np.pi / 200, np.pi / 100, 5 * np.pi / 12)


def pvtol(
    m: float = 1.0,
    J: float = 0.1,
    g: float = 9.81,
    grids: Mapping[str, Grid | ArrayLike] | None = None,
) -> SymbolicPlant:
    """A planar VTOL aircraft, written as in SPEC §8.1: not a built-in plant (scenario ``pvtol-circle``).

    Position ``(x, z)`` with **z pointing up** (gravity is ``−g`` along z, unlike
    the quadrotor's north-east-down frame), pitch θ, thrust ``T`` along the body
    axis and torque ``τ``::

        ẋ = vx, ż = vz, θ̇ = ω,
        v̇x = −(T/m) sin θ, v̇z = (T/m) cos θ − g, ω̇ = τ/J.

    The thrust is extended by two integrators (as the quadrotor's, SPEC §4), so
    both inputs appear in the fourth derivatives of ``(x, z)``; the decoupling
    matrix has determinant ``T / (m² J)``, regular while the thrust is positive.

    Parameters
    ----------
    m : float, default 1.0
        Mass [kg].
    J : float, default 0.1
        Moment of inertia about the pitch axis [kg m²].
    g : float, default 9.81
        Gravity [m/s²].
    grids : mapping, optional
        ``{"theta": ...}``: a :class:`~pmlrs.Grid` or vertices (extrapolated);
        default :data:`PVTOL_TILT`, the quadrotor's tilt grid.

    Returns
    -------
    SymbolicPlant
        States ``(x, z, theta, vx, vz, omega, T, T_d1)``, inputs ``(T_d2, tau)``,
        outputs ``(x, z)`` of relative degree (4, 4); atoms sin θ, cos θ.
    """
    for label, value in (("m", m), ("J", J), ("g", g)):
        if not (isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and value > 0):
            raise ValueError(f"{label} must be a finite positive number, got {value!r}")
    x, z, th, vx, vz, om, T, tau = sp.symbols("x z theta vx vz omega T tau")
    m_, J_, g_ = sp.symbols("m J g", positive=True)
    default = {"theta": Grid(PVTOL_TILT, "extrapolate")}
    return SymbolicPlant(
        states=[x, z, th, vx, vz, om],
        inputs=[T, tau],
        dynamics=[vx, vz, om, -T / m_ * sp.sin(th), T / m_ * sp.cos(th) - g_, tau / J_],
        outputs=[x, z],
        extension={T: 2},
        parameters={m_: float(m), J_: float(J), g_: float(g)},
        pml=_own_grids("pvtol", default, {"theta": th}, grids),
        physical_inputs={"T": T, "tau": tau},
        name="pvtol",
    )


def _own_grids(plant: str, defaults: Mapping[str, Grid], symbols: Mapping[str, sp.Symbol],
               grids: Mapping[str, Grid | ArrayLike] | None) -> dict:
    """``defaults`` with ``grids`` overriding some coordinates (plain vertices keep the default policy)."""
    if grids is not None:
        if not isinstance(grids, Mapping):
            raise TypeError(f"grids must be a mapping {{coordinate name: Grid or vertices}}, got {type(grids).__name__}")
        unknown = [k for k in grids if k not in defaults]
        if unknown:
            raise ValueError(f"grids: unknown coordinate {unknown[0]!r}; the {plant}'s PML coordinates are {tuple(defaults)}")
    return {
        symbols[name]: grid if grids is None or name not in grids else as_grid(grids[name], f"grids[{name!r}]", grid.boundary)
        for name, grid in defaults.items()
    }
