"""The SUMO side of the highway: one libsumo simulation of the loop, its geometry and the traffic in it.

libsumo holds one simulation per process and a second ``libsumo.start`` silently replaces the first
(shared/notes/sumo-libsumo-facts.md), so this module refuses a second live simulation in one process:
parallel environments belong in subprocesses (SB3 ``SubprocVecEnv``).
"""

from __future__ import annotations

from dataclasses import dataclass

import libsumo
import numpy as np
from libsumo import _libsumo as fast
from traci.constants import REMOVE_VAPORIZED

from toolkit.errors import ToolkitError
from toolkit.highway.config import HighwayConfig

# ``fast`` holds the SWIG functions under libsumo's Python layer, which adds one call per getter and a
# step-listener pass per simulationStep: reading 20 vehicles took 44 µs through it and 29 µs directly
# (measured here). The hot paths (env step, executor, observation) call ``fast``; the rest uses libsumo.

EGO_ID = "ego"
NPV_TYPE = "npv"
EGO_TYPE = "ego"
_ROUTE_OF_EDGE = {"east": "loop_east", "west": "loop_west"}

_owner: object | None = None  # the live simulation of this process, if any


class SimulationError(RuntimeError):
    """SUMO failed inside an episode (reported by the caller, who goes on with the next episode)."""


@dataclass(frozen=True)
class LoopGeometry:
    """Maps SUMO (road id, lane position) to a loop coordinate s in [0, length) and back."""

    offsets: dict[str, float]
    edge_lengths: dict[str, float]
    length: float

    def s(self, road_id: str, lane_pos: float) -> float:
        return self.offsets[road_id] + lane_pos

    def locate(self, s: float) -> tuple[str, float]:
        """Return the plain edge and lane position at loop coordinate s (internal lanes are skipped)."""
        s %= self.length
        for edge in ("east", "west"):
            start = self.offsets[edge]
            if start <= s < start + self.edge_lengths[edge]:
                return edge, s - start
        return "east", 0.0  # s fell on a 0.1 m junction lane: start of the next edge is as good

    def wrap(self, ds: float | np.ndarray) -> float | np.ndarray:
        """Signed shortest distance along the loop: correct across the seam between laps."""
        half = self.length / 2
        return (ds + half) % self.length - half


def sumo_args(config: HighwayConfig, seed: int) -> list[str]:
    """SUMO options; the set measured to work together in shared/notes/sumo-libsumo-facts.md."""
    for path in (config.net_file, *config.additional_files):
        if not path.is_file():
            raise ToolkitError(f"SUMO input file not found: {path} (rebuild with python sumo_nets/build_highway.py)")
    return [
        "-n", str(config.net_file),
        "-a", ",".join(str(p) for p in config.additional_files),
        "--step-length", str(config.step_length),
        "--seed", str(seed),
        "--time-to-teleport", "-1",
        "--collision.action", "warn",
        "--collision.check-junctions", "true",
        "--collision.mingap-factor", "0",
        "--lanechange.duration", str(config.ego.lane_change_duration),
        "--insertion-checks", "none",
        "--save-state.precision", "17",  # decimals: the adversarial scene's saveState restores exact doubles
        "--no-step-log", "true",
        "--no-warnings", "true",
    ]


class HighwaySimulation:
    """A libsumo simulation of the loop with the ego and its NPVs; one per process."""

    def __init__(self, config: HighwayConfig) -> None:
        self.config = config
        self.geometry: LoopGeometry | None = None
        self.npv_ids: list[str] = []
        self._running = False

    def start(self, seed: int) -> None:
        """Begin an episode: start SUMO once, later only clear the vehicles out.

        Clearing takes ~1 ms against ~8 ms for ``libsumo.load`` (measured here) and resets dominate
        short early-training episodes. It is deterministic because nothing in this SUMO setup draws
        random numbers (speedDev 0, IDM without dawdling, LC2013 with lcSigma 0, speed factors set
        explicitly): the traffic is a function of the placements the env draws from the episode seed.
        ``seed`` seeds SUMO itself when it starts.
        """
        global _owner
        if _owner is not None and _owner is not self:
            raise RuntimeError(
                "libsumo runs one simulation per process and another highway env is open in this one; "
                "run parallel envs in subprocesses (stable_baselines3 SubprocVecEnv)"
            )
        try:
            if self._running:
                for vid in fast.vehicle_getIDList():
                    fast.vehicle_remove(vid, REMOVE_VAPORIZED)
                fast.simulation_step(0.0)  # frees the removed vehicles' ids
            else:
                libsumo.start(["sumo", *sumo_args(self.config, seed)])
                self._running = True
                self.geometry = _read_geometry()
                for edge in ("east", "west"):
                    for index, speed in enumerate(self.config.traffic.lane_speeds):
                        libsumo.lane.setMaxSpeed(f"{edge}_{index}", speed)
                libsumo.vehicletype.setEmergencyDecel("npv", self.config.traffic.npv_emergency_decel)
        except libsumo.TraCIException as exc:
            raise SimulationError(f"SUMO failed to start an episode: {exc}") from exc
        _owner = self

    def add_vehicle(self, vid: str, vtype: str, s: float, lane: int, speed: float) -> None:
        assert self.geometry is not None
        edge, pos = self.geometry.locate(s)
        libsumo.vehicle.add(
            vid, _ROUTE_OF_EDGE[edge], typeID=vtype, departLane=str(lane), departPos=f"{pos:.3f}",
            departSpeed=f"{speed:.3f}",
        )

    def step(self) -> None:
        try:
            fast.simulation_step(0.0)
        except libsumo.TraCIException as exc:
            raise SimulationError(f"SUMO step failed: {exc}") from exc

    def close(self) -> None:
        global _owner
        if self._running:
            libsumo.close()
            self._running = False
        if _owner is self:
            _owner = None


def _read_geometry() -> LoopGeometry:
    """Walk the loop east -> junction -> west -> junction, reading lane lengths from the loaded net."""
    offsets: dict[str, float] = {}
    lengths: dict[str, float] = {}
    s = 0.0
    for edge in ("east", "west"):
        offsets[edge] = s
        lengths[edge] = libsumo.lane.getLength(f"{edge}_0")
        s += lengths[edge]
        via = next(link[4] for link in libsumo.lane.getLinks(f"{edge}_0") if link[4])
        junction = via.rsplit("_", 1)[0]
        offsets[junction] = s
        s += libsumo.lane.getLength(via)
    return LoopGeometry(offsets=offsets, edge_lengths=lengths, length=s)
