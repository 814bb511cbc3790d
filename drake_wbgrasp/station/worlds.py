"""The registry of worlds: each world config's station factory.

`station_factory(scenario.world)` is the factory the grasp diagram uses by
default; a caller (a test, a notebook) may pass any other factory of the
same signature (`station.StationFactory`) to `trial.diagram.build_grasp_diagram`
or `trial.runner.TrialRunner`.
"""

from __future__ import annotations

from drake_wbgrasp.scenario.world import Hydroelastic, Kinematic
from drake_wbgrasp.station.hydroelastic import make_hydroelastic_station
from drake_wbgrasp.station.interface import StationFactory
from drake_wbgrasp.station.kinematic import make_kinematic_station

#: World config type -> its station factory.
WORLDS: dict[type, StationFactory] = {
    Hydroelastic: make_hydroelastic_station,
    Kinematic: make_kinematic_station,
}


def station_factory(world) -> StationFactory:
    """The station factory of a world config.

    Raises:
        ValueError: a config of no registered world.
    """
    factory = WORLDS.get(type(world))
    if factory is None:
        names = ", ".join(f"!{cls.__name__}" for cls in WORLDS)
        raise ValueError(f"world: {type(world).__name__}: must be one of {names}")
    return factory
