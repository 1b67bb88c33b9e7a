"""Reeds-Shepp curves: every word ends at its goal, the numpy and scalar forms agree, known analytic lengths,
and the shortest lengths match the maintained ``rsplan`` package (a dev dependency; skipped without it)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from parking.planning.reeds_shepp import (
    candidates,
    sample,
    scalar_candidates,
    shortest_length,
    shortest_lengths,
    shortest_paths,
)

R = 5.07  # the ego's rear-axle turning radius: 2.928 m wheelbase / tan 30° (parking.config.VehicleConfig)


def _pairs(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    start = np.c_[rng.uniform(-10, 10, (n, 2)), rng.uniform(-math.pi, math.pi, n)]
    goal = np.c_[rng.uniform(-10, 10, (n, 2)), rng.uniform(-math.pi, math.pi, n)]
    return start, goal


def test_every_candidate_ends_exactly_at_the_goal_and_some_always_exists() -> None:
    start, goal = _pairs(200)
    for a, b in zip(start, goal, strict=True):
        paths = shortest_paths(tuple(a), tuple(b), R)
        assert paths, "the full word set connects every pair"
        for p in paths:
            end = sample(tuple(a), p, R, 0.1)[-1]
            assert math.hypot(end[0] - b[0], end[1] - b[1]) < 1e-6
            assert abs((end[2] - b[2] + math.pi) % (2 * math.pi) - math.pi) < 1e-6
        assert [p.length for p in paths] == sorted(p.length for p in paths)
        # shortest_paths verifies each word by its end pose: none of the analytic ones may be dropped
        assert len(paths) == len([w for w in scalar_candidates(*_rel(a, b)) if any(abs(v) > 1e-9 for v in w[1])])


def _rel(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    dx, dy = b[0] - a[0], b[1] - a[1]
    c, s = math.cos(a[2]), math.sin(a[2])
    return (c * dx + s * dy) / R, (-s * dx + c * dy) / R, (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi


def test_numpy_and_scalar_words_agree() -> None:
    start, goal = _pairs(300, seed=1)
    batch = shortest_lengths(start, goal, R)
    scalar = [shortest_length(tuple(a), tuple(b), R) for a, b in zip(start, goal, strict=True)]
    np.testing.assert_allclose(batch, scalar, atol=1e-9)
    lengths, _ = candidates(*np.array([_rel(a, b) for a, b in zip(start[:20], goal[:20], strict=True)]).T)
    assert lengths.shape == (44, 20)


@pytest.mark.parametrize("goal,expected", [
    ((7.0, 0.0, 0.0), 7.0),  # straight ahead
    ((-3.0, 0.0, 0.0), 3.0),  # straight back
    ((R * math.sin(1.0), R * (1 - math.cos(1.0)), 1.0), R * 1.0),  # one radian of full left lock
    ((0.0, 2.0 * R, math.pi), math.pi * R),  # a half circle (a U-turn at full lock)
])
def test_known_analytic_lengths(goal: tuple[float, float, float], expected: float) -> None:
    assert shortest_length((0.0, 0.0, 0.0), goal, R) == pytest.approx(expected, abs=1e-9)


def test_shortest_lengths_match_rsplan() -> None:
    planner = pytest.importorskip("rsplan.planner")
    start, goal = _pairs(300, seed=2)
    ours = shortest_lengths(start, goal, R)
    theirs = [min(p.total_length for p in planner._solve_path(tuple(a), tuple(b), R, 0.5))
              for a, b in zip(start, goal, strict=True)]
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
