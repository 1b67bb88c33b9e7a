"""``toolkit reproduce NAME``: each thesis table the README cites as one declarative experiment.

An experiment is a list of runs (command, presets, seeds, steps, evaluation, output folder): the recipe of each
committed table in one place (every committed run's own command is in its ``run.json``).
``--dry-run`` prints the exact ``toolkit ...`` commands, each with the wall time its committed run recorded (the
run pointed at ``results/``: its ``run.json``, from the 2-core machine of the committed tables); without it each
runs, in order, through the CLI's own parser and dispatch in a spawned process of its own (libsumo holds one
simulation per process, as for ``toolkit sweep``). Output folders mirror ``results/``'s names under ``--out``
(default ``runs/reproduce``), so ``toolkit report --results runs/reproduce`` tables a reproduction as
``results/REPORT.md`` tables the committed one, and a rerun reuses finished trainings and recorded episodes (each
run folder refuses other settings).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from toolkit.errors import ToolkitError
from toolkit.experiments.options import check_seeds
from toolkit.progress import duration
from toolkit.runinfo import recorded_wall_time

ROOT = Path("runs") / "reproduce"
RESULTS = Path("results")  # the committed runs: an experiment's folders under it are the ones it reproduces
ROOT_TOKEN, SEED_TOKEN = "{root}", "{seed}"  # in a run's paths: the --out root; the seed of a per-seed run

HIGHWAY_SEEDS = (0, 1, 2, 3, 4)  # §3.2's tables as committed: 5 training seeds (results/highway/*-maneuver/run.json)
STYLES = ("comfort", "standard", "aggressive")  # Table 3.3
PARKING_SEEDS = (1, 2, 3)  # Table 4.13's headline agents (toolkit.report.sources.PARKING_SEEDS)
ODD_SEED = 2  # the headline agent the committed skewed and parallel fine-tunes start from (sources._FINETUNED)
PARKING_BUDGET = 10_000_000  # the 10M-step budget per parking agent
ROUTE_STEPS = 6_000_000  # the route stage; the headline fine-tune takes the rest of the budget
ODD_STEPS = 1_000_000  # skewed/parallel fine-tunes (results/parking/table_4_13/skewed-seed2/run.json)
PARKING_OPTIONS = {"observation": "ego_frame", "net": "64,64"}  # every committed recipe's
VICTIM_SEEDS_5_1 = (0, 1, 2)  # Table 5.1's 3 training seeds (results/adversarial/table_5_1/run.json)
# RAFT, docs/findings.md "RAFT for parking, Pre-registration": 200k steps per phase, one cycle, 1,000 episodes per
# cell and seed; Table 5.4's four rewards on seeds 0-2 at omega 1, Table 5.5's other omegas on seed 0 (pre-registered)
# and seeds 1-2 (run after it).
RAFT_STEPS = 200_000
RAFT_EPISODES = 1_000
RAFT_SEEDS = (0, 1, 2)
RAFT_OMEGAS = ("0.5", "1.5", "2", "3")  # Table 5.5's rows besides omega 1
RAFT_LONG_STEPS = 1_000_000  # the pre-registered variant: 5x the budget, -R_V and RAFT, seed 0, attack only
RAFT_RETRAINED = ("baseline", "raft")  # the rewards whose re-trained V Table 5.2 reads
STATIC_EPISODES = 10_000  # Table 5.2 at the thesis's size (adversarial_parking.STATIC_EPISODES): raft-guard's victims
# The pre-registered V0, toolkit.experiments.adversarial_parking.COMMITTED_VICTIM (not imported: that module
# loads the trainer, and `toolkit reproduce --list` should not wait for it; tests/test_reproduce.py checks both agree).
COMMITTED_VICTIM = Path("results/parking/table_4_13/headline-seed2/seed2/model.zip")


@dataclass(frozen=True)
class Evaluation:
    """How a run evaluates; None or empty: the command's defaults (1000 greedy episodes on its layout)."""

    episodes: int | None = None
    layouts: tuple[str, ...] = ()  # parking's --eval-layouts
    stochastic: bool = False
    eval_seed: int | None = None


