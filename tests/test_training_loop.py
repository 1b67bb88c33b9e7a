"""The training loop's edges: Ctrl-C at any moment ends cleanly with every worker gone, checkpoints fall between
rollouts so a resumed run ends where an uninterrupted one does, defaults do not warn about themselves, and a log
gets plain progress lines, never a bar's carriage returns."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import toolkit.experiments.common as common
import toolkit.experiments.highway as highway_experiment
import toolkit.experiments.parking as parking_experiment
from toolkit.adversarial.loop import Cycle, Side, run_cycles
from toolkit.cli import main
from toolkit.highway.adversarial import ADVERSARY_REWARD_COMPONENTS
from toolkit.training import PPOConfig, train

REPO = Path(__file__).resolve().parents[1]
INTERRUPTED = "toolkit: interrupted; rerun the same command (with --resume for training) to continue"
TINY_PPO = {"rollout_steps": 512, "batch_size": 128, "n_epochs": 1, "net_arch": [16, 16]}
PARKING = ["parking", "--net", "16,16", "--n-envs", "2", "--ppo", json.dumps(TINY_PPO), "--eval-episodes", "0",
           "--no-progress"]
ROUNDING = "is not a whole number of rollouts"


def session_processes(session: int) -> list[tuple[int, str]]:
    """(pid, state) of the processes in ``session`` (from /proc: psutil is not a dependency)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:  # gone meanwhile
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (name) "; the name may hold spaces
        if int(fields[3]) == session:
            found.append((int(entry.name), fields[0]))
    return found


def test_ctrl_c_inside_a_rollout_ends_cleanly_with_exit_130_and_no_process_left(tmp_path):
    out = tmp_path / "run"
    ppo = {"rollout_steps": 256, "batch_size": 64, "n_epochs": 1, "net_arch": [16, 16]}
    command = [sys.executable, "-m", "toolkit.cli", "highway", "--timesteps", str(256 * 4096), "--n-envs", "2",
               "--ppo", json.dumps(ppo), "--eval-episodes", "0", "--out", str(out)]
    # its own session: the signal goes to its whole process group, as a terminal's Ctrl-C does
    # SIGINT at its default, as in a shell's foreground job: a suite started in the background (nohup, a CI
    # runner) has it ignored, and a child would inherit that and rightly never see the Ctrl-C
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 180
        log = out / "seed0" / "training_episodes.csv"  # its rows reach the file at a rollout's end: the next begins
        while not (log.is_file() and len(log.read_text().splitlines()) > 1):
            assert process.poll() is None and time.monotonic() < deadline, "the training never ended a rollout"
            time.sleep(0.05)
        time.sleep(0.3)  # past the update (milliseconds with these settings), into the env steps of the next rollout
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert lines[-1] == INTERRUPTED and sum(line.startswith("toolkit: interrupted") for line in lines) == 1, err
    assert all(line.startswith("toolkit: ") for line in lines), err  # nothing from the workers either
    # every env worker, and multiprocessing's helpers, exit with it (a zombie has exited: reaping it is its parent's,
    # here init's, business once the toolkit process is gone)
    deadline = time.monotonic() + 10
    while (alive := [p for p, state in session_processes(process.pid) if state != "Z"]) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert alive == []


def test_checkpoints_fall_between_rollouts_every_n_steps_rounded_to_whole_rollouts(tmp_path):
    ppo = PPOConfig(**{**TINY_PPO, "net_arch": (16, 16)})
    train("parking/Perpendicular-v0", {"observation_mode": "ego_frame"}, tmp_path, 3072, n_envs=2, ppo=ppo,
          checkpoint_every=768, keep_checkpoints=5, progress_bar=False, in_process=True)
    saved = sorted(int(p.name.split("_")[1]) for p in (tmp_path / "checkpoints").glob("ppo_*_steps.zip"))
    assert saved == [1024, 2048, 3072]  # 768 rounded up to two rollouts of 512


def killed_after_first_checkpoint(seed_dir: Path) -> None:
    """Leave ``seed_dir`` as a kill right after its first checkpoint would: no later checkpoint, no final model."""
    checkpoints = sorted((seed_dir / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.name.split("_")[1]))
    for later in checkpoints[1:]:
        later.unlink()
    for name in ("model.zip", "train.json"):
        (seed_dir / name).unlink(missing_ok=True)


