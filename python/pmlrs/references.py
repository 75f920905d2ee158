"""Reference trajectories and reference models (SPEC §7).

Every reference supplies, per output i, ``eta_r,i`` and its time derivatives
up to the plant's relative degree (3 for the tricycle's ``x, y``; 4 for the
quadrotor's ``x, y, z`` and 2 for its yaw)::

    ref.plant                  # a name: "tricycle", "quadrotor", "minsnap", "symbolic", ...
    ref.relative_degrees       # (3, 3) | (4, 4, 4, 2): the derivatives supplied per output
    ref.derivatives(t, state)  # list of (r_i + 1,) arrays
    ref.value(t, state)        # eta_r, (n_outputs,)

A *reference model* has a state of its own (``ref.n_states > 0``,
``ref.initial_state``, ``ref.rhs(t, state)``) that a simulation integrates
together with the plant; its derivatives are Lie derivatives along the model.

================================  =========  ==============================================
class                             plant      what
================================  =========  ==============================================
:class:`Ellipse`                  tricycle   ``x_r = cx + A cos wt, y_r = cy + B sin wt``
:class:`QuarterEllipseChain`      tricycle   quarter ellipses through any waypoint list
:class:`Spiral`                   quadrotor  the helix of paper eq. 28 (descent / ascent)
:class:`QuadrotorWaypoints`       quadrotor  the three-segment path of paper eq. 30-32
:class:`ChaoticTricycle`          tricycle   a unicycle steered by a Lorenz system
:class:`ChaoticQuadrotor`         quadrotor  a scaled, time-scaled Lorenz state
:func:`Symbolic`                  any        SymPy expressions of t, one per output (SPEC §8.5)
:class:`MinSnap`                  any        minimum snap / jerk through waypoints (SPEC §7.1)
:class:`PiecewisePolynomial`      any        polynomials between knots, e.g. splines (SPEC §7.1)
================================  =========  ==============================================

A reference drives any plant whose outputs fit: one derivative chain per
output, each up to at least the output's relative degree (SPEC §8.5).

Defaults reproduce the scenarios of SPEC §7. All are implemented in the Rust
core; :mod:`pmlrs.numpy_reference.references` is the NumPy reference of the same.
"""

from pmlrs._core import (
    ChaoticQuadrotor,
    ChaoticTricycle,
    Ellipse,
    QuadrotorWaypoints,
    QuarterEllipseChain,
    Reference,
    PiecewisePolynomial,
    Spiral,
)
from pmlrs._minsnap import MinSnap

__all__ = [
    "Reference",
    "Ellipse",
    "QuarterEllipseChain",
    "Spiral",
    "QuadrotorWaypoints",
    "ChaoticTricycle",
    "ChaoticQuadrotor",
    "Symbolic",
    "MinSnap",
    "PiecewisePolynomial",
]


def Symbolic(t, exprs, orders=None, name="symbolic", duration=None) -> Reference:  # noqa: N802 (a reference "class", API.md)
    """A reference from SymPy expressions of the symbol ``t``, one per output (SPEC §8.5).

    Parameters
    ----------
    t : sympy.Symbol
        The time symbol; the expressions may depend on nothing else.
    exprs : sequence of sympy.Expr
        ``eta_r,j(t)`` per output.
    orders : int or sequence of int, optional
        The highest derivative supplied per output (at least the plant's
        relative degree); 4 for every output by default.
    name : str, default "symbolic"
        Shown in messages (``reference.plant``).
    duration : float, optional
        How long the trajectory is meant to run [s] (``reference.duration``).

    Returns
    -------
    Reference
        Evaluated in the Rust core; drives any plant whose outputs fit.
    """
    from pmlrs.symbolic.reference import symbolic_reference

    return symbolic_reference(t, exprs, orders, name, duration)