@dataclass(frozen=True)
class Run:
    """One ``toolkit`` command. Paths hold ``{root}`` (the reproduction's folder); a ``per_seed`` run is one
    command per seed with ``{seed}`` filled in, any other passes all seeds to ``--seed`` and leaves ``{seed}``
    to the command (one model per seed)."""

    command: str  # the toolkit subcommand: highway, parking, plan, adversarial parking, report raft, ...
    out: str
    options: Mapping[str, str | bool | tuple[str, ...]] = field(default_factory=dict)  # the command's other options
    config: tuple[str, ...] = ()  # --config presets
    ppo: tuple[str, ...] = ()  # --ppo presets
    seeds: tuple[int, ...] = (0,)
    timesteps: int | None = None  # None: the command's default
    evaluation: Evaluation = Evaluation()
    from_model: str | None = None
    model: str | None = None
    per_seed: bool = False
    seed_flag: bool = True  # False: no --seed (the command's training seed 0), as the committed fine-tunes ran

    def argvs(self, root: Path) -> list[list[str]]:
        """The argv (without ``toolkit``) of each command this run is."""
        if self.per_seed:
            return [self._argv(root, (seed,), str(seed)) for seed in self.seeds]
        return [self._argv(root, self.seeds, None)]

    def _argv(self, root: Path, seeds: tuple[int, ...], seed: str | None) -> list[str]:
        def path(text: str) -> str:
            text = text.replace(ROOT_TOKEN, str(root))
            return text.replace(SEED_TOKEN, seed) if seed is not None else text

        argv = self.command.split()
        for key, value in self.options.items():
            flag = f"--{key.replace('_', '-')}"
            if value is True:
                argv.append(flag)
            elif isinstance(value, tuple):
                argv += [flag, *map(path, value)]
            elif value is not False:
                argv += [flag, path(str(value))]
        if self.config:
            argv += ["--config", *self.config]
        if self.ppo:
            argv += ["--ppo", *self.ppo]
        if self.timesteps is not None:
            argv += ["--timesteps", str(self.timesteps)]
        for flag, value in (("--from-model", self.from_model), ("--model", self.model)):
            if value is not None:
                argv += [flag, path(value)]
        if self.seed_flag:
            argv += ["--seed", *map(str, seeds)]
        ev = self.evaluation
        if ev.layouts:
            argv += ["--eval-layouts", *ev.layouts]
        if ev.episodes is not None:
            argv += ["--eval-episodes", str(ev.episodes)]
        if ev.eval_seed is not None:
            argv += ["--eval-seed", str(ev.eval_seed)]
        if ev.stochastic:
            argv.append("--stochastic")
        return [*argv, "--out", path(self.out)]


@dataclass(frozen=True)
class Experiment:
    """One thesis table (or a variant the README cites) as the runs that fill it, in order."""

    name: str
    table: str
    why: str
    runs: tuple[Run, ...]

    def commands(self, root: Path = ROOT, seeds: Sequence[int] | None = None) -> list[list[str]]:
        """Every run's argv; ``seeds`` replaces every run's seeds (e.g. one seed for a quick check). Seeds the
        commands would refuse are refused here, before the first command runs."""
        if seeds is not None:
            check_seeds(seeds, "--seeds")
        runs = self.runs if seeds is None else tuple(replace(r, seeds=tuple(seeds)) for r in self.runs)
        return [argv for run in runs for argv in run.argvs(root)]


def _highway_styles(folder: str, config: tuple[str, ...] = (), styles: Sequence[str] = STYLES,
                    seeds: tuple[int, ...] = HIGHWAY_SEEDS) -> tuple[Run, ...]:
    return tuple(Run("highway", f"{ROOT_TOKEN}/highway/{folder}{style}-maneuver", {"style": style}, config,
                     seeds=seeds) for style in styles)


