"""Atoms: the nonlinear terms that PML models replace, and their channels (SPEC §8.3).

An *atom* is a subexpression of a state equation or an output

- whose free state symbols are all PML coordinates (at least one),
- which is not a polynomial in them, and
- which is maximal: its parent depends on a state (or input) that is not a
  PML coordinate.

Where the parent is a product (a sum), all its factors (terms) that qualify are
joined into one atom over the union of their coordinates; constants and
parameters join the atom they multiply. Structurally equal atoms are one atom.

:func:`find_atoms` rewrites every expression with each atom replaced by an
unknown function ``a_i(z)`` of its coordinates (axis order = state order), so
that Lie derivatives carry the atoms' partials as ``Derivative`` objects;
:class:`ChannelTable` turns each distinct partial into a *channel* symbol.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import sympy as sp
from sympy.core.function import AppliedUndef

from .dag import rebuild

__all__ = ["Atom", "AtomFinder", "ChannelTable", "channel_label"]


@dataclass(frozen=True)
class Atom:
    """One atom of a symbolic plant (SPEC §8.3).

    Attributes
    ----------
    name : str
        ``"a0"``, ``"a1"``, ... in order of discovery (state equations in state
        order, then outputs).
    expression : sympy.Expr
        The atom in the user's symbols.
    coordinates : tuple of str
        Names of its PML coordinates, in state order (its PML axes).
    partials : tuple of tuple of str
        Its channels: ``()`` is the value, ``("theta",)`` the first partial
        along theta, ``("psi", "theta")`` a mixed second partial, ...
    """

    name: str
    expression: sp.Expr
    coordinates: tuple[str, ...]
    partials: tuple[tuple[str, ...], ...]

    def __str__(self) -> str:
        return f"{self.name} = {self.expression} over ({', '.join(self.coordinates)})"


class AtomFinder:
    """Finds the atoms of a set of expressions by the rule of SPEC §8.3.

    Parameters
    ----------
    coordinates : sequence of Symbol
        The PML coordinates, in state order.
    variables : iterable of Symbol
        Every state and input symbol (parameters are not variables: they
        join the atom they multiply).
    """

    def __init__(self, coordinates: Sequence[sp.Symbol], variables: Iterable[sp.Symbol]) -> None:
        self.coordinates = tuple(coordinates)
        self._coordinate_set = frozenset(self.coordinates)
        self._variables = frozenset(variables)
        self.expressions: list[sp.Expr] = []  # atom i's expression (internal symbols)
        self.axes: list[tuple[int, ...]] = []  # atom i's coordinates, indices into `coordinates`
        self.functions: list[sp.Expr] = []  # atom i as a_i(z)
        self._index: dict[sp.Expr, int] = {}

    def _vars(self, e: sp.Basic) -> frozenset:
        return frozenset(e.free_symbols) & self._variables

    def _qualifies(self, e: sp.Basic) -> bool:
        used = self._vars(e)
        return bool(used) and used <= self._coordinate_set and not e.is_polynomial(*sorted(used, key=str))

    def _atom(self, e: sp.Expr) -> sp.Expr:
        index = self._index.get(e)
        if index is None:
            index = len(self.expressions)
            used = self._vars(e)
            axes = tuple(k for k, z in enumerate(self.coordinates) if z in used)
            function = sp.Function(f"a{index}")(*[self.coordinates[k] for k in axes])
            self._index[e] = index
            self.expressions.append(e)
            self.axes.append(axes)
            self.functions.append(function)
        return self.functions[index]

    def rewrite(self, e: sp.Expr) -> sp.Expr:
        """``e`` with every atom replaced by its function ``a_i(z)``."""
        used = self._vars(e)
        if not used:
            return e
        if used <= self._coordinate_set:
            # only PML coordinates: the whole expression is maximal, or polynomial
            return e if e.is_polynomial(*sorted(used, key=str)) else self._atom(e)
        if e.is_Mul or e.is_Add:
            joined = [a for a in e.args if self._qualifies(a)]
            if joined:
                rest = [a for a in e.args if not self._qualifies(a)]
                if e.is_Mul:  # constants and parameters join the atom they multiply
                    joined += [a for a in rest if not self._vars(a)]
                    rest = [a for a in rest if self._vars(a)]
                atom = self._atom(e.func(*joined))
                return e.func(atom, *[self.rewrite(a) for a in rest])
        if not e.args:
            return e
        return e.func(*[self.rewrite(a) for a in e.args])


def channel_label(atom: int, partial: tuple[int, ...]) -> tuple[int, tuple[int, ...]]:
    """The key of a channel: atom index and sorted local axis positions."""
    return (atom, tuple(sorted(partial)))


class ChannelTable:
    """The channels that Lie derivatives use: each distinct partial of an atom (SPEC §8.3).

    :meth:`substitute` replaces every ``a_i(z)`` and ``Derivative(a_i(z), ...)``
    in an expression by a channel symbol, registering the channel.
    """

    def __init__(self, finder: AtomFinder) -> None:
        self._finder = finder
        self._function_atom = {f.func: i for i, f in enumerate(finder.functions)}
        self.symbols: dict[tuple[int, tuple[int, ...]], sp.Dummy] = {}
        self._memo: dict[sp.Basic, sp.Basic] = {}

    def symbol(self, atom: int, partial: tuple[int, ...]) -> sp.Dummy:
        """The channel symbol of atom ``atom``'s partial along local axes ``partial``."""
        key = channel_label(atom, partial)
        symbol = self.symbols.get(key)
        if symbol is None:
            names = "".join(f"_{k}" for k in key[1])
            symbol = sp.Dummy(f"a{atom}{names}", real=True)
            self.symbols[key] = symbol
        return symbol

    def _replace(self, node: sp.Basic) -> sp.Basic | None:
        if isinstance(node, sp.Derivative) and isinstance(node.expr, AppliedUndef):
            atom = self._function_atom.get(node.expr.func)
            if atom is None:
                return None
            args = node.expr.args
            partial: list[int] = []
            for variable, count in node.variable_count:
                partial += [args.index(variable)] * int(count)
            return self.symbol(atom, tuple(partial))
        if isinstance(node, AppliedUndef):
            atom = self._function_atom.get(node.func)
            return None if atom is None else self.symbol(atom, ())
        return None

    def substitute(self, e: sp.Expr) -> sp.Expr:
        """``e`` with atom functions and their derivatives replaced by channel symbols."""
        return rebuild(e, self._replace, self._memo)

    def ordered(self) -> list[tuple[int, tuple[int, ...]]]:
        """Every channel in global order: by atom, the value first, then by
        derivative order and lexicographically (SPEC §8.4's channel index k)."""
        keys = set(self.symbols)
        keys |= {(i, ()) for i in range(len(self._finder.expressions))}
        return sorted(keys, key=lambda key: (key[0], len(key[1]), key[1]))
