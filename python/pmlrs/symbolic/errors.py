"""Errors of symbolic plant definitions and compiled programs (SPEC §8.1–§8.4).

Every definition error is a :class:`ValueError` (or, for arguments of the wrong
type, a :class:`TypeError`) whose message names the symbol, equation, output
or atom at fault, so a user can fix the definition from the message alone.
"""

from __future__ import annotations

__all__ = [
    "SymbolicPlantError",
    "SymbolicPlantTypeError",
    "DuplicateSymbolError",
    "UndeclaredSymbolError",
    "ParameterError",
    "OutputInputError",
    "NonAffineInputError",
    "CoordinateError",
    "GridError",
    "RelativeDegreeError",
    "DecouplingError",
    "NonDifferentiableError",
    "UnsupportedFunctionError",
    "AtomTableError",
    "ExpressionTooLargeError",
    "ProgramError",
    "shortened",
]


def shortened(text: str, limit: int) -> str:
    """``text`` as a message quotes it: at most ``limit`` characters."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


class SymbolicPlantError(ValueError):
    """Base class: a symbolic plant definition that pmlrs cannot use (SPEC §8.1–§8.2)."""


class SymbolicPlantTypeError(TypeError):
    """An argument of a symbolic plant (or a grid) has the wrong type (SPEC §8.1)."""


class DuplicateSymbolError(SymbolicPlantError):
    """Two states, inputs, parameters or extension states share a name (SPEC §8.1)."""


class UndeclaredSymbolError(SymbolicPlantError):
    """An expression uses a symbol that is not a state, input or parameter (SPEC §8.1)."""


class ParameterError(SymbolicPlantError):
    """A parameter value is not a finite real number (SPEC §8.1)."""


class OutputInputError(SymbolicPlantError):
    """An output depends on an input (SPEC §8.1: outputs are functions of the state)."""


class NonAffineInputError(SymbolicPlantError):
    """After the dynamic extension an input enters a state equation non-affinely (SPEC §8.2 item 1)."""


class CoordinateError(SymbolicPlantError):
    """A PML coordinate is not a physical state of the plant (SPEC §8.1)."""


class GridError(SymbolicPlantError):
    """A PML grid fails SPEC §1.1–1.2 (vertices, boundary policy, period)."""


class RelativeDegreeError(SymbolicPlantError):
    """The relative degrees do not give full-state linearization (SPEC §8.2 item 2, §8.2 item 4)."""


class DecouplingError(SymbolicPlantError):
    """The decoupling matrix A is singular on the whole grid box (SPEC §8.2 item 4)."""


class NonDifferentiableError(SymbolicPlantError):
    """SymPy cannot differentiate an expression of the definition (SPEC §8.2)."""


class UnsupportedFunctionError(SymbolicPlantError):
    """A function that the compiled program cannot evaluate (SPEC §8.4)."""


class AtomTableError(SymbolicPlantError):
    """An atom's PML table cannot be built on its grid: non-finite values, or a
    periodic seam that does not match (SPEC §1.2, §8.3)."""


class ExpressionTooLargeError(SymbolicPlantError):
    """A derived expression exceeds the size pmlrs is willing to compile (SPEC §8.2)."""


class ProgramError(ValueError):
    """A compiled plant program (SPEC §8.4) is malformed; the message gives the
    path of the offending entry, e.g. ``tapes.lie.ops[17]``."""