def _curriculum(folder: str = "") -> tuple[Run, ...]:
    """Table 3.5: comfort and aggressive fine-tuned (100k steps, the command's default) from standard."""
    source = f"{ROOT_TOKEN}/highway/{folder}standard-maneuver/seed{SEED_TOKEN}/model.zip"
    return tuple(Run("highway", f"{ROOT_TOKEN}/highway/{folder}{style}-maneuver-curriculum", {"style": style},
                     seeds=HIGHWAY_SEEDS, from_model=source) for style in ("comfort", "aggressive"))


# The committed folder names (toolkit/report/sources.py reads them), so the report finds a reproduction's runs.
_TABLE_4_13 = f"{ROOT_TOKEN}/parking/table_4_13"
_ROUTE = f"{_TABLE_4_13}/route-seed{SEED_TOKEN}"
_HEADLINE = f"{_TABLE_4_13}/headline-seed{SEED_TOKEN}"
_ODD = f"{_TABLE_4_13}/<layout>-seed{SEED_TOKEN}"
_HEADLINE_MODEL = f"{_HEADLINE}/seed{SEED_TOKEN}/model.zip"


def _table_4_13() -> tuple[Run, ...]:
    perpendicular = {**PARKING_OPTIONS, "layout": "perpendicular"}
    only_perpendicular = Evaluation(layouts=("perpendicular",))
    return (
        Run("parking", _ROUTE, perpendicular, ("perpendicular-route",), seeds=PARKING_SEEDS, timesteps=ROUTE_STEPS,
            evaluation=only_perpendicular, per_seed=True),
        Run("parking", _HEADLINE, perpendicular, ("perpendicular-headline",), ("perpendicular-headline",),
            seeds=PARKING_SEEDS, timesteps=PARKING_BUDGET - ROUTE_STEPS, evaluation=only_perpendicular,
            from_model=f"{_ROUTE}/seed{SEED_TOKEN}/model.zip", per_seed=True),
        # Greedy on every layout: the perpendicular row and the not-retrained skewed/parallel column.
        Run("parking", f"{_HEADLINE}-eval", perpendicular, ("headline-eval",), seeds=PARKING_SEEDS,
            evaluation=Evaluation(layouts=("all",)), model=_HEADLINE_MODEL, per_seed=True, seed_flag=False),
        # Sampled on perpendicular: the headline number.
        Run("parking", f"{_HEADLINE}-stochastic-eval", perpendicular, ("headline-eval",), seeds=PARKING_SEEDS,
            evaluation=Evaluation(layouts=("perpendicular",), stochastic=True), model=_HEADLINE_MODEL,
            per_seed=True, seed_flag=False),
        *(Run("parking", _ODD.replace("<layout>", layout), {**PARKING_OPTIONS, "layout": layout}, ("odd-finetune",),
              ("odd-finetune",), seeds=(ODD_SEED,), timesteps=ODD_STEPS, from_model=_HEADLINE_MODEL, per_seed=True,
              seed_flag=False)
          for layout in ("skewed", "parallel")),
    )


def _plan(layout: str, cell: str, level: str | None = None) -> Run:
    """``toolkit plan`` on a §4.1 scene's 1000 test episodes (Tables 4.4 and 4.6's Hybrid A* rows)."""
    name = f"{layout}{level or ''}-cell{cell}"
    options: dict[str, str | bool | tuple[str, ...]] = {"layout": layout, **({"level": level} if level else {}),
                                                        "cell": cell, "episodes": "1000"}
    return Run("plan", f"{ROOT_TOKEN}/parking/hybrid_astar/{name}", options, seed_flag=False)


def _plan_figure(layout: str, cell: str) -> Run:
    """The first test episode of ``layout`` planned, followed and drawn (``toolkit plan --figures``)."""
    return Run("plan", f"{ROOT_TOKEN}/parking/hybrid_astar/figures/{layout}",
               {"layout": layout, "cell": cell, "episodes": "1", "figures": "1"}, seed_flag=False)


