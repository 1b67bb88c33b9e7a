"""Presets: each committed run's recorded settings are a chain of them, and the CLI's layered --config/--ppo/--set
resolve to the same run folder settings as a JSON file of those settings (so a folder trained with one accepts the
other)."""

from __future__ import annotations

import itertools
import json
import shlex
from pathlib import Path
from typing import Any

import pytest

from toolkit import presets
from toolkit.cli import main
from toolkit.experiments.rundir import claim, differences, locked

REPO = Path(__file__).resolve().parents[1]
TABLE_4_13 = "results/parking/table_4_13"
# Each committed run trained or evaluated with a recipe, and the chains (--config, --ppo) its recorded settings
# must equal: the presets reproduce what the committed tables were measured with.
RECIPE_RUNS = (
    *((f"{TABLE_4_13}/route-seed{s}", ("perpendicular-route",), ()) for s in (1, 2, 3)),
    *((f"{TABLE_4_13}/headline-seed{s}", ("perpendicular-headline",), ("perpendicular-headline",)) for s in (1, 2, 3)),
    *((f"{TABLE_4_13}/headline-seed{s}-eval", ("headline-eval",), ()) for s in (1, 2, 3)),
    *((f"{TABLE_4_13}/{layout}-seed2", ("odd-finetune",), ("odd-finetune",)) for layout in ("skewed", "parallel")),
    ("results/highway/rightmost_assist/standard-maneuver", ("rightmost-assist",), ()),
)
# results/highway/traffic_column_rightmost_assist.json as it was committed (the findings' column-traffic runs).
RETIRED_COLUMN_RIGHTMOST = {"traffic": {"placement": "column", "lane_speeds": [22.5, 22.5, 22.5],
                                        "speed_factor_std": 0.04, "npv_keep_right": 0},
                            "ego": {"initial_speed": 25.0, "lane_change_assist": "rightmost"}}
VICTIM = "results/highway/rightmost_assist/standard-maneuver/seed0/model.zip"  # a committed highway model
PARKING_VICTIM = f"{TABLE_4_13}/headline-seed2/seed2/model.zip"  # the committed RAFT victim


def _recorded(folder: str) -> dict[str, Any]:
    return json.loads((REPO / folder / "run.json").read_text())


@pytest.mark.parametrize(("folder", "config", "ppo"), RECIPE_RUNS, ids=lambda v: v if isinstance(v, str) else "")
def test_recipes_resolve_to_the_committed_runs_settings(folder: str, config: tuple[str, ...],
                                                        ppo: tuple[str, ...]) -> None:
    recorded = _recorded(folder)
    kind = recorded["experiment"]
    assert presets.resolve(kind, config) == recorded["env_overrides"]
    assert presets.resolve(presets.PPO, ppo).items() <= recorded["ppo"].items()  # the rest: the command's defaults


@pytest.mark.parametrize("folder", [f for f, _, _ in RECIPE_RUNS])
def test_a_committed_recipe_run_records_its_recipe_by_name(folder: str) -> None:
    """The recorded command names the presets of today (the retired override file it ran with is its recipe)."""
    argv = shlex.split(_recorded(folder)["command"])
    config, ppo = next((c, p) for f, c, p in RECIPE_RUNS if f == folder)
    for flag, names in (("--config", config), ("--ppo", ppo)):
        after = argv[argv.index(flag) + 1:] if flag in argv else []
        assert list(itertools.takewhile(lambda a: not a.startswith("--"), after)) == list(names), flag


