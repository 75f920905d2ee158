"""Bad symbolic plant definitions raise errors that name what is at fault (SPEC §8.1–§8.2).

Every case starts from a good unicycle definition and breaks one thing.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp
from capped import run_capped

import pmlrs
from pmlrs.symbolic import (
    AtomTableError,
    CoordinateError,
    DecouplingError,
    DuplicateSymbolError,
    ExpressionTooLargeError,
    GridError,
    NonAffineInputError,
    NonDifferentiableError,
    OutputInputError,
    ParameterError,
    RelativeDegreeError,
    SymbolicPlantError,
    SymbolicPlantTypeError,
    UndeclaredSymbolError,
    UnsupportedFunctionError,
)

x, y, th, v, om, k = sp.symbols("x y theta v omega k")
ANGLES = np.linspace(-np.pi, np.pi, 13)


def unicycle(**changes):
    """ẋ = v cos θ, ẏ = v sin θ, θ̇ = k ω with one integrator before v: r = (2, 2)."""
    arguments = dict(
        states=[x, y, th],
        inputs=[v, om],
        dynamics=[v * sp.cos(th), v * sp.sin(th), k * om],
        outputs=[x, y],
        extension={v: 1},
        parameters={k: 1.0},
        pml={th: pmlrs.Grid(ANGLES, boundary=("periodic", 2 * np.pi))},
        name="unicycle",
    )
    arguments.update(changes)
    return pmlrs.SymbolicPlant(**arguments)


def test_the_good_definition_derives():
    plant = unicycle()
    assert plant.relative_degrees == (2, 2)
    assert plant.state_names == ("x", "y", "theta", "v")
    assert plant.input_names == ("v_d1", "omega")


def test_every_error_is_a_value_or_type_error():
    assert issubclass(SymbolicPlantError, ValueError) and issubclass(SymbolicPlantTypeError, TypeError)
    for cls in (CoordinateError, DecouplingError, DuplicateSymbolError, GridError, NonAffineInputError,
                NonDifferentiableError, OutputInputError, ParameterError, RelativeDegreeError,
                UndeclaredSymbolError, UnsupportedFunctionError, AtomTableError, ExpressionTooLargeError):
        assert issubclass(cls, SymbolicPlantError)
    assert pmlrs.SymbolicPlantError is SymbolicPlantError


def test_undeclared_free_symbol():
    K = sp.Symbol("K")
    with pytest.raises(UndeclaredSymbolError, match=r"dynamics\[2\] \(dtheta/dt\) uses the symbol K.*parameters=\{K: \.\.\.\}"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th), K * om])
    with pytest.raises(UndeclaredSymbolError, match=r"outputs\[1\] .* uses the symbol K"):
        unicycle(outputs=[x, K * y])


def test_symbol_with_other_assumptions_than_the_declared_one():
    theta_real = sp.Symbol("theta", real=True)
    with pytest.raises(UndeclaredSymbolError, match="theta whose assumptions"):
        unicycle(dynamics=[v * sp.cos(theta_real), v * sp.sin(th), k * om])


@pytest.mark.parametrize("value", [np.inf, -np.inf, np.nan])
def test_non_finite_parameter(value):
    with pytest.raises(ParameterError, match=r"parameter k must be finite"):
        unicycle(parameters={k: value})


@pytest.mark.parametrize("value", [0.0, -2.0])
def test_parameter_declared_positive_needs_a_positive_value(value):
    positive = sp.Symbol("k", positive=True)
    with pytest.raises(ParameterError, match=rf"parameter k is declared positive, so it must be > 0, got {value}"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th), positive * om], parameters={positive: value})
    assert unicycle(parameters={k: -2.0}).parameters == {"k": -2.0}  # a plain symbol takes either sign


@pytest.mark.parametrize("value", ["1.0", True, 1 + 2j, None, sp.Symbol("z")])
def test_parameter_that_is_not_a_real_number(value):
    with pytest.raises(SymbolicPlantTypeError, match="parameter k must be a real number"):
        unicycle(parameters={k: value})


def test_dynamics_of_the_wrong_length():
    with pytest.raises(SymbolicPlantError, match=r"one expression per state \(3: x, y, theta\), got 2"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th)])


def test_input_entering_non_affinely():
    with pytest.raises(NonAffineInputError, match=r"dynamics\[2\] \(dtheta/dt\) is not affine in the input omega"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th), sp.sin(om)])
    x1, x2, u1, u2 = sp.symbols("x1 x2 u1 u2")
    with pytest.raises(NonAffineInputError, match=r"dynamics\[1\] \(dx2/dt\) is not affine in the input u1 \(it multiplies the input u2\)"):
        pmlrs.SymbolicPlant(states=[x1, x2], inputs=[u1, u2], dynamics=[u1, u1 * u2], outputs=[x1, x2])


def test_input_entering_affinely_after_a_cancellation_is_accepted():
    """(ω + 1)² - ω² is affine although its derivative still shows ω (the numeric test of SPEC §8.2)."""
    plant = unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th), (om + 1) ** 2 - om**2 - 1])
    assert plant.relative_degrees == (2, 2)
    assert plant.input_matrix[2, 1] == 2


def test_extended_input_may_enter_non_affinely():
    plant = unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th), k * om + v**2])
    assert plant.relative_degrees == (2, 2)


def test_output_using_an_input():
    with pytest.raises(OutputInputError, match=r"outputs\[1\] \(omega \+ y\) uses the input omega"):
        unicycle(outputs=[x, y + om])


@pytest.mark.parametrize(
    "coordinate, kind",
    [(v, "an input"), (k, "a parameter"), (sp.Symbol("v_d1"), "an extension state"), (sp.Symbol("q"), None)],
)
def test_pml_coordinate_that_is_not_a_physical_state(coordinate, kind):
    message = rf"pml: {coordinate} is not a physical state" + (rf" \(it is {kind}\)" if kind else "")
    with pytest.raises(CoordinateError, match=message):
        unicycle(pml={coordinate: np.linspace(-1, 1, 5)})


@pytest.mark.parametrize(
    "grid, message",
    [
        (np.array([0.0, 1.0, 1.0, 2.0]), r"pml\[theta\]: vertices must be strictly increasing"),
        (np.array([0.0]), r"pml\[theta\]: needs at least 2 vertices"),
        (np.array([0.0, np.nan]), r"pml\[theta\]: vertex 1 is not finite"),
        (np.zeros((2, 2)), r"pml\[theta\]: expected a 1-D array"),
    ],
)
def test_grid_failing_spec_1(grid, message):
    with pytest.raises(GridError, match=message):
        unicycle(pml={th: grid})


def test_grid_boundary_rules():
    with pytest.raises(GridError, match=r"period 6.* must equal the axis span"):
        pmlrs.Grid(np.linspace(-np.pi, 3.0, 13), boundary=("periodic", 2 * np.pi))
    with pytest.raises(GridError, match="'clamp' is not available"):
        pmlrs.Grid(ANGLES, boundary="clamp")
    with pytest.raises(GridError, match="needs its period"):
        pmlrs.Grid(ANGLES, boundary="periodic")
    with pytest.raises(GridError, match="finite and positive"):
        pmlrs.Grid(ANGLES, boundary=("periodic", -1.0))
    with pytest.raises(SymbolicPlantTypeError, match="period must be a real number"):
        pmlrs.Grid(ANGLES, boundary=("periodic", True))
    with pytest.raises(SymbolicPlantTypeError, match="real numbers"):
        pmlrs.Grid([True, False])
    with pytest.raises(SymbolicPlantTypeError, match="real numbers"):
        pmlrs.Grid(["a", "b"])


def test_relative_degrees_not_summing_to_n():
    """Without the extension the unicycle's outputs have r = (1, 1), n = 3."""
    with pytest.raises(RelativeDegreeError, match=r"r = \(1, 1\).*sum to 2.*n = 3.*extend an input"):
        unicycle(extension={})