def _raft(reward: str, omega: str = "1", *, seeds: tuple[int, ...] = RAFT_SEEDS, steps: int = RAFT_STEPS,
          folder: str = "raft", retrain: bool | None = None, per_seed: bool = False) -> Run:
    """One ``toolkit adversarial parking`` run against the committed victim (the pre-registered V0); ``per_seed``:
    one folder per seed (``-seed<N>``), as the sweeps that ran the attack-only grids write them."""
    retrain = reward in RAFT_RETRAINED and omega == "1" if retrain is None else retrain
    name = (reward if omega == "1" else f"{reward}-omega{omega}") + (f"-seed{SEED_TOKEN}" if per_seed else "")
    options: dict[str, str | bool] = {"victim": str(COMMITTED_VICTIM), "reward": reward, "omega": omega,
                                      "adversary_timesteps": str(steps),
                                      "victim_timesteps": str(RAFT_STEPS if retrain else 0),
                                      "eval_episodes": str(RAFT_EPISODES),
                                      "static_episodes": str(RAFT_EPISODES if retrain else 0),
                                      "guard_episodes": "0"}  # the committed runs predate the forgetting guard
    return Run("adversarial parking", f"{ROOT_TOKEN}/adversarial/{folder}/{name}", options, ("raft-victim",),
               seeds=seeds, per_seed=per_seed)


def _given_adversary(out: str, reward: str, victim: str = str(COMMITTED_VICTIM), seeds: tuple[int, ...] = (0,),
                     **options: str | bool) -> Run:
    """A ``toolkit adversarial parking`` run into ``adversarial/<out>`` (one command per seed where ``out`` holds
    ``{seed}``) with raft-1m's committed seed-0 ``reward`` adversary as its phase 1 (``--adversary``), no new one
    trained."""
    given = {"victim": victim, "reward": reward,
             "adversary": f"{ROOT_TOKEN}/adversarial/raft-1m/{reward}/seed0/cycle1/adversary/model.zip"}
    return Run("adversarial parking", f"{ROOT_TOKEN}/adversarial/{out}", {**given, **options}, seeds=seeds,
               per_seed=SEED_TOKEN in out)


def _fixed_phase2(out: str, reward: str, static_episodes: int, seeds: tuple[int, ...] = (0,),
                  **options: str | bool) -> Run:
    """V re-trained a fixed 200k steps (no stop rule) against raft-1m's ``reward`` adversary, then evaluated
    against it over 1,000 episodes and alone over ``static_episodes``: the runs of raft-guard and raft-retrain,
    which differ only in the guard, the re-attack and the static episodes."""
    return _given_adversary(out, reward, seeds=seeds, adversary_timesteps=str(RAFT_STEPS),
                            victim_timesteps=str(RAFT_STEPS), victim_stop="-1", eval_episodes=str(RAFT_EPISODES),
                            static_episodes=str(static_episodes), **options)


def _raft_unguarded() -> Run:
    """Against the -R_V adversary without the forgetting guard (seed 0): docs/findings.md, "A guarded phase 2 and a
    re-attack"."""
    return _fixed_phase2("raft-guard/unguarded", "baseline", RAFT_EPISODES, guard_episodes="0")


def _raft_guarded() -> Run:
    """With the guard, then re-attacked, on raft-retrain's phase-2 seeds (each guarded V beside its unguarded twin),
    alone over 10,000 episodes: docs/findings.md, "The guard that keeps the random streams"."""
    return _fixed_phase2(f"raft-guard/guarded-seed{SEED_TOKEN}", "baseline", STATIC_EPISODES, seeds=RAFT_SEEDS,
                         reattack=True)


def _raft_static_10k(name: str, victim: str) -> Run:
    """A victim of raft-guard alone in its static ODD over Table 5.2's 10,000 episodes (the adversary is named, as
    --adversary needs one, and not used)."""
    return _given_adversary(f"raft-guard/static-10k/{name}", "baseline", victim,
                            adversary_timesteps=str(RAFT_LONG_STEPS), victim_timesteps="0", eval_episodes="0",
                            static_episodes=str(STATIC_EPISODES))