def test_a_retired_file_is_refused_naming_its_chain(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    file = "results/parking/low_speed_terminal_lidar10_path.json"
    assert main(["parking", "--config", file, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"config file {file} was retired; it was the presets low-speed terminal-contacts lidar10 route" in err


def test_the_raft_victim_recipe_is_the_headline_evaluation_in_the_ego_frame() -> None:
    from parking.adversarial import VICTIM_RECIPE

    assert presets.source_values(presets.PARKING, "raft-victim") == VICTIM_RECIPE
    recorded = _recorded(f"{TABLE_4_13}/headline-seed2-eval")["env_overrides"]
    assert {**recorded, "obs.mode": "ego_frame"} == VICTIM_RECIPE


def test_every_preset_says_why_and_names_known_layers() -> None:
    for table in presets.PRESETS.values():
        for preset in table.values():
            assert preset.why and preset.values, preset.name
            assert all(layer in table for layer in preset.layers), preset.name
    for recipe in presets.RECIPES.values():
        assert all(name in presets.PRESETS[recipe.command] for name in recipe.config), recipe.name
        assert all(name in presets.PRESETS[presets.PPO] for name in recipe.ppo), recipe.name
    assert "low-speed" in presets.describe()


def test_layering_later_wins_and_formats_convert() -> None:
    assert presets.resolve(presets.PARKING, ["lidar10", '{"lidar.range_m": 12}'])["lidar.range_m"] == 12
    assert presets.resolve(presets.PARKING, ['{"lidar": {"range_m": 12}}']) == {"lidar.range_m": 12}
    highway = presets.resolve(presets.HIGHWAY, ["traffic-column", '{"ego.initial_speed": 20}'])
    assert highway["ego"] == {"initial_speed": 20} and highway["traffic"]["placement"] == "column"


def test_parse_set() -> None:
    assert presets.parse_set("phases.3.npv_range=[10, 20]") == ("phases.3.npv_range", [10, 20])
    assert presets.parse_set("reward.guidance=free_space_path") == ("reward.guidance", "free_space_path")
    assert presets.parse_set("assist.enabled=true") == ("assist.enabled", True)
    for bad in ("lidar.range_m", "=3", "a..b=1", " =1"):
        with pytest.raises(presets.ToolkitError, match="--set takes KEY=VALUE"):
            presets.parse_set(bad)


class _Captured:
    """The run object a CLI command built, its experiment function replaced (nothing trains)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import toolkit.experiments.adversarial_dynamic as ad
        import toolkit.experiments.adversarial_highway as ah
        import toolkit.experiments.adversarial_parking as ap
        import toolkit.experiments.highway as hw
        import toolkit.experiments.parking as pk
        import toolkit.experiments.plan as pl

        self.runs: list[Any] = []
        for module, name in ((hw, "run_highway"), (pk, "run_parking"), (ah, "run_adversarial_highway"),
                             (ap, "run_adversarial_parking"), (pl, "run_plan"), (ad, "run_dynamic_test")):
            monkeypatch.setattr(module, name, self.runs.append)

    def run(self, *argv: str) -> Any:
        assert main(list(argv)) == 0
        return self.runs.pop()


def _same_folder(tmp_path: Path, first: dict[str, Any], second: dict[str, Any]) -> None:
    assert first == second
    with locked(tmp_path):
        claim(tmp_path, first)
        claim(tmp_path, second)  # refused if any setting differed


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> _Captured:
    monkeypatch.chdir(REPO)
    return _Captured(monkeypatch)


# Every committed run folder whose run.json records a command that builds a run (not a report of other runs).
COMMITTED_COMMANDS = sorted(
    str(path.parent.relative_to(REPO)) for path in (REPO / "results").rglob("run.json")
    if not json.loads(path.read_text())["command"].startswith("toolkit report "))


@pytest.mark.parametrize("folder", COMMITTED_COMMANDS)
def test_each_committed_command_rerun_today_resolves_to_its_recorded_settings(captured: _Captured,
                                                                              folder: str) -> None:
    """A recorded command is what a user types from the repository root: ``toolkit``, today's preset names, paths
    that exist in a clone; the current CLI builds from it exactly the settings the run recorded."""
    argv = shlex.split(_recorded(folder)["command"])
    assert argv[0] == "toolkit"
    argv[argv.index("--out") + 1] = folder  # nothing is written (no run starts); a command printing its table finds it
    run = captured.run(*argv[1:])
    assert differences(_recorded(folder), run.settings()) == []


def test_parking_file_and_preset_chain_are_one_run_folder(captured: _Captured, tmp_path: Path) -> None:
    common = ("parking", "--observation", "ego_frame", "--net", "64,64", "--out", str(tmp_path))
    recorded = _recorded(f"{TABLE_4_13}/headline-seed1")
    env, ppo = tmp_path / "env.json", tmp_path / "ppo.json"
    env.write_text(json.dumps(recorded["env_overrides"]))
    ppo.write_text(json.dumps({k: recorded["ppo"][k] for k in ("ent_coef", "learning_rate_end", "log_std_max")}))
    by_file = captured.run(*common, "--config", str(env), "--ppo", str(ppo))
    by_chain = captured.run(*common, "--config", "low-speed", "terminal-contacts", "lidar10", "route", "dense",
                            "steer-assist", "brake-penalty", "--ppo", "anneal-lr", "ent02", "std1")
    by_recipe = captured.run(*common, "--config", "perpendicular-headline", "--ppo", "perpendicular-headline")
    by_set = captured.run(*common, "--config", "headline-eval", "--set", "phases.3.npv_range=[10, 20]",
                          "--set", "assist.brake_penalty=0.1", "--ppo", "anneal-lr",
                          "--set", "ppo.ent_coef=0.02", "--set", "ppo.log_std_max=0")
    _same_folder(tmp_path, by_file.settings(), by_chain.settings())
    assert by_recipe.settings() == by_file.settings() == by_set.settings()


def test_highway_file_and_preset_chain_are_one_run_folder(captured: _Captured, tmp_path: Path) -> None:
    common = ("highway", "--style", "comfort", "--out", str(tmp_path))
    env, ppo = tmp_path / "env.json", tmp_path / "ppo.json"
    env.write_text(json.dumps(RETIRED_COLUMN_RIGHTMOST))
    ppo.write_text('{"ent_coef": 0.01}')
    by_file = captured.run(*common, "--config", str(env), "--ppo", str(ppo))
    by_chain = captured.run(*common, "--config", "traffic-column", "rightmost-assist", "--ppo", "ent01")
    by_set = captured.run(*common, "--config", "traffic-column", "--set", "ego.lane_change_assist=rightmost",
                          "--set", "ppo.ent_coef=0.01")
    _same_folder(tmp_path, by_file.settings(), by_chain.settings())
    assert by_set.settings() == by_file.settings()


def test_single_sources_unchanged(captured: _Captured, tmp_path: Path) -> None:
    run = captured.run("parking", "--config", '{"lidar.n_rays": 36}', "--out", str(tmp_path))
    assert run.env_overrides == {"lidar.n_rays": 36}
    file = tmp_path / "column.json"
    file.write_text('{"traffic": {"placement": "column"}}')
    run = captured.run("highway", "--config", str(file), "--out", str(tmp_path / "h"))
    assert run.env_overrides == {"traffic": {"placement": "column"}}
    assert captured.run("highway", "--out", str(tmp_path / "d")).env_overrides == {}


def test_adversarial_commands_take_presets_and_sets(captured: _Captured, tmp_path: Path) -> None:
    from parking.adversarial import VICTIM_RECIPE

    hw = captured.run("adversarial", "highway", "--victim", VICTIM, "--config", "rightmost-assist",
                      "--set", "ppo.ent_coef=0.01", "--out", str(tmp_path / "h"))
    assert hw.victim_config == {"ego": {"lane_change_assist": "rightmost"}} and hw.ppo.ent_coef == 0.01
    victim = PARKING_VICTIM
    default = captured.run("adversarial", "parking", "--victim", victim, "--out", str(tmp_path / "p"))
    preset = captured.run("adversarial", "parking", "--victim", victim, "--config", "raft-victim",
                          "--out", str(tmp_path / "p"))
    assert default.settings() == preset.settings()
    longer = captured.run("adversarial", "parking", "--victim", victim, "--set", "lidar.range_m=12",
                          "--out", str(tmp_path / "q"))  # --set on top of the default victim settings
    assert longer.victim_config == {**VICTIM_RECIPE, "lidar.range_m": 12}


@pytest.mark.parametrize(("argv", "message"), [
    (["parking", "--config", "low-sped"], "unknown parking preset 'low-sped' for --config; known: "),
    (["highway", "--ppo", "ent2"], "unknown ppo preset 'ent2' for --ppo"),
    (["highway", "--config", "low-speed"], "unknown highway preset 'low-speed'"),
    (["highway", "--config", "perpendicular-headline"], "recipe 'perpendicular-headline' is for parking"),
    (["parking", "--set", "lidar.range_m"], "--set takes KEY=VALUE"),
    (["parking", "--set", "lidar.rangee=3"], "unknown config key lidar.'rangee'"),
    (["highway", "--set", "ego.initial_speedd=3"], "unknown config key 'initial_speedd'"),
    (["highway", "--set", "ppo.ent=1"], "unknown PPO setting(s) ent"),
    (["parking", "--config", "missing.json"], "config file not found: missing.json"),
])
def test_bad_overrides_exit_2_with_one_line(captured: _Captured, capsys: pytest.CaptureFixture[str],
                                            tmp_path: Path, argv: list[str], message: str) -> None:
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("toolkit: error: ") and message in err, err