def test_output_the_inputs_never_reach():
    z = sp.Symbol("z")
    with pytest.raises(RelativeDegreeError, match=r"output 1 \(z\) has no relative degree <= 3"):
        pmlrs.SymbolicPlant(
            states=[x, y, z], inputs=[v, om], dynamics=[v, om, 0 * x], outputs=[x, z], extension={v: 1},
        )


def test_decoupling_matrix_singular_everywhere():
    x1, x2, u1, u2 = sp.symbols("x1 x2 u1 u2")
    with pytest.raises(DecouplingError, match="singular at all 32 sample points.*not decoupled by this extension"):
        pmlrs.SymbolicPlant(states=[x1, x2], inputs=[u1, u2], dynamics=[u1 + u2, 2 * u1 + 2 * u2], outputs=[x1, x2])


def test_decoupling_matrix_singular_by_a_cancellation_sympy_keeps():
    x1, x2, u1, u2 = sp.symbols("x1 x2 u1 u2")
    one = sp.sin(x1) ** 2 + sp.cos(x1) ** 2  # 1, which SymPy does not simplify by itself
    with pytest.raises(DecouplingError):
        pmlrs.SymbolicPlant(states=[x1, x2], inputs=[u1, u2], dynamics=[u1 + u2, one * (u1 + u2)], outputs=[x1, x2])


