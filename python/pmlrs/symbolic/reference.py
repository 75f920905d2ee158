"""References from SymPy expressions of time (SPEC §8.5).

:func:`symbolic_reference` differentiates one expression per output up to its
order, compiles the derivatives into one tape of t and hands the
``pmlrs-reference`` program to the Rust core, which validates and evaluates it
at every RK4 stage with no Python in the loop.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp

from .errors import SymbolicPlantError, SymbolicPlantTypeError, UnsupportedFunctionError
from .tape import UnsupportedExpression, compile_tape

#: Derivatives supplied per output when ``orders`` is not given: enough for
#: relative degrees up to 4 (both built-in plants).
DEFAULT_ORDER = 4


def _orders(orders: int | Sequence[int] | None, count: int) -> list[int]:
    if orders is None:
        return [DEFAULT_ORDER] * count
    if isinstance(orders, np.ndarray):  # a NumPy array is its number or its list (API.md)
        orders = orders.item() if orders.ndim == 0 else orders.tolist()
    if isinstance(orders, numbers.Integral) and not isinstance(orders, bool):
        orders = [int(orders)] * count
    if isinstance(orders, (str, bytes)) or not isinstance(orders, Sequence):
        raise SymbolicPlantTypeError(f"orders must be an int or one int per output, got {orders!r}")
    if len(orders) != count:
        raise SymbolicPlantError(f"orders must give one order per output ({count}), got {len(orders)}")
    for j, o in enumerate(orders):
        if isinstance(o, bool) or not isinstance(o, numbers.Integral) or o < 0:
            raise SymbolicPlantError(f"orders[{j}] must be an integer >= 0, got {o!r}")
    return [int(o) for o in orders]


def symbolic_reference(t: Any, exprs: Sequence[Any], orders: int | Sequence[int] | None = None,
                       name: str = "symbolic", duration: float | None = None) -> Any:
    """The reference ``η_r,j(t) = exprs[j]`` with derivatives up to ``orders[j]``.

    Raises
    ------
    SymbolicPlantTypeError
        ``t`` is not a SymPy symbol, or ``exprs`` is not a sequence.
    SymbolicPlantError
        An expression with another free symbol (named), bad ``orders``, or a
        function the program cannot evaluate.
    """
    from pmlrs import _core

    if not isinstance(t, sp.Symbol):
        raise SymbolicPlantTypeError(f"t must be a SymPy symbol, got {t!r}")
    if isinstance(exprs, np.ndarray) and exprs.ndim == 1:  # e.g. an object array of expressions
        exprs = exprs.tolist()
    if isinstance(exprs, (str, bytes)) or not isinstance(exprs, Sequence) or not exprs:
        raise SymbolicPlantTypeError(f"exprs must be a non-empty sequence of SymPy expressions, got {exprs!r}")
    if not isinstance(name, str):
        raise SymbolicPlantTypeError(f"name must be a str, got {name!r}")
    try:
        parsed = [sp.sympify(e) for e in exprs]
    except (sp.SympifyError, TypeError) as e:
        raise SymbolicPlantTypeError(f"exprs must be SymPy expressions: {e}") from None
    for j, e in enumerate(parsed):
        twins = [s for s in e.free_symbols if s != t and s.name == t.name]
        if twins:  # Symbol("t") beside Symbol("t", real=True): two symbols to SymPy
            raise SymbolicPlantError(
                f"exprs[{j}] = {e} uses another symbol named {t} (assumptions {twins[0].assumptions0}) than the "
                f"time symbol {t} (assumptions {t.assumptions0}); build the expressions from the time symbol itself"
            )
        other = sorted(str(s) for s in e.free_symbols if s != t)
        if other:
            raise SymbolicPlantError(f"exprs[{j}] = {e} depends on {', '.join(other)}; a reference depends on {t} only")
    order = _orders(orders, len(parsed))
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, numbers.Real):
            raise SymbolicPlantTypeError(f"duration must be a real number or None, got {duration!r}")
        if not (math.isfinite(duration) and duration > 0):
            raise SymbolicPlantError(f"duration must be finite and positive, got {duration!r}")
        duration = float(duration)
    derivatives = [sp.diff(e, t, k) for e, o in zip(parsed, order) for k in range(o + 1)]
    try:
        tape = compile_tape(derivatives, {t: ("x", 0)})
    except UnsupportedExpression as e:
        where = next(f"derivative {k} of output {j}" for j, o in enumerate(order) for k in range(o + 1)
                     if _unsupported(sp.diff(parsed[j], t, k), t))
        raise UnsupportedFunctionError(f"the reference's {where} uses {e.what}, which pmlrs cannot compile "
                                       f"({e.shown})") from None
    program = {"format": "pmlrs-reference", "version": 1, "name": name, "orders": order,
               "duration": duration, "tape": tape}
    return _core.program_reference(json.dumps(program, separators=(",", ":")))


def _unsupported(expr: sp.Expr, t: sp.Symbol) -> bool:
    """Whether ``expr`` alone does not compile (to name the derivative that does not)."""
    try:
        compile_tape([expr], {t: ("x", 0)}, shared=False)
    except UnsupportedExpression:
        return True
    return False
