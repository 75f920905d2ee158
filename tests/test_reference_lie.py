"""The reference Lie terms and tracking law (SPEC §3–§5) against independent truths.

The exact Lie terms are compared with Lie derivatives that SymPy derives from
the state equations (``f`` and ``g`` taken from the right-hand side, never
from SPEC's closed forms); the PML variants with the exact one as the grid is
refined and at the vertices; the closed loop with the designed linear error
dynamics.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from pmlrs.gains import default_gains
from pmlrs.numpy_reference import (
    SCENARIOS,
    Controller,
    QuadrotorParams,
    QuadrotorPrimitiveSource,
    SingularControlError,
    TricycleParams,
    TricyclePrimitiveSource,
    lie_terms,
    quadrotor_default_grids,
    quadrotor_functions,
    quadrotor_lie_terms,
    quadrotor_rhs,
    simulate,
    tracking_control,
    tricycle_default_grids,
    tricycle_functions,
    tricycle_lie_terms,
    tricycle_rhs,
)

RNG_SEED = 7


# ---------------------------------------------------------------------------
# symbolic plants: the state equations of SPEC §3 and §4, written in SymPy
# ---------------------------------------------------------------------------
def symbolic_tricycle(params: TricycleParams):
    X = sp.symbols("x y theta w u nu", real=True)
    mu = sp.symbols("mu1 mu2", real=True)
    x, y, th, w, u, nu = X
    L, M = sp.Float(params.L, 30), sp.Float(params.M, 30)
    rhs = sp.Matrix([u * sp.cos(th), u * sp.sin(th), u * sp.tan(M * sp.tanh(w)) / L, mu[1], nu, mu[0]])
    return X, mu, rhs, [x, y], (3, 3)


def symbolic_quadrotor(params: QuadrotorParams):
    X = sp.symbols("x y z psi theta phi v1 v2 v3 p q r zeta xi", real=True)
    mu = sp.symbols("mu1 mu2 mu3 mu4", real=True)
    x, y, z, psi, th, ph, v1, v2, v3, p, q, r, zeta, xi = X
    m, Ix, Iy, Iz, d, g = (sp.Float(getattr(params, k), 30) for k in ("m", "Ix", "Iy", "Iz", "d", "g"))
    W = sp.Matrix(
        [
            [0, sp.sin(ph) / sp.cos(th), sp.cos(ph) / sp.cos(th)],
            [0, sp.cos(ph), -sp.sin(ph)],
            [1, sp.sin(ph) * sp.tan(th), sp.cos(ph) * sp.tan(th)],
        ]
    )
    G = sp.Matrix(
        [
            -(sp.cos(ph) * sp.cos(psi) * sp.sin(th) + sp.sin(ph) * sp.sin(psi)) / m,
            -(sp.cos(ph) * sp.sin(th) * sp.sin(psi) - sp.sin(ph) * sp.cos(psi)) / m,
            -(sp.cos(th) * sp.cos(ph)) / m,
        ]
    )
    alpha_dot = W * sp.Matrix([p, q, r])
    rhs = sp.Matrix(
        [
            v1, v2, v3,
            *alpha_dot,
            zeta * G[0], zeta * G[1], g + zeta * G[2],
            (Iy - Iz) / Ix * q * r + d / Ix * mu[1],
            (Iz - Ix) / Iy * r * p + d / Iy * mu[2],
            (Ix - Iy) / Iz * p * q + mu[3] / Iz,
            xi, mu[0],
        ]
    )
    return X, mu, rhs, [x, y, z, psi], (4, 4, 4, 2)


def symbolic_lie_terms(X, mu, rhs, outputs, degrees):
    """``L_f^k h_i`` (k <= r_i) and ``L_g L_f^(r_i - 1) h_i``, lambdified."""
    zero = {m_: 0 for m_ in mu}
    f = rhs.subs(zero)
    g = [rhs.diff(m_) for m_ in mu]
    assert all(gj.free_symbols.isdisjoint(mu) for gj in g)  # affine in μ
    state = sp.Matrix(X)
    derivs, b, A = [], [], []
    for h, r in zip(outputs, degrees):
        chain = [h]
        for _ in range(r):
            grad = sp.Matrix([chain[-1]]).jacobian(state)
            chain.append((grad * f)[0])
        grad = sp.Matrix([chain[r - 1]]).jacobian(state)
        derivs.append(chain[:r])
        b.append(chain[r])
        A.append([(grad * gj)[0] for gj in g])
    lam = lambda expr: sp.lambdify([X], expr, modules="numpy", cse=True)  # noqa: E731
    return {
        "derivatives": [lam(sp.Matrix(dk)) for dk in derivs],
        "b": lam(sp.Matrix(b)),
        "A": lam(sp.Matrix(A)),
        "rhs": sp.lambdify([X, mu], rhs, modules="numpy", cse=True),
        "A_expr": sp.Matrix(A),
    }


@pytest.fixture(scope="module")
def sym_tricycle():
    return symbolic_lie_terms(*symbolic_tricycle(TricycleParams()))


@pytest.fixture(scope="module")
def sym_quadrotor():
    return symbolic_lie_terms(*symbolic_quadrotor(QuadrotorParams()))


def random_tricycle_states(rng, n):
    X = rng.normal(size=(n, 6)) * np.array([5, 5, 3, 1.2, 2, 1])
    return X


def random_quadrotor_states(rng, n):
    X = rng.normal(size=(n, 14))
    X[:, 3] = rng.uniform(-4, 4, n)  # yaw winds
    X[:, 4:6] = rng.uniform(-1.2, 1.2, (n, 2))  # |θ|, |φ| < π/2
    X[:, 12] = rng.uniform(2, 12, n)  # thrust
    return X


def compare_terms(terms, sym, X, rtol=1e-10):
    for i, dk in enumerate(sym["derivatives"]):
        expected = np.asarray(dk(X), dtype=float).ravel()
        np.testing.assert_allclose(terms.derivatives[i], expected, rtol=rtol, atol=rtol)
    b = np.asarray(sym["b"](X), dtype=float).ravel()
    A = np.asarray(sym["A"](X), dtype=float)
    scale_b = max(1.0, np.abs(b).max())
    scale_A = max(1.0, np.abs(A).max())
    np.testing.assert_allclose(terms.b, b, rtol=rtol, atol=rtol * scale_b)
    np.testing.assert_allclose(terms.A, A, rtol=rtol, atol=rtol * scale_A)


# ---------------------------------------------------------------------------
# the symbolic model is the reference's plant
# ---------------------------------------------------------------------------
def test_symbolic_state_equations_are_the_reference_rhs(sym_tricycle, sym_quadrotor):
    rng = np.random.default_rng(RNG_SEED)
    for X in random_tricycle_states(rng, 20):
        mu = rng.normal(size=2)
        expected = np.asarray(sym_tricycle["rhs"](X, mu), dtype=float).ravel()
        np.testing.assert_allclose(tricycle_rhs(X, mu), expected, rtol=1e-13, atol=1e-13)
    for X in random_quadrotor_states(rng, 20):
        mu = rng.normal(size=4)
        expected = np.asarray(sym_quadrotor["rhs"](X, mu), dtype=float).ravel()
        np.testing.assert_allclose(quadrotor_rhs(X, mu), expected, rtol=1e-13, atol=1e-13)
    # vectorised over leading axes
    Xs = random_quadrotor_states(rng, 5)
    mus = rng.normal(size=(5, 4))
    np.testing.assert_allclose(
        quadrotor_rhs(Xs, mus), np.stack([quadrotor_rhs(a, b) for a, b in zip(Xs, mus)])
    )


# ---------------------------------------------------------------------------
# exact Lie terms vs SymPy
# ---------------------------------------------------------------------------
def test_exact_tricycle_lie_terms_match_sympy(sym_tricycle):
    rng = np.random.default_rng(RNG_SEED + 1)
    controller = Controller("tricycle", "exact")
    for X in random_tricycle_states(rng, 40):
        compare_terms(controller.lie_terms(X), sym_tricycle, X)


def test_exact_quadrotor_lie_terms_match_sympy(sym_quadrotor):
    rng = np.random.default_rng(RNG_SEED + 2)
    controller = Controller("quadrotor", "exact")
    for X in random_quadrotor_states(rng, 40):
        compare_terms(controller.lie_terms(X), sym_quadrotor, X)


def test_exact_lie_terms_with_other_parameters():
    tri = TricycleParams(L=2.3, M=1.1)
    quad = QuadrotorParams(m=1.3, Ix=0.8, Iy=1.1, Iz=1.9, d=0.25, g=9.7)
    sym_t = symbolic_lie_terms(*symbolic_tricycle(tri))
    sym_q = symbolic_lie_terms(*symbolic_quadrotor(quad))
    rng = np.random.default_rng(RNG_SEED + 3)
    for X in random_tricycle_states(rng, 10):
        compare_terms(lie_terms(tri, "exact", X), sym_t, X)
    controller = Controller(quad, "exact")
    for X in random_quadrotor_states(rng, 10):
        compare_terms(controller.lie_terms(X), sym_q, X)


def test_exact_quadrotor_fourth_column_is_zero_and_det_matches_spec(sym_quadrotor):
    # symbolically: yaw torque does not enter the position channels
    column = sym_quadrotor["A_expr"][:3, 3]
    assert all(sp.simplify(entry) == 0 for entry in column)
    P = QuadrotorParams()
    rng = np.random.default_rng(RNG_SEED + 4)
    controller = Controller("quadrotor", "exact")
    for X in random_quadrotor_states(rng, 30):
        A = controller.lie_terms(X).A
        np.testing.assert_allclose(A[:3, 3], 0.0, atol=1e-13)
        theta, phi, zeta = X[4], X[5], X[12]
        det = -(P.d**2) * zeta**2 * np.cos(phi) / (P.Ix * P.Iy * P.Iz * P.m**3 * np.cos(theta))
        assert np.linalg.det(A) == pytest.approx(det, rel=1e-10)


def test_tricycle_det_matches_spec():
    rng = np.random.default_rng(RNG_SEED + 5)
    controller = Controller("tricycle", "exact")
    P = TricycleParams()
    for X in random_tricycle_states(rng, 30):
        w, u = X[3], X[4]
        K1 = P.M / np.cosh(w) ** 2 / np.cos(P.M * np.tanh(w)) ** 2 / P.L
        assert np.linalg.det(controller.lie_terms(X).A) == pytest.approx(u**2 * K1, rel=1e-12)


# ---------------------------------------------------------------------------
# the analytic partials of the primitives vs SymPy
# ---------------------------------------------------------------------------
def test_exact_primitive_partials_match_sympy():
    psi, th, ph, w = sp.symbols("psi theta phi w", real=True)
    P, T = QuadrotorParams(), TricycleParams()
    m = sp.Float(P.m, 30)
    exprs = {
        "G1": -(sp.cos(ph) * sp.cos(psi) * sp.sin(th) + sp.sin(ph) * sp.sin(psi)) / m,
        "G2": -(sp.cos(ph) * sp.sin(th) * sp.sin(psi) - sp.sin(ph) * sp.cos(psi)) / m,
        "G3": -(sp.cos(th) * sp.cos(ph)) / m,
        "a": sp.sin(ph) / sp.cos(th),
        "b": sp.cos(ph) / sp.cos(th),
        "e": sp.sin(ph) * sp.tan(th),
        "f": sp.cos(ph) * sp.tan(th),
        "c": sp.cos(ph),
        "s": sp.sin(ph),
    }
    symbols = {"psi": psi, "theta": th, "phi": ph, "w": w}
    tri_exprs = {
        "cos": sp.cos(th),
        "sin": sp.sin(th),
        "K": sp.tan(sp.Float(T.M, 30) * sp.tanh(w)) / sp.Float(T.L, 30),
    }
    rng = np.random.default_rng(RNG_SEED + 6)
    coords = {
        "psi": rng.uniform(-4, 4, 25),
        "theta": rng.uniform(-1.3, 1.3, 25),
        "phi": rng.uniform(-1.3, 1.3, 25),
        "w": rng.uniform(-3, 3, 25),
    }
    for functions, table in ((quadrotor_functions(P), exprs), (tricycle_functions(T), tri_exprs)):
        assert set(functions) == set(table)
        for name, fn in functions.items():
            expr = table[name]
            args = [symbols[a] for a in fn.axes]
            assert expr.free_symbols <= set(args)

            def numeric(e):
                return np.broadcast_to(
                    np.asarray(sp.lambdify(args, e, "numpy")(*[coords[a] for a in fn.axes]), float), (25,)
                )

            np.testing.assert_allclose(fn.value(coords), numeric(expr), rtol=1e-13, atol=1e-13)
            for axis, d in fn.first.items():
                np.testing.assert_allclose(
                    d(coords), numeric(expr.diff(symbols[axis])), rtol=1e-12, atol=1e-12
                )
            for (aj, ak), d in fn.second.items():
                np.testing.assert_allclose(
                    d(coords), numeric(expr.diff(symbols[aj], symbols[ak])), rtol=1e-12, atol=1e-12
                )
    # every first and second partial of G is declared
    for name in ("G1", "G2"):
        fn = quadrotor_functions(P)[name]
        assert len(fn.first) == 3 and len(fn.second) == 6


# ---------------------------------------------------------------------------
# the PML variants
# ---------------------------------------------------------------------------
def test_pml_primitives_equal_exact_at_vertices():
    tg = tricycle_default_grids()
    theta, w = np.meshgrid(tg["theta"], tg["w"], indexing="ij")
    exact = TricyclePrimitiveSource("exact")(theta, w)
    pml = TricyclePrimitiveSource("pml")(theta, w)
    for name in ("C", "C1", "C2", "S", "S1", "S2", "K", "K1"):
        np.testing.assert_allclose(getattr(pml, name), getattr(exact, name), rtol=0, atol=1e-14)
    qg = quadrotor_default_grids()
    psi, th, ph = np.meshgrid(qg["psi"], qg["theta"], qg["phi"], indexing="ij")
    exact = QuadrotorPrimitiveSource("exact")(psi, th, ph)
    pml = QuadrotorPrimitiveSource("pml")(psi, th, ph)
    cellwise = QuadrotorPrimitiveSource("pml-cellwise")(psi, th, ph)
    for name in ("G", "J", "H", "W", "W_theta", "W_phi"):
        scale = max(1.0, np.abs(getattr(exact, name)).max())
        np.testing.assert_allclose(
            getattr(pml, name), getattr(exact, name), rtol=0, atol=1e-14 * scale
        )
    # the cell-wise variant shares the function values at the vertices
    np.testing.assert_allclose(cellwise.G, exact.G, atol=1e-14)
    np.testing.assert_allclose(cellwise.W, exact.W, atol=1e-13)


def test_pml_lie_terms_equal_exact_at_vertex_states():
    rng = np.random.default_rng(RNG_SEED + 7)
    qg = quadrotor_default_grids()
    exact, pml = Controller("quadrotor", "exact"), Controller("quadrotor", "pml")
    for X in random_quadrotor_states(rng, 10):
        X[3] = rng.choice(qg["psi"]) + 2 * np.pi * rng.integers(-2, 3)  # wrapped onto a vertex
        X[4], X[5] = rng.choice(qg["theta"]), rng.choice(qg["phi"])
        a, b = exact.lie_terms(X), pml.lie_terms(X)
        np.testing.assert_allclose(b.A, a.A, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(b.b, a.b, rtol=1e-11, atol=1e-11)
    tg = tricycle_default_grids()
    exact, pml = Controller("tricycle", "exact"), Controller("tricycle", "pml")
    for X in random_tricycle_states(rng, 10):
        X[2], X[3] = rng.choice(tg["theta"]), rng.choice(tg["w"])
        a, b = exact.lie_terms(X), pml.lie_terms(X)
        np.testing.assert_allclose(b.A, a.A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b.b, a.b, rtol=1e-12, atol=1e-12)


def refined_tricycle_grids(n):
    return {"theta": np.linspace(-np.pi, np.pi, n), "w": np.linspace(-3.0, 3.0, n)}


def refined_quadrotor_grids(n):
    tilt = np.linspace(-5 * np.pi / 12, 5 * np.pi / 12, n)
    return {"psi": np.linspace(-np.pi, np.pi, n), "theta": tilt, "phi": tilt}


def lie_error(a, b, parts):
    errs = []
    if "derivatives" in parts:
        errs += [np.abs(x - y).max() for x, y in zip(a.derivatives, b.derivatives)]
    if "A" in parts:
        errs.append(np.abs(a.A - b.A).max())
    if "b" in parts:
        errs.append(np.abs(a.b - b.b).max())
    return max(errs)


LEVELS = {"tricycle": (13, 25, 49, 97, 193), "quadrotor": (13, 25, 49)}


@pytest.mark.parametrize("plant", ["tricycle", "quadrotor"])
def test_pml_lie_terms_converge_to_exact(plant):
    """Every η^(k) and A (and b for ``pml``) approach the exact ones as h → 0.

    ``pml`` samples the analytic derivatives, so it is second order;
    ``pml-cellwise`` uses cell slopes, first order (its b is treated below).
    """
    rng = np.random.default_rng(RNG_SEED + 8)
    # enough states that the maximum is the sup-norm error (a cell-wise slope's
    # error depends on where in its cell a point lies)
    n_states = 300 if plant == "tricycle" else 40
    if plant == "tricycle":
        states = random_tricycle_states(rng, n_states)
        states[:, 3] = rng.uniform(-2.5, 2.5, n_states)
        refine = refined_tricycle_grids
    else:
        states = random_quadrotor_states(rng, n_states)
        refine = refined_quadrotor_grids
    exact = Controller(plant, "exact")
    reference = [exact.lie_terms(X) for X in states]
    parts = {"pml": ("derivatives", "A", "b"), "pml-cellwise": ("derivatives", "A")}
    errors = {"pml": [], "pml-cellwise": []}
    for n in LEVELS[plant]:
        for variant in errors:
            ctrl = Controller(plant, variant, grids=refine(n))
            errors[variant].append(
                max(lie_error(ctrl.lie_terms(X), ref, parts[variant]) for X, ref in zip(states, reference))
            )
    for variant, errs in errors.items():
        assert all(b < a for a, b in zip(errs, errs[1:])), (variant, errs)
    halvings = len(LEVELS[plant]) - 1
    assert errors["pml"][-1] < errors["pml"][0] / (0.5 * 4**halvings), errors
    assert errors["pml-cellwise"][-1] < errors["pml-cellwise"][0] / (0.6 * 2**halvings), errors


@pytest.mark.parametrize("plant", ["tricycle", "quadrotor"])
def test_cellwise_drift_converges_to_exact_without_pure_second_derivatives(plant):
    """SPEC §3/§4: cell-wise second derivatives along one axis are 0, so the
    cell-wise b converges to the exact b with C2 = S2 = 0 (tricycle) or with the
    diagonal of every H_i set to 0 (quadrotor), not to the exact b."""
    rng = np.random.default_rng(RNG_SEED + 9)
    if plant == "tricycle":
        states = random_tricycle_states(rng, 300)
        states[:, 3] = rng.uniform(-2.5, 2.5, 300)
        source = TricyclePrimitiveSource("exact")

        def truncated(X):
            p = source(X[2], X[3])
            return tricycle_lie_terms(X, type(p)(**{**p.__dict__, "C2": 0.0, "S2": 0.0}))

        refine = refined_tricycle_grids
    else:
        states = random_quadrotor_states(rng, 40)
        source = QuadrotorPrimitiveSource("exact")

        def truncated(X):
            p = source(X[3], X[4], X[5])
            H = p.H.copy()
            for k in range(3):
                H[:, k, k] = 0.0
            return quadrotor_lie_terms(X, type(p)(**{**p.__dict__, "H": H}))

        refine = refined_quadrotor_grids
    exact = Controller(plant, "exact")
    targets = [truncated(X) for X in states]
    gaps = [np.abs(exact.lie_terms(X).b - t.b).max() for X, t in zip(states, targets)]
    assert max(gaps) > 1e-2  # the pure second derivatives do matter
    errs = []
    levels = LEVELS[plant][::2] if plant == "tricycle" else LEVELS[plant]
    for n in levels:
        ctrl = Controller(plant, "pml-cellwise", grids=refine(n))
        errs.append(max(np.abs(ctrl.lie_terms(X).b - t.b).max() for X, t in zip(states, targets)))
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0] / (0.6 * (levels[-1] // levels[0])), errs


def test_variants_differ_only_in_primitives():
    """The Lie terms of a PML controller are the generic formulas on its primitives."""
    rng = np.random.default_rng(RNG_SEED + 10)
    X = random_quadrotor_states(rng, 1)[0]
    for variant in ("pml", "pml-cellwise"):
        ctrl = Controller("quadrotor", variant)
        prims = QuadrotorPrimitiveSource(variant)(X[3], X[4], X[5])
        direct = quadrotor_lie_terms(X, prims, QuadrotorParams())
        np.testing.assert_array_equal(ctrl.lie_terms(X).A, direct.A)
        np.testing.assert_array_equal(ctrl.lie_terms(X).b, direct.b)


def test_pml_fourth_column_is_computed_not_zeroed():
    """SPEC §4 (choice): the PML variants compute A_p's 4th column from their
    primitives. It is not zero, it is small where the default grid is fine
    (|θ|, |φ| <= δ), and it vanishes as the grid is refined."""
    rng = np.random.default_rng(RNG_SEED + 12)
    delta = np.pi / 200
    fine = random_quadrotor_states(rng, 10)
    fine[:, 4:6] = rng.uniform(-delta, delta, (10, 2))
    wide = random_quadrotor_states(rng, 10)
    for variant, small in (("pml", 1e-5), ("pml-cellwise", 5e-2)):
        ctrl = Controller("quadrotor", variant)
        column = np.array([ctrl.lie_terms(X).A[:3, 3] for X in fine])
        assert 0 < np.abs(column).max() < small
        coarse = max(np.abs(ctrl.lie_terms(X).A[:3, 3]).max() for X in wide)
        refined = Controller("quadrotor", variant, grids=refined_quadrotor_grids(49))
        assert max(np.abs(refined.lie_terms(X).A[:3, 3]).max() for X in wide) < coarse / 10


# ---------------------------------------------------------------------------
# the tracking law
# ---------------------------------------------------------------------------
def companion(F):
    r = len(F)
    A = np.eye(r, k=1)
    A[-1, :] = -np.asarray(F)
    return A


@pytest.mark.parametrize("name", ["tricycle-ellipse", "quadrotor-spiral-descent"])
def test_exact_closed_loop_follows_designed_error_dynamics(name):
    sc = SCENARIOS[name]
    t_end, dt = 1.5, 0.005
    res = simulate(sc.params, "exact", sc.reference, sc.initial_state, dt, t_end)
    assert res.status == "ok"
    ctrl = Controller(sc.params, "exact")
    gains = default_gains(ctrl.relative_degrees)

    def error_vectors(k):
        terms = ctrl.lie_terms(res.state[k])
        ref = sc.reference.derivatives(res.t[k], None)
        return [d - np.asarray(r)[: len(d)] for d, r in zip(terms.derivatives, ref)]

    z0 = error_vectors(0)
    assert max(np.abs(z).max() for z in z0) > 0.1  # a real transient
    for k in range(0, len(res.t), 30):
        z = error_vectors(k)
        for i, F in enumerate(gains):
            expected = scipy.linalg.expm(companion(F) * res.t[k]) @ z0[i]
            np.testing.assert_allclose(z[i], expected, rtol=0, atol=1e-7)
            assert res.error[k, i] == pytest.approx(expected[0], abs=1e-7)


def test_tracking_law_formula():
    """v_i = η_r,i^(r_i) − Σ_k F_i,k e_i^(k), μ = A⁻¹ (v − b), written out by hand."""
    rng = np.random.default_rng(RNG_SEED + 11)
    X = random_tricycle_states(rng, 1)[0]
    terms = lie_terms("tricycle", "pml", X)
    ref = [rng.normal(size=4), rng.normal(size=4)]
    F = [rng.uniform(1, 3, 3), rng.uniform(1, 3, 3)]
    mu = tracking_control(terms, ref, F)
    v = np.array(
        [ref[i][3] - sum(F[i][k] * (terms.derivatives[i][k] - ref[i][k]) for k in range(3)) for i in range(2)]
    )
    np.testing.assert_allclose(terms.A @ mu + terms.b, v, rtol=1e-12, atol=1e-12)


def test_singular_decoupling_matrix_raises():
    X = np.array([1.0, 2.0, 0.3, 0.1, 0.0, 0.5])  # u = 0
    ctrl = Controller("tricycle", "pml")
    ref = SCENARIOS["tricycle-ellipse"].reference
    with pytest.raises(SingularControlError) as info:
        ctrl.control(1.25, X, ref)
    err = info.value
    assert err.t == 1.25 and err.det == 0.0 and np.array_equal(err.state, X)
    assert str(err).startswith("singular decoupling matrix at t=1.25: det A = 0.0, state = [1.0, 2.0")
    assert isinstance(err, np.linalg.LinAlgError)
    # |det A| just below the tolerance is singular, just above is not
    for u, singular in ((3e-5, True), (4e-5, False)):
        X[4] = u  # det = u² K1(w) with K1(0.1) ≈ 1.7
        if singular:
            with pytest.raises(SingularControlError):
                Controller("tricycle", "exact").control(0.0, X, ref)
        else:
            Controller("tricycle", "exact").control(0.0, X, ref)
    # zero thrust makes the quadrotor singular
    Xq = np.zeros(14)
    with pytest.raises(SingularControlError, match="det A = "):
        Controller("quadrotor", "exact").control(0.0, Xq, SCENARIOS["quadrotor-chaotic"].reference,
                                                 SCENARIOS["quadrotor-chaotic"].reference.initial_state)


def test_non_finite_terms_are_singular():
    ctrl = Controller("tricycle", "exact")
    ref = SCENARIOS["tricycle-ellipse"].reference
    X = np.array([0.0, 0.0, np.nan, 0.0, 1.0, 0.0])
    with pytest.raises(SingularControlError, match="det A = nan"):
        ctrl.control(0.0, X, ref)
    terms = ctrl.lie_terms(np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]))
    with pytest.raises(SingularControlError):  # a non-finite reference gives a non-finite μ
        tracking_control(terms, [np.array([0, 0, 0, np.inf]), np.zeros(4)], default_gains((3, 3)))


def test_controller_rejects_bad_arguments():
    with pytest.raises(ValueError, match="variant"):
        Controller("tricycle", "linear")
    with pytest.raises(ValueError, match="plant"):
        Controller("car", "exact")
    with pytest.raises(TypeError, match="QuadrotorParams"):
        Controller("quadrotor", "exact", params=TricycleParams())
    with pytest.raises(ValueError, match=r"gains\[1\].*\(3,\)"):
        Controller("tricycle", "exact", gains=[np.ones(3), np.ones(2)])
    with pytest.raises(ValueError, match="one array per output"):
        Controller("quadrotor", "exact", gains=[np.ones(4)] * 3)
    with pytest.raises(ValueError, match="finite"):
        Controller("tricycle", "exact", gains=[np.ones(3), [1.0, np.nan, 1.0]])
    with pytest.raises(ValueError, match="unknown coordinate 'phi'"):
        Controller("tricycle", "pml", grids={"phi": np.linspace(0, 1, 3)})
    with pytest.raises(ValueError, match="span"):
        Controller("tricycle", "pml", grids={"theta": np.linspace(0, 1, 3)})
    with pytest.raises(ValueError, match=r"shape \(14,\)"):
        Controller("quadrotor", "exact").lie_terms(np.zeros(6))


def test_plant_parameters_are_validated_and_frozen():
    with pytest.raises(ValueError, match="M must be below pi/2"):
        TricycleParams(M=2.0)
    with pytest.raises(ValueError, match="L must be finite and positive"):
        TricycleParams(L=0.0)
    with pytest.raises(ValueError, match="m must be finite and positive"):
        QuadrotorParams(m=-0.7)
    with pytest.raises(TypeError, match="Iz must be a real number"):
        QuadrotorParams(Iz="1.242")
    with pytest.raises(AttributeError):
        TricycleParams().L = 2.0  # frozen
    with pytest.raises(ValueError, match=r"state must have shape \(\.\.\., 6\)"):
        tricycle_rhs(np.zeros(5), np.zeros(2))
    with pytest.raises(ValueError, match=r"mu must have shape \(\.\.\., 4\)"):
        quadrotor_rhs(np.zeros(14), np.zeros(2))
