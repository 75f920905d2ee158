"""Plants from symbolic models (SPEC §8).

A plant written in SymPy (:class:`SymbolicPlant`) gets the three controllers of
SPEC §2: pmlrs derives the extended affine system, relative degrees and Lie
terms, finds the nonlinear terms that PML models replace (atoms) and compiles
everything into a program for the Rust core (:mod:`.program`).
:mod:`.evaluate` is the NumPy reference evaluation of such a plant.

Modules: :mod:`.grid` (PML coordinates' grids), :mod:`.definition` (argument
checks, dynamic extension), :mod:`.atoms` (atoms and channels), :mod:`.derive`
(SPEC §8.2), :mod:`.tape` (compiler and interpreter of register tapes),
:mod:`.program` (the program format and its validator), :mod:`.plant`,
:mod:`.evaluate`, :mod:`.errors`.
"""

from . import errors
from .atoms import Atom
from .errors import *  # noqa: F403 (the error classes; their one list is errors.__all__)
from .grid import Grid
from .plant import SymbolicPlant
from .program import check_program, program_bytes
from .tape import evaluate_tape

__all__ = [
    "SymbolicPlant",
    "Grid",
    "Atom",
    "check_program",
    "program_bytes",
    "evaluate_tape",
    *errors.__all__,
]
