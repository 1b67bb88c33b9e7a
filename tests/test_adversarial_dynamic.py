"""§5.2.3's dynamic test and Fig. 5.5: the scripted car leaving a slot (it leaves, along the aisle, the same for a
seed, seen by V's lidar), ``toolkit adversarial dynamic`` writing its table (and refusing a bad victim), and
``toolkit report raft --figures`` drawing an episode of a tiny RAFT run.

Scripted scenes use the perpendicular lot's south row: target slot 7 at (25, 2.5) opening onto the aisle
y = 5-20 m; slot 22 at (25, 22.5) faces it across that aisle.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest
from pettingzoo.test import parallel_api_test
from PIL import Image

from parking.adversarial import VICTIM, AdversarialParkingEnv
from parking.adversarial.scripted import DONE, DRIVE, WAIT
from parking.geometry import polygons_overlap
from parking.lidar import Lidar
from toolkit.cli import main
from toolkit.experiments.adversarial_parking import COMMITTED_VICTIM

SCRIPTED = {"scripted_adversary": {}}
STAND = np.array([0.0, 0.0, 1.0, -1.0], dtype=np.float32)  # V brakes in its place
ACROSS = 22


def leaving(victim_pose=(40.0, 40.0, 0.0), **extra):
    return {"target_index": 7, "npv_slots": [6, 8], "ego_pose": victim_pose, "adversary_slot": ACROSS,
            "adversary_parked": "forward", "leave_delay_s": 0.0, "leave_direction": 1, **extra}


def stand(scene, decisions):
    """V stands for ``decisions`` decisions; A's poses after each."""
    poses = []
    for _ in range(decisions):
        scene.step({VICTIM: STAND})
        poses.append(scene.sim.other.pose)
    return poses


def test_the_scripted_car_backs_out_of_its_slot_and_drives_along_the_aisle():
    scene = AdversarialParkingEnv(SCRIPTED)
    assert scene.possible_agents == [VICTIM]  # A is part of the environment, not an agent
    _, infos = scene.reset(seed=0, options=leaving())
    slot = scene.geometry.slots[ACROSS]
    assert scene.sim.other.pose == pytest.approx((slot.cx, slot.cy, slot.yaw))  # parked nose-in
    assert infos[VICTIM]["adversary_phase"] == WAIT
    poses = stand(scene, 120)  # 24 s
    x, y, yaw = poses[-1]
    assert not polygons_overlap(scene.sim.other.corners(), slot.corners[None]).any()  # out of its slot
    assert 5.0 < y < 20.0 and x > slot.cx + 5.0  # in the aisle, moved along it (+x)
    assert abs(math.cos(yaw)) > 0.99  # heading along the aisle
    assert scene.script.phase in (DRIVE, DONE)
    assert not scene.sim.other_hit_environment and scene.agents  # touched nothing, V's episode goes on


def test_the_scripted_car_waits_its_delay_and_is_the_same_for_a_seed():
    scene = AdversarialParkingEnv(SCRIPTED)
    scene.reset(seed=0, options=leaving(leave_delay_s=2.0))
    start = scene.sim.other.pose
    assert stand(scene, 10)[-1] == pytest.approx(start)  # 2 s: still parked
    assert stand(scene, 10)[-1] != pytest.approx(start)
    runs = []
    for _ in range(2):
        scene = AdversarialParkingEnv(SCRIPTED)
        scene.reset(seed=5)
        runs.append((scene.script.slot.index, scene.script.delay_s, stand(scene, 60)))
    assert runs[0] == runs[1]
    scene.reset(seed=6)
    assert (scene.script.slot.index, scene.script.delay_s) != runs[0][:2]
    target = scene.victim_env.scenario.target_index
    assert scene.script.slot in scene.script.candidates(target, tuple(scene.victim_env.scenario.npv_slots))


