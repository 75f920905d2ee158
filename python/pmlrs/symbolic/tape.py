"""Register tapes: compiling SymPy expressions to SSA ops, and evaluating them (SPEC §8.4).

A *tape* is ``{"ops": [[opname, args...], ...], "outputs": [register, ...]}``.
Register r is the result of op r; every register argument names an earlier
register, so a tape is evaluated in one pass. The ops:

============  ======================  =========================================
kind          ops                     arguments
============  ======================  =========================================
load          ``x u p c``             an index: state, input μ, parameter, channel
constant      ``const``               a finite float
binary        ``add sub mul div pow   two registers
              atan2``
power         ``powi``                a register and an integer exponent
unary         ``neg sin cos tan tanh  one register
              sinh cosh exp log sqrt
              abs asin acos atan``
============  ======================  =========================================

:func:`compile_tape` turns expressions into a tape with common subexpressions
shared (``sympy.cse`` across all outputs); :func:`evaluate_tape` is the plain
NumPy interpreter that the Rust evaluator is held to.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from .errors import shortened

__all__ = [
    "LOAD_OPS",
    "BINARY_OPS",
    "UNARY_OPS",
    "OP_NAMES",
    "UnsupportedExpression",
    "compile_tape",
    "evaluate_tape",
    "tape_magnitude",
]

LOAD_OPS = ("x", "u", "p", "c")
BINARY_OPS = ("add", "sub", "mul", "div", "pow", "atan2")
UNARY_OPS = (
    "neg", "sin", "cos", "tan", "tanh", "sinh", "cosh", "exp", "log", "sqrt", "abs", "asin", "acos", "atan",
)
#: Every op name, with ``const`` and ``powi``.
OP_NAMES = LOAD_OPS + ("const", "powi") + BINARY_OPS + UNARY_OPS

# SymPy functions that map one-to-one onto a unary op.
_UNARY_FUNCTIONS = {
    sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.tanh: "tanh", sp.sinh: "sinh", sp.cosh: "cosh",
    sp.exp: "exp", sp.log: "log", sp.Abs: "abs", sp.asin: "asin", sp.acos: "acos", sp.atan: "atan",
}
# Reciprocal functions: f(x) = 1 / base(x), compiled as powi(base(x), -1).
_RECIPROCALS = {sp.sec: "cos", sp.csc: "sin", sp.cot: "tan", sp.sech: "cosh", sp.csch: "sinh", sp.coth: "tanh"}
#: The SymPy functions a definition may use (SPEC §8.4).
SUPPORTED_FUNCTIONS = tuple(_UNARY_FUNCTIONS) + tuple(_RECIPROCALS) + (sp.atan2,)


#: The longest expression an error message quotes [characters].
SHOWN = 120


class UnsupportedExpression(ValueError):
    """Raised by :func:`compile_tape` for a subexpression no op can evaluate.

    ``what`` is a short description (the function's name, or the constant).
    The caller turns it into an error that names the expression's place
    (a ``ValueError``, so that none escaping is outside the errors' contract).
    """

    def __init__(self, what: str, expr: sp.Basic) -> None:
        self.what = what
        self.expr = expr
        self.shown = shortened(str(expr), SHOWN)
        super().__init__(f"{what} in {self.shown}")


class _Builder:
    """Emits ops, sharing identical ops and identical subexpressions."""

    def __init__(self, loads: Mapping[sp.Symbol, tuple[str, int]]) -> None:
        self.loads = loads
        self.ops: list[list[Any]] = []
        self._op_memo: dict[tuple, int] = {}
        self._expr_memo: dict[sp.Basic, int] = {}

    def op(self, name: str, *args: Any) -> int:
        key = (name, *args)
        if name == "const":  # -0.0 == 0.0 as dict keys; keep their signs apart
            key = (name, math.copysign(1.0, args[0]), args[0])
        register = self._op_memo.get(key)
        if register is None:
            register = len(self.ops)
            self.ops.append([name, *args])
            self._op_memo[key] = register
        return register

    def const(self, value: float) -> int:
        return self.op("const", float(value))

    def chain(self, name: str, registers: Sequence[int]) -> int:
        result = registers[0]
        for r in registers[1:]:
            result = self.op(name, result, r)
        return result

    def expr(self, e: sp.Basic) -> int:
        register = self._expr_memo.get(e)
        if register is None:
            register = self._emit(e)
            self._expr_memo[e] = register
        return register

    def _number(self, e: sp.Basic) -> int:
        if e.is_finite is False or e is sp.nan:
            raise UnsupportedExpression(f"the non-finite constant {sp.N(e, 4)}", e)
        if e.is_extended_real is False or e.has(sp.I):
            raise UnsupportedExpression("a complex constant", e)
        value = float(e)
        if not math.isfinite(value):
            raise UnsupportedExpression(f"the non-finite constant {sp.N(e, 4)}", e)
        return self.const(value)

    def _emit(self, e: sp.Basic) -> int:
        if isinstance(e, sp.Symbol):
            if e not in self.loads:
                raise UnsupportedExpression(f"the unknown symbol {e}", e)
            kind, index = self.loads[e]
            return self.op(kind, index)
        if e.is_Number or isinstance(e, sp.NumberSymbol):
            return self._number(e)
        if e.is_Add:
            return self._add(e)
        if e.is_Mul:
            return self._mul(e)
        if e.is_Pow:
            return self._pow(e.base, e.exp)
        if e.func in _UNARY_FUNCTIONS:
            return self.op(_UNARY_FUNCTIONS[e.func], self.expr(e.args[0]))
        if e.func in _RECIPROCALS:
            return self.op("powi", self.op(_RECIPROCALS[e.func], self.expr(e.args[0])), -1)
        if e.func == sp.atan2:
            return self.op("atan2", self.expr(e.args[0]), self.expr(e.args[1]))
        if e.is_number:  # e.g. an unevaluated constant such as sin(1)/3 folded by SymPy
            return self._number(e)
        raise UnsupportedExpression(_describe_function(e), e)

    def _add(self, e: sp.Expr) -> int:
        # x - y is sub(x, y): split every term into its sign and magnitude
        positive, negative = [], []
        for term in e.args:
            coeff, rest = term.as_coeff_Mul()
            if coeff.is_Number and coeff < 0:
                negative.append(-coeff * rest)
            else:
                positive.append(term)
        if positive:
            result = self.chain("add", [self.expr(t) for t in positive])
        else:
            result = self.op("neg", self.expr(negative.pop(0)))
        for t in negative:
            result = self.op("sub", result, self.expr(t))
        return result

    def _mul(self, e: sp.Expr) -> int:
        coeff, factors = e.as_coeff_mul()
        numerator: list[sp.Expr] = []
        denominator: list[sp.Expr] = []
        for f in factors:
            if f.is_Pow and f.exp.is_Number and f.exp < 0:
                denominator.append(f.base if f.exp == -1 else sp.Pow(f.base, -f.exp))
            else:
                numerator.append(f)
        magnitude = abs(coeff)
        registers = [] if magnitude == 1 else [self._number(magnitude)]
        registers += [self.expr(f) for f in numerator]
        if not registers:
            if len(denominator) == 1:  # 1/x^k is powi(x, -k)
                result = self.expr(sp.Pow(denominator[0], -1))
            else:
                result = self.op("div", self.const(1.0), self.chain("mul", [self.expr(f) for f in denominator]))
        else:
            result = self.chain("mul", registers)
            if denominator:
                result = self.op("div", result, self.chain("mul", [self.expr(f) for f in denominator]))
        return self.op("neg", result) if coeff < 0 else result

    def _pow(self, base: sp.Expr, exponent: sp.Expr) -> int:
        if exponent.is_Integer:
            return self.op("powi", self.expr(base), int(exponent))
        if exponent.is_Rational and exponent.q == 2:  # x^(p/2) = powi(sqrt(x), p)
            root = self.op("sqrt", self.expr(base))
            return root if exponent.p == 1 else self.op("powi", root, int(exponent.p))
        if base == sp.E:
            return self.op("exp", self.expr(exponent))
        return self.op("pow", self.expr(base), self.expr(exponent))


def _describe_function(e: sp.Basic) -> str:
    if isinstance(e, sp.Derivative):
        return f"an unevaluated derivative {e}"
    if isinstance(e, sp.core.function.AppliedUndef):
        return f"the undefined function {e.func}"
    name = getattr(e.func, "__name__", type(e).__name__)
    if e.func in (sp.re, sp.im, sp.arg, sp.conjugate):
        # what SymPy writes for the derivative of e.g. Abs(t) when t may be complex
        return f"the function {name} (declare the symbols real: sp.Symbol(..., real=True))"
    return f"the function {name}"


def compile_tape(
    exprs: Sequence[sp.Expr],
    loads: Mapping[sp.Symbol, tuple[str, int]],
    shared: bool = True,
) -> dict[str, list]:
    """Compile ``exprs`` into one tape (SPEC §8.4).

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        The tape's outputs, in order.
    loads : mapping of Symbol to (kind, index)
        What every free symbol loads: ``("x", i)``, ``("u", i)``, ``("p", i)``
        or ``("c", k)``.
    shared : bool, default True
        Run ``sympy.cse`` over all outputs together first, so a subexpression
        used by several outputs is computed once.

    Returns
    -------
    dict
        ``{"ops": [...], "outputs": [...]}``.

    Raises
    ------
    UnsupportedExpression
        A function, symbol or constant that no op evaluates.
    """
    exprs = [sp.sympify(e) for e in exprs]
    builder = _Builder(loads)
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 20000))
    try:
        if shared and exprs:
            replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_cse", cls=sp.Dummy), order="none")
            try:
                for symbol, sub in replacements:
                    builder._expr_memo[symbol] = builder.expr(sub)
                outputs = [builder.expr(e) for e in reduced]
            except UnsupportedExpression as e:
                # a condition (Piecewise's t < 1) is a subexpression CSE compiles first: name the
                # outermost function the user wrote, Piecewise, not the comparison inside it
                for node in (n for x in exprs for n in sp.preorder_traversal(x)):
                    if isinstance(node, (sp.Piecewise, sp.Rel)) or (
                        isinstance(node, sp.logic.boolalg.Boolean) and not isinstance(node, sp.Symbol)
                    ):
                        raise UnsupportedExpression(_describe_function(node), node) from None
                # shown in the user's terms, not the shared subexpressions' symbols
                raise UnsupportedExpression(e.what, e.expr.subs(list(reversed(replacements)))) from None
        else:
            outputs = [builder.expr(e) for e in exprs]
    finally:
        sys.setrecursionlimit(limit)
    return {"ops": builder.ops, "outputs": outputs}


# ---------------------------------------------------------------------------
# the interpreter
# ---------------------------------------------------------------------------
_UNARY_NUMPY = {
    "neg": np.negative, "sin": np.sin, "cos": np.cos, "tan": np.tan, "tanh": np.tanh, "sinh": np.sinh,
    "cosh": np.cosh, "exp": np.exp, "log": np.log, "sqrt": np.sqrt, "abs": np.abs, "asin": np.arcsin,
    "acos": np.arccos, "atan": np.arctan,
}
_BINARY_NUMPY = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide, "pow": np.power,
    "atan2": np.arctan2,
}


def _vector(value: ArrayLike | None, name: str) -> NDArray[np.float64] | None:
    if value is None:
        return None
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        raise ValueError(f"{name} must be an array of shape (..., k), got a scalar")
    return array


def evaluate_tape(
    tape: Mapping[str, Any],
    x: ArrayLike | None = None,
    u: ArrayLike | None = None,
    p: ArrayLike | None = None,
    c: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Evaluate a tape (SPEC §8.4): the readable reference of the Rust evaluator.

    Parameters
    ----------
    tape : mapping
        ``{"ops": [...], "outputs": [...]}``, as :func:`compile_tape` makes it
        (not validated here: see :func:`pmlrs.symbolic.program.check_program`).
    x, u, p, c : array_like, shape (..., k), optional
        States, inputs μ, parameters and channel values; leading axes broadcast
        (one tape evaluation per point). Only those the tape loads are needed.

    Returns
    -------
    ndarray, shape (..., n_outputs)
        IEEE semantics throughout: a division by zero is ±inf, ``sqrt`` and
        ``log`` of a negative number are NaN; no warnings are raised.
    """
    sources = {"x": _vector(x, "x"), "u": _vector(u, "u"), "p": _vector(p, "p"), "c": _vector(c, "c")}
    registers: list[Any] = []
    with np.errstate(all="ignore"):
        for op in tape["ops"]:
            name = op[0]
            if name in sources:
                source = sources[name]
                if source is None:
                    raise ValueError(f"the tape loads {name}[{op[1]}], but no {name} was given")
                registers.append(source[..., op[1]])
            elif name == "const":
                registers.append(np.float64(op[1]))
            elif name == "powi":
                registers.append(np.power(registers[op[1]], float(op[2])))
            elif name in _BINARY_NUMPY:
                registers.append(_BINARY_NUMPY[name](registers[op[1]], registers[op[2]]))
            else:
                registers.append(_UNARY_NUMPY[name](registers[op[1]]))
        outputs = [registers[r] for r in tape["outputs"]]
    shapes = [np.shape(v) for v in sources.values() if v is not None]
    lead = np.broadcast_shapes(*[s[:-1] for s in shapes]) if shapes else ()
    if not outputs:
        return np.zeros(lead + (0,))
    return np.stack(np.broadcast_arrays(*outputs, np.zeros(lead)), axis=-1)[..., :-1]


def tape_magnitude(
    tape: Mapping[str, Any],
    x: ArrayLike | None = None,
    u: ArrayLike | None = None,
    p: ArrayLike | None = None,
    c: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Values and *magnitudes* of a tape's outputs.

    The magnitude ``m`` of a register bounds, to first order, the scale of its
    rounding error in units of the machine epsilon: loads and constants have
    ``m = |value|``, ``m(a ± b) = m_a + m_b``, ``m(a b) = m_a m_b``,
    ``m(a / b) = m_a / |b| + |a| m_b / b²`` and ``m(f(a)) = |f(a)| + |f'(a)| m_a``.
    A value is indistinguishable from 0 when ``|value| <= tol · m``; this is
    the "≢ 0" test of SPEC §8.2 (relative tolerance 1e-12).

    Returns
    -------
    value, magnitude : ndarray, shape (..., n_outputs)
    """
    sources = {"x": _vector(x, "x"), "u": _vector(u, "u"), "p": _vector(p, "p"), "c": _vector(c, "c")}
    val: list[Any] = []
    mag: list[Any] = []
    v: Any
    m: Any
    with np.errstate(all="ignore"):
        for op in tape["ops"]:
            name = op[0]
            if name in sources:
                source = sources[name]
                if source is None:
                    raise ValueError(f"the tape loads {name}[{op[1]}], but no {name} was given")
                v = source[..., op[1]]
                m = np.abs(v)
            elif name == "const":
                v = np.float64(op[1])
                m = abs(v)
            elif name == "powi":
                a, ma, n = val[op[1]], mag[op[1]], op[2]
                v = np.power(a, float(n))
                m = np.abs(v) + abs(n) * np.abs(np.power(a, float(n - 1))) * ma
            elif name in _BINARY_NUMPY:
                a, b, ma, mb = val[op[1]], val[op[2]], mag[op[1]], mag[op[2]]
                v = _BINARY_NUMPY[name](a, b)
                if name in ("add", "sub"):
                    m = ma + mb
                elif name == "mul":
                    m = ma * mb
                elif name == "div":
                    m = ma / np.abs(b) + np.abs(a) * mb / (b * b)
                elif name == "pow":  # d/da = b a^(b-1), d/db = a^b log a
                    m = np.abs(v) + np.abs(b * np.power(a, b - 1)) * ma + np.abs(v * np.log(np.abs(a))) * mb
                else:  # atan2(a, b): gradient (b, -a) / (a² + b²)
                    m = np.abs(v) + (np.abs(b) * ma + np.abs(a) * mb) / (a * a + b * b)
            else:
                a, ma = val[op[1]], mag[op[1]]
                v = _UNARY_NUMPY[name](a)
                m = np.abs(v) + np.abs(_unary_derivative(name, a, v)) * ma if name != "neg" else ma
            val.append(v)
            mag.append(m)
        values = [val[r] for r in tape["outputs"]]
        mags = [mag[r] for r in tape["outputs"]]
    shapes = [np.shape(v) for v in sources.values() if v is not None]
    lead = np.broadcast_shapes(*[s[:-1] for s in shapes]) if shapes else ()
    pad = np.zeros(lead)
    if not values:
        return np.zeros(lead + (0,)), np.zeros(lead + (0,))
    return (
        np.stack(np.broadcast_arrays(*values, pad), axis=-1)[..., :-1],
        np.stack(np.broadcast_arrays(*mags, pad), axis=-1)[..., :-1],
    )


def _unary_derivative(name: str, a: Any, v: Any) -> Any:
    """f'(a) of a unary op, with ``v = f(a)``."""
    if name in ("sin",):
        return np.cos(a)
    if name == "cos":
        return np.sin(a)
    if name == "tan":
        return 1.0 + v * v
    if name == "tanh":
        return 1.0 - v * v
    if name == "sinh":
        return np.cosh(a)
    if name == "cosh":
        return np.sinh(a)
    if name == "exp":
        return v
    if name == "log":
        return 1.0 / a
    if name == "sqrt":
        return 0.5 / v
    if name == "abs":
        return 1.0
    if name in ("asin", "acos"):
        return 1.0 / np.sqrt(1.0 - a * a)
    return 1.0 / (1.0 + a * a)  # atan
