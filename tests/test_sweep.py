"""``toolkit sweep``: a tiny grid locally and on Ray, resume, crash retries, a resumable search, refused files.

Every trial is a tiny parking training (one 256-step rollout of a 16x16 MLP, two evaluation episodes), so the
whole file runs in a few minutes on a busy 2-core machine.
"""

import json
import os
import shlex
import textwrap
import time

import pandas as pd
import pytest

from toolkit.cli import main
from toolkit.sweep import LocalBackend, load_spec, run_grid
from toolkit.sweep.trials import MARKER, grid_trials, run_trial

TINY = """
command = "parking"
timesteps = 256
net = "16,16"
n-envs = 1
eval-episodes = 2
ppo = {rollout_steps = 256, batch_size = 64, n_epochs = 1}
"""


def write(tmp_path, body, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


def assert_commands_recorded(out):
    """Each trial's run.json names the trial's own command, not the worker process's argv (a Ray worker's)."""
    for marker in out.glob(f"trials/*/{MARKER}"):
        argv = json.loads(marker.read_text())["argv"]
        assert json.loads((marker.parent / "run.json").read_text())["command"] == shlex.join(["toolkit", *argv])


def grid_file(tmp_path, seeds="[0, 1]", name="grid"):
    return write(tmp_path, f'[sweep]\nname = "{name}"\nout = "{tmp_path / name}"\nretries = 1\n'
                 f"[[grid]]{TINY}seed = {seeds}\n", f"{name}.toml")


def test_a_tiny_grid_writes_each_run_folder_and_the_gathered_tables_and_a_rerun_skips_or_resumes(tmp_path, capsys):
    spec_file = grid_file(tmp_path)
    assert main(["sweep", str(spec_file), "--workers", "2"]) == 0
    out = tmp_path / "grid"
    for seed in (0, 1):
        run = out / "trials" / f"parking_seed={seed}"
        assert (run / f"seed{seed}" / "model.zip").is_file() and (run / "aggregated.csv").is_file()
        assert json.loads((run / MARKER).read_text())["status"] == "ok"
    episodes = pd.read_csv(out / "episodes.csv")
    assert len(episodes) == 4 and sorted(episodes["training_seed"].unique()) == [0, 1]
    aggregated = pd.read_csv(out / "aggregated.csv")
    assert {"episodes", "seeds"} <= set(aggregated["level"])  # CIs over episodes and over the two seeds
    assert (aggregated.query("level == 'seeds' and metric == 'success_pct'")["n"] == 2).all()
    state = json.loads((out / "sweep.json").read_text())["trials"]
    assert {t["status"] for t in state.values()} == {"ok"}
    printed = capsys.readouterr().out
    assert "parking_seed=0  ok" in printed and "2/2 trials succeeded" in printed
    assert_commands_recorded(out)

    model = out / "trials" / "parking_seed=0" / "seed0" / "model.zip"
    mtime = model.stat().st_mtime
    assert main(["sweep", str(spec_file)]) == 0  # finished trials are skipped
    assert "skipped" in capsys.readouterr().out and model.stat().st_mtime == mtime

    (out / "trials" / "parking_seed=0" / MARKER).unlink()  # as if killed before its end: resumed, not redone
    assert main(["sweep", str(spec_file)]) == 0
    log = (out / "logs" / "parking_seed=0.log").read_text().splitlines()
    assert "--resume" in [line for line in log if line.startswith("== ")][-1]
    assert model.stat().st_mtime == mtime  # its training was found finished, nothing trained again
    assert len(pd.read_csv(out / "episodes.csv")) == 4


def test_the_same_grid_on_ray_gives_the_same_tables(tmp_path):
    ray = pytest.importorskip("ray")
    from toolkit.sweep import RayBackend

    local, remote = grid_file(tmp_path, name="local"), grid_file(tmp_path, name="onray")
    run_grid(load_spec(local), LocalBackend(2), retries=0)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcomes = run_grid(load_spec(remote), RayBackend(), retries=0)
    finally:
        ray.shutdown()
    assert {o.status for o in outcomes.values()} == {"ok"}
    a, b = (pd.read_csv(tmp_path / n / "aggregated.csv") for n in ("local", "onray"))
    pd.testing.assert_frame_equal(a, b)  # same seeds, same code path: the same numbers
    assert_commands_recorded(tmp_path / "onray")


def crash_some(trial, attempt):
    """seed 1 always raises; seed 2's first process dies outright; seed 0 runs as usual."""
    if trial.name.endswith("seed=1"):
        raise RuntimeError("boom")
    if trial.name.endswith("seed=2") and attempt == 1:
        os._exit(3)
    return run_trial(trial, attempt)


def test_a_crashing_trial_is_retried_then_reported_and_the_others_go_on(tmp_path, capsys):
    spec = load_spec(grid_file(tmp_path, seeds="[0, 1, 2]"))
    outcomes = run_grid(spec, LocalBackend(2), retries=1, fn=crash_some)
    assert outcomes["parking_seed=0"].status == "ok" and outcomes["parking_seed=0"].attempts == 1
    assert outcomes["parking_seed=1"].status == "crashed" and outcomes["parking_seed=1"].attempts == 2
    assert "boom" in outcomes["parking_seed=1"].message
    assert outcomes["parking_seed=2"].status == "ok" and outcomes["parking_seed=2"].attempts == 2
    printed = capsys.readouterr().out
    assert "parking_seed=1: retrying" in printed and "2/3 trials succeeded" in printed
    state = json.loads((spec.out / "sweep.json").read_text())["trials"]
    assert state["parking_seed=1"]["status"] == "crashed"
    assert sorted(pd.read_csv(spec.out / "episodes.csv")["training_seed"].unique()) == [0, 2]


def test_a_tiny_search_stores_its_study_and_resumes_it(tmp_path, capsys):
    optuna = pytest.importorskip("optuna")
    spec_file = write(tmp_path, f"""
        [sweep]
        name = "tiny-search"
        out = "{tmp_path / 'search'}"
        [search]{TINY.replace('timesteps = 256', 'timesteps = 512')}
        metric = "return"
        direction = "maximize"
        stages = 2
        stage-episodes = 1
        startup-trials = 1
        sampler-seed = 0
        [search.params]
        "ppo.learning_rate" = {{low = 1e-4, high = 1e-2, log = true}}
        "ppo.n_epochs" = {{low = 1, high = 2}}
        """)
    assert main(["sweep", str(spec_file), "--search", "2"]) == 0
    db = tmp_path / "search" / "study.db"
    study = optuna.load_study(study_name="tiny-search", storage=f"sqlite:///{db}")
    assert len(study.trials) == 2
    assert {t.state.name for t in study.trials} <= {"COMPLETE", "PRUNED"}
    first = study.trials[0]
    assert len(first.intermediate_values) == 1  # the stage after 256 steps, reported to the pruner
    run = tmp_path / "search" / "trials" / first.user_attrs["folder"]
    train = json.loads(next(run.glob("seed*/train.json")).read_text())
    assert train["resumed_from"] == 256 and train["timesteps"] == 512  # stage 2 continued stage 1's checkpoint
    marker = (run / MARKER).stat().st_mtime

    assert main(["sweep", str(spec_file), "--search", "3"]) == 0  # the same study, one trial more
    study = optuna.load_study(study_name="tiny-search", storage=f"sqlite:///{db}")
    assert len(study.trials) == 3 and (run / MARKER).stat().st_mtime == marker
    assert (tmp_path / "search" / "search.csv").is_file()
    assert "best: trial" in capsys.readouterr().out


@pytest.mark.filterwarnings("ignore::UserWarning")  # optuna's ExperimentalWarning is one
def test_a_trial_left_running_by_a_dead_process_is_requeued_into_its_folder(tmp_path, monkeypatch):
    pytest.importorskip("optuna")
    from toolkit.sweep import search

    monkeypatch.setattr(search, "HEARTBEAT_S", 1)
    monkeypatch.setattr(search, "GRACE_S", 2)
    spec = load_spec(write(tmp_path, f"""
        [sweep]
        name = "dead"
        out = "{tmp_path / 'dead'}"
        [search]{TINY}
        metric = "success"
        [search.params]
        "ppo.learning_rate" = {{low = 1e-4, high = 1e-2, log = true}}
        """))
    storage, study = search.open_study(spec, search.study_url(spec, None), retries=1)
    dead = study.ask()  # as a killed `toolkit sweep` leaves it: running, its heartbeat stopped
    dead.suggest_float("ppo.learning_rate", 1e-4, 1e-2, log=True)
    dead.set_user_attr(search.FOLDER_ATTR, "trial-0000")
    storage.record_heartbeat(dead._trial_id)
    time.sleep(3)
    study = search.run_search(spec, 1, LocalBackend(1), workers=1, retries=1)
    states = [(t.state.name, t.user_attrs.get("folder"), t.params) for t in study.trials]
    assert [s[0] for s in states] == ["FAIL", "COMPLETE"]  # no new trial: the dead one again, in its folder
    assert states[0][1:] == states[1][1:]
    assert (tmp_path / "dead" / "trials" / "trial-0000" / MARKER).is_file()


def test_a_trial_inside_the_sweeps_directory_records_its_folder_relative_to_it(tmp_path, monkeypatch):
    """The folder a trial's command names (in its run.json, sweep_trial.json and phase.json) is the one a user types
    from the sweep's directory, not this machine's absolute path."""
    monkeypatch.chdir(tmp_path)
    spec = load_spec(write(tmp_path, f'[sweep]\nname = "rel"\n[[grid]]{TINY}seed = [0]\n'))
    (trial,) = grid_trials(spec)
    assert os.path.isabs(trial.folder)  # the driver's own reads and writes do not depend on its directory
    argv = trial.argv
    assert argv[argv.index("--out") + 1] == os.path.join("runs", "sweeps", "rel", "trials", "parking_seed=0")
    outside = load_spec(write(tmp_path, f'[sweep]\nname = "abs"\nout = "{tmp_path.parent / "abs"}"\n'
                                        f"[[grid]]{TINY}seed = [0]\n"))
    (elsewhere,) = grid_trials(outside)  # outside the sweep's directory: the folder as the file names it
    assert elsewhere.argv[elsewhere.argv.index("--out") + 1] == elsewhere.folder


@pytest.mark.parametrize(
    "body, message",
    [
        ('[[grid]]\ncommand = "racing"\n', "command must be one of"),
        ('[[grid]]\ncommand = "highway"\nstyel = ["comfort"]\n', "unknown key 'styel' for `toolkit highway`"),
        ('[[grid]]\ncommand = "highway"\ntimesteps = "many"\n', "timesteps must be an integer"),
        ('[[grid]]\ncommand = "highway"\nseed = [0, 1.5]\n', "seed must be an integer"),
        ('[[grid]]\ncommand = "highway"\nactions = "teleport"\n', "'teleport' is not one of"),
        ('[[grid]]\ncommand = "highway"\nout = "elsewhere"\n', "set by the sweep itself"),
        ('[sweep]\nworkrs = 2\n[[grid]]\ncommand = "highway"\n', "unknown key 'workrs'"),
        ('[[grid]\ncommand = "highway"\n', "is not valid TOML"),
        ('[search]\ncommand = "parking"\nmetric = "return"\n[search.params]\n"net" = {low = 1, high = 2}\n',
         "only numeric options"),
    ],
)
def test_a_malformed_sweep_file_is_refused_with_one_line(tmp_path, capsys, body, message):
    assert main(["sweep", str(write(tmp_path, body))]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("toolkit: error: ") and message in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("option, value, message", [("--workers", "0", "--workers must be at least 1, got 0"),
                                                    ("--retries", "-1", "--retries must be at least 0, got -1")])
def test_workers_and_retries_given_on_the_command_line_are_checked_as_given(tmp_path, capsys, monkeypatch, option,
                                                                             value, message):
    """``--workers 0`` was taken for no --workers at all (the file's number), and the sweep ran."""
    monkeypatch.setattr("toolkit.sweep.run_grid", lambda *args, **kwargs: pytest.fail("the sweep ran"))
    assert main(["sweep", str(write(tmp_path, f"[[grid]]{TINY}seed = [0]\n")), option, value]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"toolkit: error: {message}"


def test_a_yaml_sweep_file_reads_as_the_toml_one(tmp_path):
    pytest.importorskip("yaml")
    path = write(tmp_path, 'grid:\n  - command: highway\n    style: [comfort, aggressive]\n    seed: [0]\n',
                 "s.yaml")
    spec = load_spec(path)
    assert [options for options, _ in spec.blocks[0].expand()] == [
        {"style": "comfort", "seed": 0}, {"style": "aggressive", "seed": 0}]
