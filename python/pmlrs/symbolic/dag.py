"""Linear-time operations on SymPy expressions seen as DAGs (SPEC §8.2).

Lie derivatives share subexpressions heavily: ``L_f^k h`` is a small DAG but an
exponentially large tree. SymPy's own traversals (``diff``, ``xreplace``,
``free_symbols``, ``atoms``, ``has``) walk the tree, so pmlrs walks every
derived expression with these memoized versions instead, each visiting a
distinct subexpression once. This is what keeps the derivation bounded.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping

import sympy as sp
from sympy.core.function import AppliedUndef

__all__ = ["nodes", "size", "free_symbols", "contains", "rebuild", "lie_derivative"]


def nodes(e: sp.Basic, limit: int | None = None) -> Iterator[sp.Basic]:
    """Every distinct subexpression of ``e`` once (at most ``limit`` of them)."""
    seen: set[sp.Basic] = set()
    stack = [e]
    while stack:
        node = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        yield node
        if limit is not None and len(seen) >= limit:
            return
        stack.extend(node.args)


def size(e: sp.Basic, limit: int | None = None) -> int:
    """Number of distinct subexpressions of ``e`` (counting stops at ``limit``)."""
    return sum(1 for _ in nodes(e, limit))


def free_symbols(e: sp.Basic, memo: dict | None = None) -> frozenset:
    """The free symbols of ``e``, memoized per subexpression."""
    memo = {} if memo is None else memo
    # post-order without recursion: a node is finished once its arguments are
    stack = [(e, False)]
    while stack:
        node, ready = stack.pop()
        if node in memo:
            continue
        if isinstance(node, sp.Symbol):
            memo[node] = frozenset((node,))
        elif not node.args:
            memo[node] = frozenset()
        elif ready:
            if isinstance(node, sp.Derivative):  # d/dz f(z): z is still free (in f)
                memo[node] = memo[node.expr]
            else:
                memo[node] = frozenset().union(*(memo[a] for a in node.args))
        else:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args if a not in memo)
    return memo[e]


def contains(e: sp.Basic, predicate: Callable[[sp.Basic], bool]) -> sp.Basic | None:
    """The first subexpression of ``e`` for which ``predicate`` holds, or None."""
    for node in nodes(e):
        if predicate(node):
            return node
    return None


def rebuild(e: sp.Expr, replace: Callable[[sp.Basic], sp.Basic | None], memo: dict | None = None) -> sp.Expr:
    """``e`` with every subexpression for which ``replace`` gives a value replaced by it
    (an ``xreplace`` by rule, memoized)."""
    memo = {} if memo is None else memo
    stack = [(e, False)]
    while stack:
        node, ready = stack.pop()
        if node in memo:
            continue
        new = replace(node)
        if new is not None:
            memo[node] = new
        elif not node.args:
            memo[node] = node
        elif ready:
            args = [memo[a] for a in node.args]
            memo[node] = node if all(a is b for a, b in zip(args, node.args)) else node.func(*args)
        else:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args if a not in memo)
    return memo[e]


def lie_derivative(phi: sp.Expr, vector: Mapping[sp.Symbol, sp.Expr], free_memo: dict | None = None) -> sp.Expr:
    """``L_v φ = Σ_s ∂φ/∂s · v_s`` in one memoized forward pass over φ's DAG.

    ``vector`` maps each state symbol to its component (zero components left
    out). Unknown functions ``a(z)`` (atoms) and their ``Derivative`` objects
    differentiate into higher ``Derivative`` objects (the chain rule that
    creates the channels of SPEC §8.3).
    """
    free_memo = {} if free_memo is None else free_memo
    active = frozenset(vector)
    memo: dict[sp.Basic, sp.Expr] = {}

    def depends(node: sp.Basic) -> bool:
        return not free_symbols(node, free_memo).isdisjoint(active)

    stack = [(phi, False)]
    while stack:
        node, ready = stack.pop()
        if node in memo:
            continue
        if not depends(node):
            memo[node] = sp.S.Zero
            continue
        if isinstance(node, sp.Symbol):
            memo[node] = vector[node]
            continue
        if isinstance(node, (AppliedUndef, sp.Derivative)):
            # an atom or one of its partials: its arguments are coordinate symbols
            memo[node] = sp.Add(*[node.diff(s) * vector[s] for s in free_symbols(node, free_memo) & active])
            continue
        if not ready:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args if a not in memo)
            continue
        args = node.args
        if node.is_Add:
            memo[node] = sp.Add(*[memo[a] for a in args])
        elif node.is_Mul:
            terms = []
            for i, a in enumerate(args):
                d = memo[a]
                if d != 0:
                    terms.append(sp.Mul(*args[:i], d, *args[i + 1 :]))
            memo[node] = sp.Add(*terms)
        elif node.is_Pow:
            base, exponent = args
            db, de = memo[base], memo[exponent]
            d = exponent * base ** (exponent - 1) * db if db != 0 else sp.S.Zero
            if de != 0:
                d = d + node * sp.log(base) * de
            memo[node] = d
        elif isinstance(node, sp.Function):
            terms = []
            for i, a in enumerate(args):
                d = memo[a]
                if d != 0:
                    terms.append(node.fdiff(i + 1) * d)
            memo[node] = sp.Add(*terms)
        else:  # anything else: SymPy's own derivative
            memo[node] = sp.Add(*[sp.diff(node, s) * vector[s] for s in free_symbols(node, free_memo) & active])
    return memo[phi]
