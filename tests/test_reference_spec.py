"""The reference's plant registry (issue 10, design §2.7).

Each :class:`~pmlrs.numpy_reference.PlantSpec` states its plant's facts itself; they
must equal what the compiled plant says of itself. The lookups fail with
messages that name the argument and the known plants, and the generic
machinery (controller, simulation, metrics, path references) runs a plant
that exists only as a spec built from data.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pmlrs
from pmlrs import numpy_reference as ref
from pmlrs.numpy_reference import (
    PLANT_SPECS,
    PLANTS,
    QUADROTOR,
    TRICYCLE,
    Controller,
    HarmonicSegment,
    LieTerms,
    PathReference,
    PlantSpec,
    QuadrotorParams,
    Reference,
    SmoothFunction,
    TricycleParams,
    compute_metrics,
    plant_spec,
    resolve_plant,
    simulate,
)

COMPILED = [(TRICYCLE, pmlrs.Tricycle()), (QUADROTOR, pmlrs.Quadrotor())]
IDS = ["tricycle", "quadrotor"]


# ---------------------------------------------------------------------------
# the specs against the compiled plants' descriptions
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(("spec", "plant"), COMPILED, ids=IDS)
def test_spec_facts_equal_the_compiled_plant(spec, plant):
    assert spec.name == plant.name
    assert spec.state_names == plant.state_names
    assert spec.input_names == plant.input_names
    assert spec.output_names == plant.output_names
    assert spec.physical_input_names == plant.physical_input_names
    assert spec.relative_degrees == plant.relative_degrees
    assert spec.position_outputs == plant.position_outputs
    assert dict(spec.metric_outputs) == plant.metric_outputs
    assert (spec.n_states, spec.n_inputs, spec.n_outputs) == (plant.n_states, plant.n_inputs, plant.n_outputs)
    # The reference's default M is np.pi / 3, the core's the correctly rounded
    # π/3: they differ in the last bits, so the defaults agree to round-off only.
    assert dataclasses.asdict(spec.params_type()) == pytest.approx(plant.parameters, rel=1e-15, abs=0)


@pytest.mark.parametrize(("spec", "plant"), COMPILED, ids=IDS)
def test_spec_coordinates_equal_the_compiled_plant(spec, plant):
    grids = spec.default_grids()
    coordinates = plant.pml_coordinates
    assert list(grids) == list(coordinates) == list(spec.coordinate_states)
    assert set(spec.periods) <= set(coordinates)
    for name, (boundary, vertices) in coordinates.items():
        np.testing.assert_array_equal(grids[name], vertices)
        assert boundary == (("periodic", spec.periods[name]) if name in spec.periods else "extrapolate")
        assert plant.state_names[spec.coordinate_states[name]] == name


@pytest.mark.parametrize(("spec", "plant"), COMPILED, ids=IDS)
def test_spec_equations_agree_with_the_compiled_plant(spec, plant):
    rng = np.random.default_rng(3)
    params = spec.params_type()
    for _ in range(20):
        x = rng.normal(size=spec.n_states)
        mu = rng.normal(size=spec.n_inputs)
        np.testing.assert_allclose(spec.rhs(x, mu, params), plant.rhs(x, mu), rtol=1e-13, atol=1e-13)
        np.testing.assert_array_equal(spec.outputs(x), plant.output(x))
        np.testing.assert_allclose(
            spec.physical_inputs(x, mu, params), plant.physical_inputs(x, mu), rtol=1e-13, atol=1e-13
        )


def test_old_names_alias_the_specs():
    assert PLANTS == tuple(PLANT_SPECS) == ("tricycle", "quadrotor")
    assert PLANT_SPECS == {"tricycle": TRICYCLE, "quadrotor": QUADROTOR}
    assert ref.TRICYCLE_PERIODS is TRICYCLE.periods and ref.QUADROTOR_PERIODS is QUADROTOR.periods
    assert ref.TRICYCLE_STATE_NAMES is TRICYCLE.state_names
    assert ref.QUADROTOR_RELATIVE_DEGREES is QUADROTOR.relative_degrees
    assert TRICYCLE.default_grids is ref.tricycle_default_grids
    assert QUADROTOR.functions is ref.quadrotor_functions
    assert TRICYCLE.params_type is TricycleParams and QUADROTOR.params_type is QuadrotorParams
    # default grids are fresh arrays: changing one changes no spec
    TRICYCLE.default_grids()["theta"][:] = 0.0
    assert TRICYCLE.default_grids()["theta"][0] == -np.pi


# ---------------------------------------------------------------------------
# registry lookups and their errors
# ---------------------------------------------------------------------------
def test_plant_spec_by_name_or_parameters():
    assert plant_spec("tricycle") is TRICYCLE
    assert plant_spec(QuadrotorParams(m=2.0)) is QUADROTOR

    @dataclasses.dataclass(frozen=True)
    class HeavyTricycle(TricycleParams):
        pass

    assert plant_spec(HeavyTricycle()) is TRICYCLE
    assert resolve_plant(HeavyTricycle()) == ("tricycle", HeavyTricycle())
    assert resolve_plant("quadrotor") == ("quadrotor", QuadrotorParams())


def test_unknown_plants_name_the_argument_and_the_known_plants():
    known = r"\('tricycle', 'quadrotor'\)"
    with pytest.raises(ValueError, match=rf"^plant must be one of {known}, got 'boat'$"):
        plant_spec("boat")
    with pytest.raises(ValueError, match=rf"^plant must be one of {known}, got 'boat'$"):
        resolve_plant("boat")
    with pytest.raises(ValueError, match=rf"^plant must be one of {known}, got 'boat'$"):
        compute_metrics(np.zeros((3, 2)), "boat", np.zeros(3), 1.0)
    with pytest.raises(ValueError, match=rf"^plant must be one of {known}, got 'boat'$"):
        Controller("boat", "exact")

    class BoatReference(Reference):
        plant = "boat"

    with pytest.raises(ValueError, match=rf"^plant must be one of {known}, got 'boat'$"):
        BoatReference().orders
    with pytest.raises(ValueError, match=r"^plant must be 'tricycle' or 'quadrotor', got 'boat'$"):
        PathReference("boat", [])
    with pytest.raises(TypeError, match=r"^plant must be 'tricycle', 'quadrotor' or a parameter object, got 3$"):
        plant_spec(3)
    with pytest.raises(TypeError, match=r"^params for the tricycle must be TricycleParams, got QuadrotorParams"):
        resolve_plant("tricycle", QuadrotorParams())
    with pytest.raises(ValueError, match="disagree"):
        resolve_plant(TricycleParams(), TricycleParams(L=2.0))


# ---------------------------------------------------------------------------
# a plant defined from data at run time
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SwingParams:
    """``φ̈ = k sin φ + μ1``, ``ẍ = μ2``."""

    k: float = 0.5


def _swing_rhs(state, mu, params):
    s, mu = np.asarray(state, dtype=np.float64), np.asarray(mu, dtype=np.float64)
    phi, omega, v = s[..., 0], s[..., 1], s[..., 3]
    return np.stack(np.broadcast_arrays(omega, params.k * np.sin(phi) + mu[..., 0], v, mu[..., 1]), axis=-1)


def _swing_lie_terms(state, pv, params):
    phi, omega, x, v = state
    return LieTerms(
        [np.array([phi, omega]), np.array([x, v])],
        np.array([params.k * pv.f("sin"), 0.0]),
        np.eye(2),
    )


def swing_spec(**changes) -> PlantSpec:
    """A swinging angle (output 0, a metric output) and a cart position (output 1)."""
    fields = dict(
        name="swing",
        params_type=SwingParams,
        state_names=("phi", "omega", "x", "v"),
        input_names=("mu1", "mu2"),
        output_names=("phi", "x"),
        physical_input_names=("torque", "force"),
        relative_degrees=(2, 2),
        position_outputs=(1,),
        metric_outputs={"phi": 0},
        rhs=_swing_rhs,
        outputs=lambda state: np.asarray(state, dtype=np.float64)[..., [0, 2]],
        physical_inputs=lambda state, mu, params: np.asarray(mu, dtype=np.float64),
        functions=lambda params: {
            "sin": SmoothFunction(
                ("phi",), lambda c: np.sin(c["phi"]), {"phi": lambda c: np.cos(c["phi"])}
            )
        },
        default_grids=lambda: {"phi": np.linspace(-np.pi, np.pi, 25)},
        periods={"phi": 2 * np.pi},
        coordinate_states={"phi": 0},
        lie_terms=_swing_lie_terms,
    )
    fields.update(changes)
    return PlantSpec(**fields)


@pytest.mark.parametrize("variant", ["exact", "pml", "pml-cellwise"])
def test_a_plant_from_data_runs_through_the_generic_machinery(monkeypatch, variant):
    spec = swing_spec()
    monkeypatch.setitem(PLANT_SPECS, spec.name, spec)
    assert resolve_plant(SwingParams(k=0.3)) == ("swing", SwingParams(k=0.3))
    # the cart follows x_r = cos(t/2); the angle is held at 0.25 ("yaw")
    path = HarmonicSegment(0.0, 0.0, 0.5, np.zeros(1), np.zeros(1), np.ones(1), np.zeros(1))
    reference = PathReference("swing", [path], yaw=0.25)
    d = reference.derivatives(0.0)
    np.testing.assert_array_equal(d[0], [0.25, 0.0, 0.0])
    np.testing.assert_allclose(d[1], [1.0, 0.0, -0.25])
    result = simulate("swing", variant, reference, [1.0, 0.0, 0.5, 0.0], 0.01, 8.0)
    assert result.status == "ok", result.message
    assert result.state.shape == (801, 4) and result.mu.shape == result.inputs.shape == (801, 2)
    assert set(result.metrics) == {f"{k}_{m}error" for k in ("final", "max", "rms", "settled") for m in ("", "phi_")}
    assert result.metrics["max_error"] == pytest.approx(0.5) and result.metrics["final_error"] < 1e-2
    assert result.metrics["max_phi_error"] == pytest.approx(0.75) and result.metrics["final_phi_error"] < 1e-2
    assert result.metrics == compute_metrics(result.error, "swing", result.t, 8.0)
    assert np.abs(result.error[:, 1]).max() == pytest.approx(result.metrics["max_error"], rel=1e-15)


def test_a_spec_checks_that_its_facts_fit():
    with pytest.raises(ValueError, match=r"PlantSpec 'swing': 1 relative degrees for 2 outputs"):
        swing_spec(relative_degrees=(2,))
    with pytest.raises(ValueError, match=r"position_outputs \[2\] are not indices"):
        swing_spec(position_outputs=(2,))
    with pytest.raises(ValueError, match=r"metric_outputs \[-1\] are not indices"):
        swing_spec(metric_outputs={"phi": -1})
    with pytest.raises(ValueError, match="coordinate 'phi' reads state 4"):
        swing_spec(coordinate_states={"phi": 4})
    with pytest.raises(ValueError, match="default grids for .* but coordinate states for"):
        swing_spec(coordinate_states={"omega": 1})
    with pytest.raises(ValueError, match=r"periods of unknown coordinates \['psi'\]"):
        swing_spec(periods={"psi": 2 * np.pi})
