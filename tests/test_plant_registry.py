"""The registry of built-in plants (issue 10): plants by name, from the core's one list."""

import pickle

import pytest

import pmlrs
from pmlrs import _core


def test_the_registry_lists_the_built_in_plants():
    assert _core.builtin_plant_names() == ("tricycle", "quadrotor")
    assert tuple(sorted(_core.builtin_plant_names())) == tuple(
        sorted({_core.scenario(n)[0].name for n in _core.scenario_names()})
    )


@pytest.mark.parametrize(
    ("name", "parameters", "expected"),
    [
        ("tricycle", None, pmlrs.Tricycle()),
        ("tricycle", (2.0, 0.5), pmlrs.Tricycle(L=2.0, M=0.5)),
        ("quadrotor", None, pmlrs.Quadrotor()),
        ("quadrotor", (1.0, 1.0, 2.0, 3.0, 0.2, 9.8), pmlrs.Quadrotor(1.0, 1.0, 2.0, 3.0, 0.2, 9.8)),
    ],
)
def test_plants_are_built_by_name(name, parameters, expected):
    plant = _core.builtin_plant(name, parameters)
    assert type(plant) is type(expected)
    assert plant == expected and hash(plant) == hash(expected)
    assert pickle.loads(pickle.dumps(plant)) == plant
    assert repr(plant) == repr(expected)


def test_bad_names_and_parameters_are_errors():
    with pytest.raises(pmlrs.ControlError, match=r"unknown plant 'bicycle'; expected one of \['tricycle', 'quadrotor'\]"):
        _core.builtin_plant("bicycle")
    with pytest.raises(pmlrs.ControlError, match="parameters must have 2 entries, got 1"):
        _core.builtin_plant("tricycle", (1.0,))
    with pytest.raises(pmlrs.ControlError, match="L must be finite and positive, got -1.0"):
        _core.builtin_plant("tricycle", (-1.0, 0.5))