def _raft_1m_2000(reward: str) -> Run:
    """V0 against raft-1m's ``reward`` adversary on 2,000 episodes per assist mode (the committed 1,000 and 1,000
    more; the pooled report counts the shared ones once)."""
    return _given_adversary(f"raft-1m/{reward}-2000", reward, adversary_timesteps=str(RAFT_LONG_STEPS),
                            victim_timesteps="0", eval_episodes="2000", static_episodes="0")


def _raft_retrain(reward: str) -> Run:
    """Against raft-1m's ``reward`` adversary, no guard, one folder per phase-2 seed, V alone over Table 5.2's
    10,000 episodes: docs/findings.md, "Table 5.2's comparison"."""
    return _fixed_phase2(f"raft-retrain/{reward}-seed{SEED_TOKEN}", reward, STATIC_EPISODES, seeds=RAFT_SEEDS,
                         guard_episodes="0")


def _dynamic_retrained() -> Run:
    """§5.2.3's dynamic test of V0 and every re-trained victim of raft-retrain."""
    def retrained(folder: str, seed: int) -> str:
        return f"{ROOT_TOKEN}/adversarial/{folder}/seed{seed}/cycle1/victim/model.zip"

    victims = (f"pre-trained={COMMITTED_VICTIM}",
               *(f"{'rv' if r == 'baseline' else r}-seed{s}={retrained(f'raft-retrain/{r}-seed{s}', s)}"
                 for r in ("baseline", "raft") for s in RAFT_SEEDS))
    return Run("adversarial dynamic", f"{ROOT_TOKEN}/adversarial/raft-retrain/dynamic",
               {"victim": victims, "episodes": "1000"}, seed_flag=False)


def _raft_report(folder: str) -> Run:
    """``toolkit report raft`` over the folder's runs: Tables 5.2-5.5 pooled over every run and seed."""
    return Run("report raft", f"{ROOT_TOKEN}/adversarial/{folder}/report",
               {"results": f"{ROOT_TOKEN}/adversarial/{folder}"}, seed_flag=False)