def test_expression_sympy_cannot_differentiate():
    f = sp.Function("f")
    with pytest.raises(NonDifferentiableError, match=r"dynamics\[2\] \(dtheta/dt\) uses the undefined function f\(theta\)"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th), f(th) + k * om])
    with pytest.raises(NonDifferentiableError, match="unevaluated Derivative"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th), sp.Derivative(sp.sin(th), th) + k * om])


def test_function_that_the_program_cannot_evaluate():
    with pytest.raises(UnsupportedFunctionError, match=r"dynamics\[0\] \(dx/dt\) uses floor"):
        unicycle(dynamics=[v * sp.floor(th), v * sp.sin(th), k * om])
    with pytest.raises(UnsupportedFunctionError, match=r"dynamics\[0\] \(dx/dt\) uses Piecewise"):
        unicycle(dynamics=[v * sp.Piecewise((1, th > 0), (0, True)), v * sp.sin(th), k * om])
    with pytest.raises(UnsupportedFunctionError, match="complex number"):
        unicycle(dynamics=[v * sp.cos(th) * sp.I, v * sp.sin(th), k * om])


def test_derivative_that_the_program_cannot_evaluate():
    """d|θ|/dθ = sign θ: SymPy differentiates |θ|, the program has no sign."""
    with pytest.raises(UnsupportedFunctionError, match="sign"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th) * sp.Abs(th), k * om], pml={})
    # the same on a PML coordinate, where the sign is a channel of its own (it escaped as a bare Exception)
    with pytest.raises(UnsupportedFunctionError, match=r"output 1 \(y\) uses the function sign"):
        unicycle(dynamics=[v * sp.cos(th), v * sp.Abs(th), k * om])


@pytest.mark.parametrize("huge", [sp.Float("1e400"), sp.Integer(10) ** 400])
def test_a_constant_past_the_float_range_is_named_briefly(huge):
    with pytest.raises(UnsupportedFunctionError, match=r"the non-finite constant 1\.000E\+400") as info:
        unicycle(dynamics=[v * sp.cos(th), v * sp.sin(th) * huge, k * om])
    assert len(str(info.value)) < 300
    with pytest.raises(ParameterError, match="parameter k must be finite, got 1000.*beyond the float range"):
        unicycle(parameters={k: 10**400})


def test_duplicate_symbols():
    with pytest.raises(DuplicateSymbolError, match="the symbol theta is declared twice: as a state and as an input"):
        unicycle(inputs=[v, th])
    with pytest.raises(DuplicateSymbolError, match="x is declared twice"):
        unicycle(states=[x, x, th])
    with pytest.raises(DuplicateSymbolError, match="k is declared twice: as a state and as a parameter"):
        unicycle(states=[x, y, k], dynamics=[v * sp.cos(k), v * sp.sin(k), om], pml={})
    v_d1 = sp.Symbol("v_d1")
    with pytest.raises(DuplicateSymbolError, match="extension of v creates the input v_d1, but v_d1 is already a parameter"):
        unicycle(parameters={k: 1.0, v_d1: 2.0})
    with pytest.raises(DuplicateSymbolError, match="state_names: 'a' is given twice"):
        unicycle(state_names=["a", "b", "c", "a"])


@pytest.mark.parametrize("states", [[x, y, th + 1], [x, y, "theta"], [x, y, sp.Function("g")(x)]])
def test_non_symbol_states(states):
    with pytest.raises(SymbolicPlantTypeError, match=r"states\[2\] must be a SymPy Symbol"):
        unicycle(states=states)


