"""Rebuild the highway loop network with the netconvert of the `eclipse-sumo` wheel.

Geometry (a stadium, travelled counter-clockwise, so SUMO's lane 0 is the outer, rightmost lane):
two straights of ``STRAIGHT_M`` joined by two semicircles of radius ``RADIUS_M`` (centre line of the
road). Node ``south`` sits in the middle of the lower straight, ``north`` in the middle of the upper one;
edge ``east`` runs south -> north through the right-hand bend, edge ``west`` north -> south through the
left-hand bend. Loop length = 2·STRAIGHT_M + 2π·RADIUS_M ≈ 4113 m: a 60 s episode at 36 m/s covers
2160 m, and traffic placed in a 400 m window around the ego cannot be lapped within an episode
(relative speed ≤ 16 m/s · 60 s = 960 m < 4113 − 400 m). Vehicles circulate on routes that repeat the
two edges, so nobody ever leaves the network.

Usage: ``python sumo_nets/build_highway.py`` (writes highway.nod.xml, highway.edg.xml, highway.net.xml).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
STRAIGHT_M = 800.0
RADIUS_M = 400.0
LANES = 3  # thesis §3.1.1: a 3-lane highway
LANE_WIDTH_M = 3.2  # SUMO default lane width
SPEED_LIMIT_MPS = 36.0  # thesis §3.1.1: maximum allowed speed 130 km/h
ARC_POINTS = 65  # shape points per semicircle (notes: 65 points give a smooth ring)


def _half_loop(sign: float) -> list[tuple[float, float]]:
    """Shape of one edge: half straight, semicircle, half straight; sign=+1 east bend, -1 west bend."""
    half = STRAIGHT_M / 2
    cx = sign * half
    start_angle = -math.pi / 2 if sign > 0 else math.pi / 2
    pts = [(0.0, -sign * RADIUS_M)]
    for k in range(ARC_POINTS):
        a = start_angle + math.pi * k / (ARC_POINTS - 1)
        pts.append((cx + RADIUS_M * math.cos(a), RADIUS_M * math.sin(a)))
    pts.append((0.0, sign * RADIUS_M))
    return pts


def write_sources() -> None:
    (HERE / "highway.nod.xml").write_text(
        "<nodes>\n"
        f'    <node id="south" x="0.00" y="{-RADIUS_M:.2f}" type="priority"/>\n'
        f'    <node id="north" x="0.00" y="{RADIUS_M:.2f}" type="priority"/>\n'
        "</nodes>\n"
    )
    edges = []
    for eid, frm, to, sign in (("east", "south", "north", 1.0), ("west", "north", "south", -1.0)):
        shape = " ".join(f"{x:.2f},{y:.2f}" for x, y in _half_loop(sign))
        edges.append(
            f'    <edge id="{eid}" from="{frm}" to="{to}" numLanes="{LANES}" speed="{SPEED_LIMIT_MPS}" '
            f'width="{LANE_WIDTH_M}" shape="{shape}"/>'
        )
    (HERE / "highway.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")


def netconvert_binary() -> str:
    import sumo  # the eclipse-sumo wheel

    return str(Path(sumo.SUMO_HOME) / "bin" / "netconvert")


def build() -> Path:
    write_sources()
    out = HERE / "highway.net.xml"
    cmd = [
        netconvert_binary(),
        "--node-files", "highway.nod.xml",
        "--edge-files", "highway.edg.xml",
        "--output-file", out.name,
        "--no-turnarounds", "true",
        "--offset.disable-normalization", "true",
        "--no-warnings", "true",
    ]
    subprocess.run(cmd, check=True, cwd=HERE)  # relative paths keep the net header portable
    return out


if __name__ == "__main__":
    print(build(), file=sys.stderr)
