"""Classical planning baseline for the parking envs: Hybrid A* with Reeds-Shepp goal shots (thesis §4.1)."""

from parking.planning.hybrid_astar import (
    HybridAStarConfig,
    HybridAStarPlanner,
    PathFollower,
    PlannedPath,
    PlannerPolicy,
    Scene,
    follow_plan,
    plan_and_park,
)

__all__ = ["HybridAStarConfig", "HybridAStarPlanner", "PathFollower", "PlannedPath", "PlannerPolicy", "Scene",
           "follow_plan", "plan_and_park"]