def test_a_run_killed_after_its_first_checkpoint_resumes_to_the_uninterrupted_step_count(tmp_path):
    options = [*PARKING, "--timesteps", "2048", "--checkpoint-every", "768"]
    assert main([*options, "--out", str(tmp_path / "twin")]) == 0
    twin = json.loads((tmp_path / "twin" / "seed0" / "train.json").read_text())
    assert twin["timesteps"] == 2048
    out = tmp_path / "killed"
    assert main([*options, "--out", str(out)]) == 0
    killed_after_first_checkpoint(out / "seed0")
    assert main([*options, "--out", str(out), "--resume"]) == 0
    resumed = json.loads((out / "seed0" / "train.json").read_text())
    assert resumed["resumed_from"] == 1024  # the first checkpoint: two whole rollouts
    assert resumed["timesteps"] == twin["timesteps"]


def test_a_killed_adversarial_phase_resumes_to_the_uninterrupted_step_count(tmp_path):
    tiny = PPOConfig(rollout_steps=256, batch_size=128, n_epochs=1)
    adversary = Side("adversary_0", tiny, 768, None, ADVERSARY_REWARD_COMPONENTS,
                     {"victim_collided": "victim_collided"})
    cycle = Cycle("toolkit/AdversarialHighway-v0", {}, Side("victim", tiny, 0), adversary, n_envs=1, in_process=True)
    victim = REPO / "results/highway/rightmost_assist/standard-maneuver/seed0/model.zip"
    (twin,) = run_cycles(cycle, victim, tmp_path / "twin", progress=False, checkpoint_every=300)
    phase = tmp_path / "killed" / "cycle1" / "adversary"
    run_cycles(cycle, victim, tmp_path / "killed", progress=False, checkpoint_every=300)
    killed_after_first_checkpoint(phase)
    (phase / "phase.json").unlink()
    (resumed,) = run_cycles(cycle, victim, tmp_path / "killed", resume=True, progress=False, checkpoint_every=300)
    assert twin.timesteps == 768 and resumed.timesteps == twin.timesteps


@pytest.mark.parametrize("experiment, module, default", [
    ("highway", highway_experiment, "SCRATCH_TIMESTEPS"),
    ("parking", parking_experiment, "DEFAULT_TIMESTEPS"),
])
def test_a_default_budget_is_rounded_silently_and_recorded(experiment, module, default, tmp_path, monkeypatch,
                                                           capsys):
    monkeypatch.setattr(module, default, 1000)  # the default budget, not a whole number of 512-step rollouts
    options = ([experiment, "--n-envs", "1", "--ppo", json.dumps(TINY_PPO), "--eval-episodes", "0", "--no-progress"]
               if experiment == "highway" else PARKING)
    capsys.readouterr()
    assert main([*options, "--out", str(tmp_path)]) == 0
    assert ROUNDING not in capsys.readouterr().err
    recorded = json.loads((tmp_path / "seed0" / "train.json").read_text())
    assert (recorded["requested_timesteps"], recorded["timesteps"]) == (1000, 1024)


def test_an_explicit_budget_is_rounded_with_a_warning(tmp_path, capsys):
    capsys.readouterr()
    assert main([*PARKING, "--timesteps", "1000", "--out", str(tmp_path)]) == 0
    assert "1000 timesteps is not a whole number of rollouts of 512 steps: training 1024" in capsys.readouterr().err


def test_an_evaluation_logs_plain_progress_lines_when_stderr_is_not_a_terminal(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(common, "EVAL_CHUNK", 2)  # 2 jobs of 2 episodes
    monkeypatch.setattr(highway_experiment, "EVAL_CHUNK", 2)
    model = REPO / "results/highway/standard-maneuver/seed0/model.zip"
    capsys.readouterr()
    assert main(["highway", "--model", str(model), "--eval-episodes", "4", "--n-envs", "2",
                 "--out", str(tmp_path / "run")]) == 0  # capsys: stderr is not a terminal, as in a log
    err = capsys.readouterr().err
    assert "\r" not in err
    progress = [line for line in err.splitlines() if line.startswith("toolkit: evaluating: ")]
    assert [line.split(": ")[2].split(" (")[0] for line in progress] == ["1/2 jobs", "2/2 jobs"]
    assert "(100%)" in progress[-1] and "ETA" in progress[-1]


def test_checkpoint_every_is_an_option_refused_when_not_positive(tmp_path, capsys):
    capsys.readouterr()
    assert main(["highway", "--checkpoint-every", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "toolkit: error: --checkpoint-every must be at least 1 step, got 0"
    help_text = subprocess.run([sys.executable, "-m", "toolkit.cli", "highway", "--help"], cwd=REPO,
                               capture_output=True, text=True).stdout
    assert "--checkpoint-every N" in " ".join(help_text.split()) and "(default: 20000)" in help_text