@pytest.mark.parametrize("bad", ["v*cos(theta)", None, sp.Matrix([1, 2]), sp.Eq(x, 1)])
def test_dynamics_that_are_not_expressions(bad):
    with pytest.raises(SymbolicPlantTypeError, match=r"dynamics\[0\] must be a SymPy expression"):
        unicycle(dynamics=[bad, v * sp.sin(th), k * om])


def test_other_argument_errors():
    with pytest.raises(UndeclaredSymbolError, match="extension: x is not an input"):
        unicycle(extension={x: 1})
    with pytest.raises(SymbolicPlantError, match=r"extension\[v\] must be at least 1"):
        unicycle(extension={v: 0})
    with pytest.raises(SymbolicPlantTypeError, match=r"extension\[v\] must be a number of integrators"):
        unicycle(extension={v: 1.5})
    with pytest.raises(SymbolicPlantError, match="as many outputs as inputs"):
        unicycle(outputs=[x])
    with pytest.raises(SymbolicPlantError, match="position_outputs: unknown output 'z'"):
        unicycle(position_outputs=["z"])
    with pytest.raises(SymbolicPlantError, match="is a position output"):
        unicycle(metric_outputs={"yaw": "x"})
    with pytest.raises(SymbolicPlantError, match="physical_inputs given as a sequence"):
        unicycle(physical_inputs=[v])
    with pytest.raises(UndeclaredSymbolError, match="the physical input speed .* uses the symbol w"):
        unicycle(physical_inputs={"speed": sp.Symbol("w")})
    with pytest.raises(SymbolicPlantTypeError, match="name must be a non-empty string"):
        unicycle(name="")
    with pytest.raises(SymbolicPlantTypeError, match="pml must be a mapping"):
        unicycle(pml=[th])


def test_atom_not_finite_on_its_grid():
    with pytest.raises(AtomTableError, match=r"atom a0 = 1/sin\(theta\): its value is not finite at the vertex \(theta = 0.0\)"):
        unicycle(dynamics=[v / sp.sin(th), v * sp.sin(th), k * om], pml={th: pmlrs.Grid(np.linspace(-1, 1, 5))})
    with pytest.raises(AtomTableError, match=r"atom a0 = sqrt\(theta\): its partial along theta is not finite at the vertex \(theta = 0.0\)"):
        unicycle(dynamics=[v * sp.sqrt(th), v * sp.sin(th), k * om], pml={th: pmlrs.Grid(np.linspace(0, 1, 5))})


def test_atom_that_is_not_periodic_on_a_periodic_grid():
    with pytest.raises(AtomTableError, match=r"atom a0 = cos\(theta/2\) cannot be a PML model.*periodic axis 0"):
        unicycle(dynamics=[v * sp.cos(th / 2), v * sp.sin(th), k * om])


def test_unreachable_output_of_a_chain_fails_after_n_minus_p_plus_1_derivatives():
    """A 9-state chain whose second output no input reaches: the search stops at n - p + 1 = 8
    (in a capped, timed child: a search that did not stop would hang)."""
    result = run_capped(
        """
        import time
        import sympy as sp
        zs = sp.symbols("z0:9")
        u1, u2 = sp.symbols("u1 u2")
        dynamics = [zs[i + 1] * sp.cos(zs[i]) for i in range(7)] + [u1, sp.sin(zs[0])]
        def build():
            start = time.perf_counter()
            try:
                pmlrs.SymbolicPlant(states=list(zs), inputs=[u1, u2], dynamics=dynamics, outputs=[zs[0], zs[8]])
            finally:
                assert time.perf_counter() - start < 10, "took 10 s or more"
        report(build)
        """,
        headroom=2 << 30,
    )
    assert result.startswith("RESULT RelativeDegreeError "), result
    assert re.search(r"output 1 \(z8\) has no relative degree <= 8", result), result