def test_the_victims_lidar_sees_the_leaving_car():
    scene = AdversarialParkingEnv(SCRIPTED)
    scene.reset(seed=0, options=leaving(victim_pose=(25.0, 12.0, math.pi / 2)))  # V faces A's slot
    env = scene.victim_env
    for _ in range(3):
        pose = scene.sim.pose
        scan = env.lidar.scan(*pose)
        reference = Lidar(env.lidar.n_rays, env.lidar.range_m)
        reference.set_polygons(np.concatenate([env.geometry.walls, env.npv_polygons, scene.sim.other.corners()[None]]))
        assert np.allclose(scan, reference.scan(*pose), rtol=0, atol=1e-9)
        assert (scan < env.lidar.static.scan(*pose) - 0.5).any()  # rays stop at A
        stand(scene, 5)


def test_the_scripted_scene_passes_the_parallel_api_test():
    parallel_api_test(AdversarialParkingEnv(SCRIPTED), num_cycles=100)


def test_the_cli_runs_a_tiny_dynamic_test_and_writes_its_table(tmp_path, capsys):
    out = tmp_path / "dynamic"
    assert main(["adversarial", "dynamic", "--victim", f"pre-trained={COMMITTED_VICTIM}", str(COMMITTED_VICTIM),
                 "--episodes", "2", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    table = (out / "table.md").read_text()
    for row in ("| pre-trained | on | ", "| pre-trained | off | ", "| V1 | on | ", "| V1 | off | "):
        assert row in table
    aggregated = pd.read_csv(out / "aggregated.csv")
    assert set(aggregated["assist"]) == {"on", "off"} and set(aggregated["victim"]) == {"pre-trained", "V1"}
    assert {"success_pct", "collision_pct", "timeout_pct"} <= set(aggregated["metric"])
    assert set(aggregated["method"]) >= {"wilson"}
    rows = pd.read_csv(out / "victim0" / "eval" / "assist-off" / "chunk000" / "episodes.csv")
    assert len(rows) == 2 and list(rows["seed"]) == [1_000_000, 1_000_001]
    meta = json.loads((out / "run.json").read_text())
    assert meta["experiment"] == "adversarial-dynamic"
    assert meta["settings"]["scene"]["scripted_adversary"]["speed_mps"] == pytest.approx(1.39)
    # compacted as results/ keeps it: every victim's and assist mode's chunks in one parquet, none left
    from toolkit.evaluation.compact import compact_run, read_compacted_episodes

    assert "8 episodes from 4 chunks" in compact_run(out).summary()
    assert len(read_compacted_episodes(out)) == 8 and not list(out.glob("victim*/eval/*/chunk*"))


def test_the_cli_refuses_a_bad_victim_path_with_one_line(tmp_path, capsys):
    out = tmp_path / "dynamic"
    assert main(["adversarial", "dynamic", "--victim", str(tmp_path / "nope.zip"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "model file not found" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_report_raft_figures_draws_an_episode_of_a_tiny_run(tmp_path, capsys):
    results = tmp_path / "results"
    ppo = json.dumps({"rollout_steps": 256, "batch_size": 128, "n_epochs": 1})
    assert main(["adversarial", "parking", "--victim", str(COMMITTED_VICTIM), "--adversary-timesteps", "256",
                 "--victim-timesteps", "256", "--n-envs", "1", "--ppo", ppo, "--eval-episodes", "2",
                 "--static-episodes", "2", "--guard-episodes", "0", "--out", str(results / "raft"),
                 "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["report", "raft", "--results", str(results), "--figures"]) == 0
    printed = capsys.readouterr().out
    png, gif = results / "report" / "fig_5_5b_raft.png", results / "report" / "fig_5_5b_raft.gif"
    assert str(png) in printed and str(gif) in printed
    with Image.open(png) as image:
        assert image.format == "PNG" and image.size[0] > 300
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames > 1
    assert gif.stat().st_size < 2_000_000
    assert main(["report", "highway", "--results", str(results), "--figures"]) == 2
    assert "--figures is for" in capsys.readouterr().err
