"""Free-space path guidance of the dense reward terms: detours round full rows, exact blocked cells."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import parking  # noqa: F401  (registers the envs)
from parking.distance_field import DistanceField
from parking.errors import ParkingConfigError
from parking.guidance import _clearance, _tree_lengths, grid_dijkstra

HOLD = np.array([0.0, 0.0, 1.0, -1.0], dtype=np.float32)  # full brake: the ego stays where it was placed
# Slot 22 sits in the lower half of the middle double row (entered from y < 20); slots 30-44 are the upper
# half (y 25-30). The ego waits in the upper aisle straight above slot 22, 15 m from its centre.
TARGET, EGO = 22, (25.0, 37.5)
UPPER_HALF_ROW = list(range(30, 45))


def _free_cells(polys, width, height, nx, ny, res, clearance):
    """The route's free cells, as PathGuide takes them: clearance to every wall and car at least ``clearance``."""
    return _clearance(polys, width, height, nx, ny, res, clearance) >= clearance**2


def _guided(guidance: str = "free_space_path") -> gym.Env:
    return gym.make("parking/Perpendicular-v0", observation_mode="ego_frame", overrides={"reward.guidance": guidance})


def _bearing_deg(env: gym.Env) -> tuple[float, float]:
    dist, ax, ay = env.unwrapped._guide.query(*EGO)
    return dist, math.degrees(math.atan2(ay - EGO[1], ax - EGO[0]))


def test_empty_row_path_is_the_straight_line():
    env = _guided()
    env.reset(seed=0, options={"target_index": TARGET, "npv_slots": [], "ego_pose": (*EGO, -math.pi / 2)})
    dist, bearing = _bearing_deg(env)
    assert dist == pytest.approx(15.0, abs=0.5)
    assert bearing == pytest.approx(-90.0, abs=10.0)


def test_full_row_forces_a_detour_and_the_heading_term_follows_it():
    options = {"target_index": TARGET, "npv_slots": UPPER_HALF_ROW, "ego_pose": (*EGO, 0.0)}  # facing east
    env = _guided()
    env.reset(seed=0, options=options)
    dist, bearing = _bearing_deg(env)
    # Round the east end of the row (x > 43.75) and back west along the empty lower half: ~48 m, not 15.
    assert 44.0 < dist < 52.0
    assert -60.0 < bearing < 0.0  # east-south-east, towards the row's end, not south through the cars
    guided = env.step(HOLD)[4]["reward_components"]
    plain = _guided("line_of_sight")
    plain.reset(seed=0, options=options)
    straight = plain.step(HOLD)[4]["reward_components"]
    assert straight["heading"] == pytest.approx(-0.1 * 90 / 180, abs=2e-3)  # the thesis: 90° off the target
    assert guided["heading"] == pytest.approx(-0.1 * abs(bearing) / 180, abs=2e-3)
    assert guided["distance"] < straight["distance"]  # the detour is the longer way


@pytest.mark.parametrize("layout", ["Perpendicular", "Skewed", "Parallel"])
def test_blocked_cells_match_the_exact_clearance_field(layout):
    env = gym.make(f"parking/{layout}-v0", observation_mode="ego_frame")
    geometry = env.unwrapped.geometry
    res, clearance = 0.5, 0.965
    nx, ny = math.ceil(geometry.width_m / res), math.ceil(geometry.height_m / res)
    for seed in range(5):
        env.reset(seed=seed, options={"n_npvs": 20 if layout != "Parallel" else 2})
        polys = env.unwrapped.npv_polygons
        exact = DistanceField(polys, geometry.width_m, geometry.height_m, res, cap_m=2.0).grid >= clearance
        fast = _free_cells(polys, geometry.width_m, geometry.height_m, nx, ny, res, clearance)
        assert (exact == fast).all()
        assert (~fast).sum() > (~_free_cells(polys[:0], geometry.width_m, geometry.height_m, nx, ny, res,
                                             clearance)).sum()  # the cars block cells beyond the walls'


def test_narrow_weight_takes_the_aisle_round_a_one_slot_gap():
    # The upper half row is full but for the slot back to back with the target: a one-slot gap, 0.57 m to
    # spare on each side of the car. The shortest route squeezes through it; the weighted one goes round.
    options = {"target_index": TARGET, "npv_slots": [s for s in UPPER_HALF_ROW if s != TARGET + 15],
               "ego_pose": (*EGO, 0.0)}
    routes = {}
    for weight in (0.0, 20.0):
        env = gym.make("parking/Perpendicular-v0", observation_mode="ego_frame",
                       overrides={"reward.guidance": "free_space_path", "reward.guidance_narrow_weight": weight})
        env.reset(seed=0, options=options)
        routes[weight] = _bearing_deg(env)
    assert routes[0.0][0] == pytest.approx(15.0, abs=0.5)
    assert routes[0.0][1] == pytest.approx(-90.0, abs=10.0)
    assert 44.0 < routes[20.0][0] < 52.0  # metres along the detour, as round the full row, not its cost
    assert -60.0 < routes[20.0][1] < 0.0


def test_route_lengths_along_the_tree_equal_dijkstra_lengths():
    env = gym.make("parking/Perpendicular-v0", observation_mode="ego_frame")
    env.reset(seed=3, options={"n_npvs": 20})
    polys = env.unwrapped.npv_polygons
    free = _free_cells(polys, 50.0, 50.0, 100, 100, 0.5, 0.965)
    dist, pred = grid_dijkstra(free, (50, 45), 0.5)
    reachable = np.isfinite(dist)
    assert reachable.sum() > 5000
    assert _tree_lengths(pred, 100, 100, 0.5)[reachable] == pytest.approx(dist[reachable], abs=1e-9)


def test_bad_narrow_margin_is_refused():
    with pytest.raises(ParkingConfigError, match="guidance_narrow_margin_m must be > 0"):
        gym.make("parking/Perpendicular-v0", overrides={"reward.guidance_narrow_margin_m": 0.0})


def test_unknown_guidance_is_refused():
    with pytest.raises(ParkingConfigError, match="reward.guidance must be 'line_of_sight' or 'free_space_path'"):
        _guided("shortest")


def test_path_ahead_observation_gives_the_route_in_the_ego_frame():
    env = gym.make("parking/Perpendicular-v0", observation_mode="ego_frame", overrides={"obs.path_ahead": True})
    assert env.observation_space.shape == (5 * (70 + 3),)
    options = {"target_index": TARGET, "npv_slots": UPPER_HALF_ROW, "ego_pose": (*EGO, math.pi / 2)}  # facing north
    obs, _ = env.reset(seed=0, options=options)
    ahead_x, ahead_y, length = obs[-3:]
    # The route leads east-south-east: behind-right of a car facing north, so x < 0 (behind), y < 0 (right).
    dist, bearing = _bearing_deg(env)
    rel = math.radians(bearing) - math.pi / 2
    hop = math.dist(EGO, env.unwrapped._guide.query(*EGO)[1:])
    assert (ahead_x, ahead_y) == pytest.approx((hop * math.cos(rel) / 2.5, hop * math.sin(rel) / 2.5), abs=1e-5)
    assert ahead_x < 0 and ahead_y < 0
    assert length == pytest.approx(dist / 50.0, abs=1e-6)
    assert env.unwrapped.config.reward.guidance == "line_of_sight"  # the reward is still the thesis's
    check_env(env.unwrapped)
