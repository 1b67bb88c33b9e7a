"""The lot registry (parking.layouts.LAYOUTS): one object per lot, every name list a view of it."""

from __future__ import annotations

import gymnasium as gym
import pytest

import parking
from parking import config
from parking.env import ParkingEnv
from parking.layouts import LAYOUT_NAMES, LAYOUTS, Layout, build_geometry, layout, make_scenario

UNKNOWN = "unknown parking layout 'carpark'; valid options: perpendicular, skewed, parallel"


def test_the_registry_holds_the_three_carla_lots_in_table_4_13_order() -> None:
    assert tuple(LAYOUTS) == LAYOUT_NAMES == ("perpendicular", "skewed", "parallel")
    assert all(isinstance(lot, Layout) and lot.name == name for name, lot in LAYOUTS.items())


@pytest.mark.parametrize("refuse", [
    lambda: layout("carpark"),
    lambda: build_geometry("carpark"),
    lambda: config.default_rules("carpark"),
    lambda: config.check_layout_name("carpark"),
    lambda: parking.ParkingEnvConfig(layout="carpark"),
    lambda: ParkingEnv(layout="carpark"),
    lambda: make_scenario("carpark", 0),
])
def test_an_unknown_layout_is_refused_with_the_valid_names(refuse) -> None:
    with pytest.raises(parking.ParkingConfigError) as err:
        refuse()
    assert str(err.value) == UNKNOWN


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_every_registered_layout_builds_and_its_env_id_is_registered(name: str) -> None:
    lot = layout(name)
    geom = build_geometry(name)
    assert geom.name == name and geom.slots and geom.walls.shape[1:] == (4, 2)
    assert lot.env_id in gym.registry and gym.registry[lot.env_id].kwargs == {"layout": name}
    env = gym.make(lot.env_id)
    _, info = env.reset(seed=0)
    assert env.unwrapped.config.layout == name and env.unwrapped.rules == lot.rules
    assert lot.fixed_target is None or info["target_index"] == lot.fixed_target
    assert (info["spawn_side"] != 0) == lot.two_sided
    env.close()


def test_the_old_name_lists_are_views_of_the_registry() -> None:
    assert {name: lot.env_id for name, lot in LAYOUTS.items()} == parking.ENV_IDS
    assert parking.LAYOUT_NAMES is LAYOUT_NAMES and config.LAYOUT_NAMES is LAYOUT_NAMES
    assert all(config.default_rules(name) == lot.rules for name, lot in LAYOUTS.items())
    assert all(parking.resolve_layout(lot.env_id) == name for name, lot in LAYOUTS.items())
    with pytest.raises(AttributeError):
        config.NO_SUCH_NAME  # noqa: B018
