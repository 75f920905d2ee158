"""The registry of the reference's plants (SPEC §3, §4).

:data:`PLANT_SPECS` maps each plant's name to its
:class:`~pmlrs.numpy_reference.spec.PlantSpec`; :func:`plant_spec` and
:func:`resolve_plant` look a plant up by name or by its parameters. A plant
is one module (:mod:`.tricycle`, :mod:`.quadrotor`) and one entry here.
"""

from __future__ import annotations

from .quadrotor import QUADROTOR
from .spec import PlantParams, PlantSpec
from .tricycle import TRICYCLE

__all__ = ["PLANT_SPECS", "PLANTS", "plant_spec", "resolve_plant"]

#: Every plant of the reference by name, in SPEC order (§3, §4).
PLANT_SPECS: dict[str, PlantSpec] = {spec.name: spec for spec in (TRICYCLE, QUADROTOR)}

#: The names of the built-in plants.
PLANTS = tuple(PLANT_SPECS)


def plant_spec(plant: str | PlantParams) -> PlantSpec:
    """The spec of a plant given by its name or by its parameters.

    Raises
    ------
    ValueError
        An unknown name; the message lists the known ones.
    TypeError
        Neither a name nor the parameters of a registered plant.
    """
    if isinstance(plant, str):
        if plant not in PLANT_SPECS:
            raise ValueError(f"plant must be one of {tuple(PLANT_SPECS)}, got {plant!r}")
        return PLANT_SPECS[plant]
    for spec in PLANT_SPECS.values():
        if isinstance(plant, spec.params_type):
            return spec
    names = ", ".join(repr(name) for name in PLANT_SPECS)
    raise TypeError(f"plant must be {names} or a parameter object, got {plant!r}")


def resolve_plant(
    plant: str | PlantParams, params: PlantParams | None = None
) -> tuple[str, PlantParams]:
    """Normalise a plant given by name and/or parameters.

    Parameters
    ----------
    plant : str or parameter object
        A name in :data:`PLANT_SPECS` or a plant's parameters (which name it).
    params : parameter object, optional
        Parameters for a plant given by name; the defaults otherwise.

    Returns
    -------
    name : str
    params : parameter object
        An instance of the plant's ``PlantSpec.params_type``.

    Raises
    ------
    ValueError
        Unknown plant name, or parameters of the other plant.
    TypeError
        ``plant`` or ``params`` of the wrong type.
    """
    spec = plant_spec(plant)
    if not isinstance(plant, str):
        if params is not None and params != plant:
            raise ValueError(f"plant {plant!r} and params {params!r} disagree")
        params = plant
    elif params is None:
        params = spec.params_type()
    if not isinstance(params, spec.params_type):
        raise TypeError(
            f"params for the {spec.name} must be {spec.params_type.__name__}, got {params!r}"
        )
    return spec.name, params