def experiments() -> dict[str, Experiment]:
    """Every experiment by name, in the thesis's order."""
    standard = _highway_styles("", styles=("standard",))
    rightmost = Run("highway", f"{ROOT_TOKEN}/highway/rightmost_assist/standard-maneuver", {"style": "standard"},
                    ("rightmost-assist",), seeds=VICTIM_SEEDS_5_1)
    listed = (
        Experiment("table-3.1", "Table 3.1", "maneuver-level vs low-level actions, standard style (§3.1.3)",
                   (*standard, Run("highway", f"{ROOT_TOKEN}/highway/standard-low-level",
                                   {"style": "standard", "actions": "low-level"}, seeds=(0,)))),
        Experiment("table-3.4", "Table 3.4", "the three styles from scratch, 200k steps, default executor (§3.2)",
                   _highway_styles("")),
        Experiment("table-3.4-rightmost-assist", "Table 3.4",
                   "the styles with overtake unchecked, as the thesis's behavior executor (preset rightmost-assist)",
                   _highway_styles("rightmost_assist/", ("rightmost-assist",))),
        Experiment("table-3.5", "Table 3.5", "comfort and aggressive fine-tuned from standard (curriculum, §3.2)",
                   (*standard, *_curriculum())),
        Experiment("table-4.13", "Table 4.13",
                   "the perpendicular headline agents (seeds 1-3: route stage, dense-lot fine-tune), evaluated on "
                   "every layout not retrained, and seed 2 fine-tuned on skewed and parallel (§4.3)", _table_4_13()),
        Experiment("tables-4.4-4.6", "Tables 4.4, 4.6",
                   "Hybrid A* plan-and-follow in the garage (25 cm, 0.5 m, 1.2 m cells) and at the final obstacle "
                   "level (0.5 m, 1.2 m) on the learned agent's 1000 test episodes (§4.1.1)",
                   (*(_plan("garage", c) for c in ("0.25", "0.5", "1.2")),
                    *(_plan("obstacles", c, "6") for c in ("0.5", "1.2")))),
        Experiment("hybrid-astar-figures", "Tables 4.4, 4.6",
                   "Hybrid A*'s plan beside the driven path and a GIF of the first test episode on every layout "
                   "(garage 25 cm cells, the rest 0.5 m)",
                   tuple(_plan_figure(layout, "0.25" if layout == "garage" else "0.5")
                         for layout in ("perpendicular", "skewed", "parallel", "garage", "obstacles"))),
        Experiment("table-5.1", "Table 5.1",
                   "the overtake-unchecked standard victim (seeds 0-2) attacked, hardened and re-attacked (§5.1)",
                   (rightmost, Run("adversarial highway", f"{ROOT_TOKEN}/adversarial/table_5_1",
                                   {"victim": f"{ROOT_TOKEN}/highway/rightmost_assist/standard-maneuver/"
                                              f"seed{SEED_TOKEN}/model.zip", "reattack": True},
                                   ("rightmost-assist",), seeds=VICTIM_SEEDS_5_1))),
        Experiment("tables-5.2-5.5", "Tables 5.2-5.5",
                   "RAFT's grid against the committed victim: four adversary rewards and RAFT's other omegas on "
                   "seeds 0-2, V re-trained where Table 5.2 reads it, the tables pooled (§5.2)",
                   (*(_raft(r) for r in RAFT_RETRAINED),
                    *(_raft(r, per_seed=True) for r in ("region", "collision")),
                    *(_raft("raft", w, per_seed=True) for w in RAFT_OMEGAS), _raft_report("raft"))),
        Experiment("raft-1m", "Tables 5.3-5.4",
                   "the pre-registered variant: -R_V and RAFT adversaries at 1M steps, seed 0, attack only, "
                   "V0 against them on 2,000 episodes",
                   (*(_raft(r, seeds=(0,), steps=RAFT_LONG_STEPS, folder="raft-1m", retrain=False)
                      for r in ("baseline", "raft")),
                    *(_raft_1m_2000(r) for r in ("baseline", "raft")), _raft_report("raft-1m"))),
        Experiment("raft-guard", "Tables 5.2-5.3",
                   "beyond the thesis: V re-trained 200k steps against raft-1m's -R_V adversary without the "
                   "forgetting guard (seed 0, and V0 and it alone over 10,000 episodes) and with it on seeds 0-2, "
                   "each guarded V re-attacked (needs raft-1m's adversary; raft-retrain has the other unguarded "
                   "seeds)",
                   (_raft_unguarded(), _raft_guarded(), _raft_static_10k("v0", str(COMMITTED_VICTIM)),
                    _raft_static_10k("unguarded",
                                     f"{ROOT_TOKEN}/adversarial/raft-guard/unguarded/seed0/cycle1/victim/model.zip"))),
        Experiment("raft-retrain", "Tables 5.2-5.3",
                   "V re-trained 200k steps against raft-1m's -R_V and RAFT adversaries on several phase-2 seeds, "
                   "alone over 10,000 episodes, then the dynamic test (needs raft-1m)",
                   (_raft_retrain("raft"), _raft_retrain("baseline"), _raft_report("raft-retrain"),
                    _dynamic_retrained())),
    )
    return {e.name: e for e in listed}


def get(name: str) -> Experiment:
    """The experiment ``name``, or one line naming the known ones."""
    known = experiments()
    if name not in known:
        raise ToolkitError(f"unknown experiment {name!r}; known: {', '.join(known)} (toolkit reproduce --list)")
    return known[name]


def command_line(argv: Sequence[str]) -> str:
    """``toolkit ...`` as a shell would take it."""
    return shlex.join(["toolkit", *argv])


@dataclass(frozen=True)
class Expected:
    """A command's expected wall time (None: no record), and the committed run it comes from."""

    seconds: float | None
    note: str


