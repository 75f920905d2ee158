"""The python-control bridge (issue 14): pmlrs plants and tracking controllers as
:class:`control.NonlinearIOSystem` objects with pmlrs's signal names, so that
``control.interconnect``, ``control.input_output_response`` and the rest of
python-control's tools work on them.

Signals are named as the plant names them: the plant system's inputs are the new
inputs μ (``plant.input_names``) and its outputs the (extended) state
(``plant.state_names``), the controller's the other way round. Interconnected by
name they form the closed loop of SPEC §5 — with python-control's integrator
instead of pmlrs's RK4 (SPEC §6), so results agree to the integrators' tolerances,
not bit for bit (tests: ~1e-6 m on tricycle-ellipse and quadrotor-spiral-descent).

Needs python-control (``pip install "pmlrs[control]"``).

Examples
--------
>>> import control, pmlrs                                     # doctest: +SKIP
>>> sc = pmlrs.Scenario.named("tricycle-ellipse")
>>> plant = pmlrs.control.plant_nlsys(sc.plant)
>>> law = pmlrs.control.controller_nlsys(pmlrs.Controller(sc.plant, "pml"), sc.reference)
>>> loop = control.interconnect([plant, law], inplist=[], outlist=list(sc.plant.state_names))
>>> response = control.input_output_response(loop, [0, 1, 2], X0=sc.initial_state)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pmlrs import _core
from pmlrs._validate import as_plant
from pmlrs.controller import Controller

__all__ = ["plant_nlsys", "controller_nlsys"]


def _control() -> Any:
    try:
        import control
    except ImportError:
        raise ImportError('pmlrs.control needs python-control: pip install "pmlrs[control]"') from None
    return control


def plant_nlsys(plant: Any, name: str | None = None) -> Any:
    """The plant's extended system ``Ẋ = f(X, μ)`` (SPEC §3, §4, §8) with output ``X``.

    Parameters
    ----------
    plant : Tricycle, Quadrotor, SymbolicPlant or a compiled plant
    name : str, optional
        The system's name (default the plant's).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``plant.input_names``, states and outputs ``plant.state_names``;
        ``params`` are not used (the plant's parameters are its own).
    """
    control = _control()
    plant = as_plant(plant, "plant")
    return control.nlsys(
        lambda t, x, u, params: plant.rhs(x, u),
        lambda t, x, u, params: np.asarray(x, dtype=np.float64),
        inputs=list(plant.input_names),
        outputs=list(plant.state_names),
        states=list(plant.state_names),
        name=plant.name if name is None else name,
    )


def controller_nlsys(controller: Controller, reference: _core.Reference, name: str = "controller") -> Any:
    """The tracking law ``μ = A⁻¹(v − b)`` (SPEC §5) of ``controller`` on ``reference``.

    Parameters
    ----------
    controller : pmlrs.Controller
    reference : pmlrs.references.Reference
        A reference that fits the controller's plant; a reference *model* (one
        with a state, e.g. the chaotic references) becomes the system's state,
        integrated by python-control (its initial value ``reference.initial_state``).
    name : str, default "controller"

    Returns
    -------
    control.NonlinearIOSystem
        Inputs: the plant's state names; outputs: its input names (μ); states:
        the reference model's (``reference.state_names``, none for a plain
        trajectory).

    Raises
    ------
    TypeError
        ``controller`` is not a :class:`pmlrs.Controller` or ``reference`` not a reference.
    ControlError
        A reference that does not fit the plant.
    """
    control = _control()
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a pmlrs.Controller, got {type(controller).__name__}")
    if not isinstance(reference, _core.Reference):
        raise TypeError(f"reference must be a pmlrs.references.Reference, got {type(reference).__name__}")
    plant = controller.plant
    _core.check_reference(reference, plant)
    n_ref = reference.n_states

    # the time of a zero-input pass answered with 0 (None: the last call was not one)
    zero_pass: list[float | None] = [None]

    def law(t: float, r: Any, x: Any, params: Any) -> Any:
        try:
            mu = controller.control(t, x, reference, np.asarray(r, dtype=np.float64) if n_ref else None)
        except _core.SingularControlError:
            # python-control resolves an interconnection by evaluating every output on
            # zero inputs first, then on the connected ones; a law singular at X = 0 (the
            # built-ins are) gives 0 for that first pass (NaN would spread through its
            # connection matrix product). The connected pass comes next at the same t: if it
            # is X = 0 too, the plant really is there, and the singularity raises (SPEC §5).
            if np.any(np.asarray(x)) or zero_pass[0] == t:
                zero_pass[0] = None
                raise
            zero_pass[0] = t
            return np.zeros(plant.n_inputs)
        zero_pass[0] = None
        return mu

    signals = {"inputs": list(plant.state_names), "outputs": list(plant.input_names), "name": name}
    if not n_ref:  # a static law
        return control.nlsys(None, law, **signals)
    return control.nlsys(lambda t, r, x, params: reference.rhs(t, r), law, states=list(reference.state_names),
                         **signals)
