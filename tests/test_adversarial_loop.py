"""The adversarial cycle: phases alternate, the frozen side stays frozen, stop rules end phases, a killed phase
resumes, and the CLI refuses a victim of the other env."""

import hashlib
import json
import shutil
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest
import torch

from toolkit.adversarial.loop import Cycle, Side, StopOnRate, StopRule, phase_models, run_cycles
from toolkit.cli import main
from toolkit.errors import ToolkitError
from toolkit.highway.adversarial import ADVERSARY_REWARD_COMPONENTS
from toolkit.training import PPOConfig
from toolkit.training.trainer import load_model

VICTIM = Path("results/highway/rightmost_assist/standard-maneuver/seed0/model.zip")
TINY = PPOConfig(rollout_steps=256, batch_size=128, n_epochs=1)


def tiny_cycle(cycles: int = 1, victim_stop: StopRule | None = None) -> Cycle:
    adversary = Side("adversary_0", TINY, 256, None, ADVERSARY_REWARD_COMPONENTS,
                     {"victim_collided": "victim_collided"})
    victim = Side("victim", TINY, 256, victim_stop)
    return Cycle("toolkit/AdversarialHighway-v0", {}, victim, adversary, cycles=cycles, n_envs=1, in_process=True)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_cycle_alternates_phases_and_the_frozen_side_stays_frozen(tmp_path):
    victim = tmp_path / "victim.zip"
    shutil.copy(VICTIM, victim)
    before = digest(victim)
    params = {k: v.clone() for k, v in load_model(victim).policy.state_dict().items()}
    phases = run_cycles(tiny_cycle(cycles=2), victim, tmp_path / "run", progress=False)
    assert [(p.cycle, p.learner) for p in phases] == [(1, "adversary_0"), (1, "victim"), (2, "adversary_0"),
                                                      (2, "victim")]
    assert digest(victim) == before  # phase 1 read the victim, never wrote it
    assert all(torch.equal(params[k], v) for k, v in load_model(victim).policy.state_dict().items())
    record = json.loads((tmp_path / "run" / "cycle1" / "victim" / "phase.json").read_text())
    assert record["from_model"] == str(victim) and record["frozen"] == {"adversary_0": phases[0].model}
    record = json.loads((tmp_path / "run" / "cycle2" / "adversary" / "phase.json").read_text())
    assert record["frozen"] == {"victim": phases[1].model}  # cycle 2 attacks the hardened victim
    assert [p.model for p in phase_models(tmp_path / "run")] == [p.model for p in phases]
    fine_tuned = load_model(phases[1].model).policy.state_dict()
    assert any(not torch.equal(params[k], v) for k, v in fine_tuned.items())  # phase 2 did train V

    # a rerun trains nothing: every phase has its phase.json
    stamps = [Path(p.model).stat().st_mtime for p in phases]
    assert run_cycles(tiny_cycle(cycles=2), victim, tmp_path / "run", progress=False) == phases
    assert [Path(p.model).stat().st_mtime for p in phases] == stamps


def test_a_killed_phase_resumes_from_its_checkpoint(tmp_path):
    cycle = tiny_cycle()
    run_cycles(cycle, VICTIM, tmp_path, progress=False)
    adversary = tmp_path / "cycle1" / "adversary"
    for name in ("phase.json", "model.zip"):  # killed before the phase finished
        (adversary / name).unlink()
    (tmp_path / "cycle1" / "victim" / "phase.json").unlink()
    longer = replace(cycle, adversary=replace(cycle.adversary, timesteps=512))
    phases = run_cycles(longer, VICTIM, tmp_path, resume=True, progress=False)
    assert phases[0].timesteps == 512 and load_model(phases[0].model).num_timesteps == 512
    log = (adversary / "training_episodes.csv").read_text().splitlines()[1:]
    steps = [int(float(line.split(",")[0])) for line in log]
    assert steps == sorted(steps)


def test_a_stop_rule_ends_a_phase_once_it_holds_over_its_window():
    rule = StopRule("collision", 0.5, window=4, above=False)
    stop = StopOnRate(rule)

    def run(outcomes):
        keep_going = []
        for collided in outcomes:
            stop.locals = {"infos": [{"collision": collided}, {}], "dones": [True, False]}
            keep_going.append(stop._on_step())
            if not keep_going[-1]:
                break
        return keep_going

    assert run([True] * 6 + [False] * 3) == [True] * 7 + [False]  # 2 of the last 4 collided: 0.5
    assert stop.met and stop.rate == 0.5 and not stop.met_in_first_window
    stop = StopOnRate(rule)
    assert run([False] * 6) == [True] * 3 + [False]
    assert stop.met_in_first_window  # robust from the start: Fig. 5.4's check
    with pytest.raises(ToolkitError, match="rate in"):
        StopRule("collision", 1.5)


def test_the_cli_refuses_a_victim_of_the_other_env(tmp_path, capsys):
    parking = tmp_path / "parking"
    assert main(["parking", "--timesteps", "1024", "--net", "16,16", "--n-envs", "2", "--eval-episodes", "0",
                 "--out", str(parking), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["adversarial", "highway", "--victim", str(parking / "seed0" / "model.zip"), "--out",
                 str(tmp_path / "adv")]) == 2
    err = capsys.readouterr().err.strip()
    assert "does not fit this environment" in err and len(err.splitlines()) == 1


def test_the_cli_runs_a_tiny_table_5_1_and_its_report(tmp_path, capsys):
    out = tmp_path / "adv"
    args = ["adversarial", "highway", "--victim", str(VICTIM), "--adversary-timesteps", "256", "--victim-timesteps",
            "256", "--ppo", '{"rollout_steps": 256, "batch_size": 128, "n_epochs": 1}', "--eval-episodes", "2",
            "--n-envs", "1", "--no-progress"]
    assert main([*args, "--out", str(out)]) == 0
    table = (out / "table.md").read_text()
    for row in ("| Baseline |", "| Baseline vs A |", "| Re-trained vs A |", "| Re-trained |", "A hit an NPV"):
        assert row in table
    assert "2 episodes per seed × 1 seed" in table
    rows = pd.read_csv(out / "seed0" / "eval" / "baseline-vs-a" / "chunk000" / "episodes.csv")
    assert len(rows) == 2 and {"adversary_cut_ins", "adversary_time_ahead_s"} <= set(rows.columns)
    assert json.loads((out / "run.json").read_text())["settings"]["adversary_timesteps"] == 256
    capsys.readouterr()
    assert main([*args, "--victim-timesteps", "512", "--out", str(out)]) == 2  # the last value wins
    assert "victim_timesteps: 256 -> 512" in capsys.readouterr().err
    assert main(["report", "adversarial", "--results", str(out), "--out", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "avoidability.md").is_file()
    assert (tmp_path / "report" / "table_5_1.md").read_text() == table  # regenerated from the episodes
    assert (tmp_path / "report" / "figures" / "space_time_seed1000000.png").stat().st_size > 0
