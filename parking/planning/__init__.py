"""Classical planning baseline for the parking envs: Hybrid A* with a Reeds-Shepp goal shot (thesis §4.1)."""

from parking.planning.hybrid_astar import (
    HybridAStarConfig,
    HybridAStarPlanner,
    PlannedPath,
    follow_plan,
    plan_and_park,
)

__all__ = ["HybridAStarConfig", "HybridAStarPlanner", "PlannedPath", "follow_plan", "plan_and_park"]
