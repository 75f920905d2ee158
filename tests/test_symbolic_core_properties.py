"""Random symbolic plants in the Rust core (hypothesis, SPEC §8.4): whatever the
generator of ``test_symbolic_properties`` produces either fails to derive with a
SymbolicPlantError, or compiles in the core with Lie terms equal to the NumPy
reference evaluation (``pmlrs.symbolic.evaluate``) in every variant, and a short
closed-loop run ends with a status, never a crash."""

from __future__ import annotations

import numpy as np
import sympy as sp
from hypothesis import HealthCheck, given, settings
from test_symbolic_properties import plants

import pmlrs
from pmlrs.symbolic import SymbolicPlantError, SymbolicPlantTypeError
from pmlrs.symbolic.evaluate import lie_terms

VARIANTS = ("exact", "pml", "pml-cellwise")


def close(mine, theirs, what):
    mine, theirs = np.asarray(mine, float), np.asarray(theirs, float)
    finite = np.isfinite(theirs)
    assert np.array_equal(finite, np.isfinite(mine)), what
    assert np.all(np.abs(mine - theirs)[finite] <= 1e-9 * (1 + np.abs(theirs[finite]))), (what, mine, theirs)


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(plants())
def test_random_plants_match_the_reference_in_the_core(definition):
    try:
        plant = pmlrs.SymbolicPlant(**definition)
    except (SymbolicPlantError, SymbolicPlantTypeError):
        return
    rng = np.random.default_rng(0)
    for variant in VARIANTS:
        ctrl = pmlrs.Controller(plant, variant)
        for x in rng.uniform(-1.5, 1.5, size=(4, plant.n_states)):
            mine, theirs = ctrl.lie_terms(x), lie_terms(plant, variant, x)
            for j, (a, b) in enumerate(zip(mine.derivatives, theirs.derivatives)):
                close(a, b, f"{variant} derivatives[{j}]")
            close(mine.b, theirs.b, f"{variant} b")
            close(mine.A, theirs.A, f"{variant} A")
        t = sp.Symbol("t")
        # as many derivatives as each output's relative degree (a dynamic extension can pass 4)
        ref = pmlrs.references.Symbolic(t, [sp.sin(t / 3) / 2] * plant.n_outputs, orders=list(plant.relative_degrees))
        res = pmlrs.simulate(pmlrs.Scenario(plant, ref, np.zeros(plant.n_states) + 0.1, 0.05, 1.0), ctrl)
        assert res.status in ("ok", "singular", "diverged")