def expected_wall_times(experiment: Experiment, seeds: Sequence[int] | None = None) -> list[Expected]:
    """Per command of ``experiment.commands(root, seeds)``, in order: the wall time of its committed run (the same
    run pointed at ``results/``), scaled by the seeds it trains where their number differs from the record's."""
    expected = []
    for run in experiment.runs:
        committed = [Path(argv[argv.index("--out") + 1]) for argv in run.argvs(RESULTS)]
        planned = run if seeds is None else replace(run, seeds=tuple(seeds))
        trains = 1 if run.per_seed or not run.seed_flag else len(planned.seeds)
        for index in range(len(planned.argvs(ROOT))):  # a per-seed run: each seed's beside its committed twin
            expected.append(_expected(committed[index % len(committed)] / "run.json", trains))
    return expected


def _expected(record_file: Path, trains: int) -> Expected:
    record = json.loads(record_file.read_text()) if record_file.is_file() else {}
    seconds = recorded_wall_time(record)
    if seconds is None:
        return Expected(None, f"expected: no record ({record_file})")
    recorded = len(record.get("training_seeds") or [0])  # a plan or a dynamic test: one run, no training seed
    if recorded == trains:
        return Expected(seconds, f"expected {duration(seconds)} ({record_file})")
    seconds *= trains / recorded
    return Expected(seconds, f"expected {duration(seconds)} ({record_file}, scaled from its {recorded} seeds to "
                             f"{trains})")


def add_parser(sub: argparse._SubParsersAction, formatter: type[argparse.HelpFormatter]) -> None:
    """The ``reproduce`` subcommand (``toolkit.cli.build_parser``)."""
    rp = sub.add_parser("reproduce", formatter_class=formatter,
                        help="run (or print, --dry-run) the commands of a thesis table's experiment",
                        description="Run the toolkit commands that reproduce one thesis table, in order, into "
                        "folders named as results/'s under --out (docs/training.md#reproducing-a-table).")
    rp.add_argument("name", nargs="?", metavar="NAME", help="the experiment, e.g. table-3.4 (--list names them)")
    rp.add_argument("--list", action="store_true", help="name the experiments and what each reproduces")
    rp.add_argument("--dry-run", action="store_true",
                    help="print the commands, one per line with its committed run's wall time, run nothing")
    rp.add_argument("--seeds", type=int, nargs="+", metavar="N", help="replace every run's training seeds")
    rp.add_argument("--out", type=Path, default=ROOT, metavar="DIR", help="the reproduction's folder")


def main_reproduce(args: argparse.Namespace) -> int:
    """``toolkit reproduce``: list, print or run an experiment's commands; stop at the first that fails."""
    if args.list:
        for e in experiments().values():
            print(f"{e.name}: {e.table}: {e.why}")
        return 0
    if args.name is None:
        raise ToolkitError("name an experiment (toolkit reproduce --list names them)")
    experiment = get(args.name)
    commands = experiment.commands(args.out, args.seeds)
    if args.dry_run:
        expected = expected_wall_times(experiment, args.seeds)
        for argv, wall in zip(commands, expected, strict=True):
            print(f"{command_line(argv)}  # {wall.note}")
        unknown = sum(wall.seconds is None for wall in expected)
        total = duration(sum(wall.seconds or 0.0 for wall in expected))
        print(f"# expected in all: {total}" + (f", and {unknown} command{'s' * (unknown > 1)} with no record"
                                               if unknown else ""))
        return 0
    for argv in commands:
        print(command_line(argv), flush=True)
        code = _run_in_new_process(argv)
        if code:
            print(f"toolkit: reproduce {args.name} stopped: the command above exited with {code}", file=sys.stderr)
            return code
    return 0


def _run_in_new_process(argv: list[str]) -> int:
    """``toolkit.cli.main(argv)`` in a spawned process (a fresh libsumo, nothing shared); its exit code."""
    process = multiprocessing.get_context("spawn").Process(target=_child, args=(argv,))
    process.start()
    process.join()
    return process.exitcode if process.exitcode is not None else 1


def _child(argv: list[str]) -> None:
    from toolkit.cli import main

    sys.exit(main(argv))