def test_exponentially_growing_lie_derivatives_stop_at_the_size_limit():
    """L_f^k of a chain of products grows ~2.4x per step: refused at MAX_EXPRESSION_NODES
    (lowered here from 20000, which this plant reaches in about 25 s, to 500, reached at
    L_f^8 in under 1 s even beside a release build on 2 cores: 20 s is a wide margin, and
    20000 nodes already take longer), in a capped, timed child."""
    result = run_capped(
        """
        import time
        import sympy as sp
        from pmlrs.symbolic import derive
        derive.MAX_EXPRESSION_NODES = 500
        zs = sp.symbols("z0:16")
        u1 = sp.Symbol("u1")
        dynamics = [zs[i + 1] * sp.cos(zs[i]) for i in range(15)] + [u1]
        def build():
            start = time.perf_counter()
            try:
                pmlrs.SymbolicPlant(states=list(zs), inputs=[u1], dynamics=dynamics, outputs=[zs[0]])
            finally:
                assert time.perf_counter() - start < 20, "took 20 s or more"
        report(build)
        """,
        headroom=2 << 30,
    )
    assert result.startswith("RESULT ExpressionTooLargeError "), result
    assert re.search(r"L_f\^\d+ h of output 0 \(z0\) has more than 500 ", result), result


def test_a_cancellation_sympy_keeps_is_zero_by_the_numeric_test():
    """sin² + cos² - 1 is ~1e-16 in floating point: zero to 1e-12 of its rounding magnitude,
    so the input does not reach x1 directly and r = 2 (SPEC §8.2 item 2)."""
    x1, x2, u = sp.symbols("x1 x2 u")
    zero = sp.sin(x1) ** 2 + sp.cos(x1) ** 2 - 1
    assert zero != 0
    plant = pmlrs.SymbolicPlant([x1, x2], [u], [x2 + zero * u, u], [x1])
    assert plant.relative_degrees == (2,)


def test_a_small_term_is_not_zero():
    """The numeric test is relative to the expression's own magnitude: 1e-14 u is not 0."""
    x1, x2, u = sp.symbols("x1 x2 u")
    with pytest.raises(RelativeDegreeError, match=r"r = \(1\) .* sum to 1"):
        pmlrs.SymbolicPlant([x1, x2], [u], [x2 + sp.Float(1e-14) * u, u], [x1])


def test_atom_table_larger_than_the_core_accepts(monkeypatch):
    from pmlrs import _core

    monkeypatch.setattr(_core, "MAX_TABLE_ENTRIES", 20)
    with pytest.raises(AtomTableError, match=r"atom a0 = cos\(theta\): its table of 13 vertices and 2 channels exceeds the core's 20"):
        unicycle()


def test_messages_name_the_place_in_the_users_terms():
    """A reference's unsupported function was shown with an internal symbol (sign(__cse0)) and no
    output; a division by zero was called the complex number zoo; a limit on an input that cannot
    be limited read "cannot be limited of the <plant>"."""
    t = sp.Symbol("t", real=True)
    with pytest.raises(UnsupportedFunctionError,
                       match=r"^the reference's derivative 1 of output 1 uses the function sign, .*\(sign\(t - 1\)\)$"):
        pmlrs.references.Symbolic(t, [sp.sin(t), sp.Abs(t - 1)])
    x, v, u = sp.symbols("x v u")
    with pytest.raises(ValueError, match=r"^dynamics\[1\] \(dv/dt\) divides by zero"):
        pmlrs.SymbolicPlant([x, v], [u], [v, u / (x - x)], [x])
    plant = pmlrs.SymbolicPlant([x, v], [u], [v, u], [x], physical_inputs={"P": u**2}, name="dd")
    sc = pmlrs.Scenario(plant, pmlrs.references.Symbolic(t, [sp.sin(t)]), [0.0, 1.0], 0.01, 0.1)
    with pytest.raises(pmlrs.ControlError, match=r"^limits: 'P' is not affine in one input or compensator state, so "
                                                 r"it cannot be limited; the physical inputs of the dd are \[\"P\"\]$"):
        pmlrs.simulate(sc, "exact", limits={"P": (-1.0, 1.0)})


def test_a_piecewise_reference_names_piecewise_not_its_condition():
    t = sp.Symbol("t", real=True)
    with pytest.raises(UnsupportedFunctionError, match=r"uses the function Piecewise, which pmlrs cannot compile"):
        pmlrs.references.Symbolic(t, [sp.Piecewise((t, t < 1), (2 - t, True)), t])
    with pytest.raises(UnsupportedFunctionError, match=r"uses the function Piecewise"):
        pmlrs.references.Symbolic(t, [sp.sin(t) + sp.Piecewise((t, t < 1), (2 - t, True)), t])
