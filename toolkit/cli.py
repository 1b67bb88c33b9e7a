"""``toolkit``: train, evaluate and tabulate the thesis's experiments from the command line.

Bad input (unknown style, missing or corrupt model, impossible number, unwritable output) prints one line
``toolkit: error: ...`` and exits with code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from toolkit.errors import ToolkitError
from toolkit.runinfo import record_command

if TYPE_CHECKING:
    import pandas as pd

    from toolkit.presets import Overrides

EXIT_BAD_INPUT = 2
# How --model fills the options it is evaluated with (toolkit.experiments.model_record).
AS_RECORDED = ("with --model: as the model's run recorded it (the run.json of the folder it was trained in), "
               "refused if given otherwise; a model without that record: the default")
RECORDED_CONFIG = "with --model: the overrides its run recorded, if it has that record; --set applies on top of either"


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Help texts end with their default (where the text does not give it already)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """The toolkit's parsers, every subcommand's too (``add_subparsers`` makes them of the parent's class).

    No abbreviated options: ``--timestep 100`` taken for ``--timesteps 100`` runs a command nobody typed (and
    an abbreviation breaks once an option sharing its prefix is added). An unknown option is reported by the
    subcommand it was given to, with that subcommand's usage, not the top level's.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_args(self, args: Sequence[str] | None = None,
                   namespace: argparse.Namespace | None = None) -> argparse.Namespace:
        parsed, unknown = self.parse_known_args(args, namespace)
        if unknown:
            self._chosen(parsed).error(f"unrecognized arguments: {' '.join(unknown)}")
        return parsed

    def _chosen(self, parsed: argparse.Namespace) -> argparse.ArgumentParser:
        """The innermost subcommand's parser ``parsed`` went through (this one without a subcommand)."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                sub = action.choices.get(getattr(parsed, action.dest, None))
                if isinstance(sub, _Parser):
                    return sub._chosen(parsed)
        return self


def _add_common(p: argparse.ArgumentParser, *, default_n_envs: int, timesteps: str) -> None:
    """Options named the same across the training subcommands; ``timesteps`` says their default."""
    p.add_argument("--model", type=Path, metavar="PATH",
                   help="evaluate this trained SB3 model, no training ('{seed}' in PATH: one model per --seed)")
    p.add_argument("--from-model", type=Path, metavar="PATH",
                   help="initialise from this trained model and fine-tune (curriculum); '{seed}' as for --model")
    p.add_argument("--timesteps", type=int, metavar="N",
                   help=f"training env steps per seed, rounded up to whole PPO rollouts (default: {timesteps})")
    p.add_argument("--seed", type=int, nargs="+", default=[0], metavar="N",
                   help="training seed(s); several seeds train several agents and report the spread (default: 0)")
    p.add_argument("--n-envs", type=int, default=default_n_envs, metavar="N",
                   help=f"parallel env processes for training and evaluation (default: {default_n_envs})")
    p.add_argument("--eval-episodes", type=int, metavar="N",
                   help="evaluation episodes per trained agent (default: 1000, as the thesis's tables; 0: train "
                   "only, refused with --model)")
    p.add_argument("--eval-seed", type=int, metavar="N",
                   help="seed of the first evaluation episode; episode i uses N+i (default: 1000000, the standard "
                   "evaluation episodes; another range, e.g. 2000000, to choose evaluation settings without them)")
    p.add_argument("--stochastic", action="store_true",
                   help="evaluate with actions sampled from the policy, the sampling seeded by each episode's seed "
                   "(default: its most likely action, the thesis's 'exploitation')")
    p.add_argument("--ppo", nargs="+", metavar="SOURCE",
                   help='PPO setting overrides, layered in order (later wins): preset names (e.g. anneal-lr ent02), '
                   'JSON files or inline JSON, e.g. \'{"learning_rate": 1e-4}\' (docs/training.md#presets)')
    _add_set(p)
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default: runs/<experiment>/<name>)")
    p.add_argument("--resume", action="store_true",
                   help="continue training from the newest checkpoint in --out (without checkpoints: its model.zip); "
                   "--timesteps may be raised, every other setting must match the folder's")
    p.add_argument("--force", action="store_true",
                   help="discard what --out holds when its recorded settings differ from this command's, and start "
                   "afresh there (default: such a command is refused)")
    p.add_argument("--keep-checkpoints", type=int, default=2, metavar="K",
                   help="checkpoints kept while training: the last K and the best")
    _add_checkpoint_every(p)
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar on a terminal (a log gets progress lines either way)")
    p.add_argument("--ray", action="store_true",
                   help="run seeds and evaluation chunks as Ray tasks (cluster in RAY_ADDRESS, else local); "
                   "the run folder must be on storage all nodes share")


def _add_checkpoint_every(p: argparse.ArgumentParser) -> None:
    """``--checkpoint-every``, named the same in every training command."""
    from toolkit.training.trainer import CHECKPOINT_EVERY

    p.add_argument("--checkpoint-every", type=int, default=CHECKPOINT_EVERY, metavar="N",
                   help="training steps between checkpoints, rounded up to whole PPO rollouts; checkpoints fall "
                   "between rollouts, so a --resume trains to the same step count as an uninterrupted run")


def _add_set(p: argparse.ArgumentParser) -> None:
    """``--set``, named the same in every command taking --config and --ppo (one override format for all)."""
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="one override on top of --config and --ppo (repeatable, in order): a dotted env key, or "
                   "ppo.<field> for a PPO setting; VALUE is JSON (10, true, [10, 20]), else a string, e.g. "
                   "--set lidar.range_m=10 --set ppo.ent_coef=0.02")


def _add_adversarial_common(p: argparse.ArgumentParser) -> None:
    """Options named the same in every adversarial scene."""
    p.add_argument("--seed", type=int, nargs="+", default=[0], metavar="N", help="training seed(s)")
    p.add_argument("--eval-seed", type=int, default=1_000_000, metavar="N", help="seed of the first episode")
    p.add_argument("--ppo", nargs="+", metavar="SOURCE",
                   help="PPO overrides for both agents: preset names, JSON files or inline JSON, later wins")
    _add_set(p)
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    p.add_argument("--force", action="store_true", help="discard what --out holds when its settings differ")
    p.add_argument("--keep-checkpoints", type=int, default=2, metavar="K",
                   help="checkpoints kept per phase: the last K and the best")
    _add_checkpoint_every(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar on a terminal")
    p.add_argument("--ray", action="store_true", help="run the seeds and evaluation chunks as Ray tasks")


def build_parser() -> argparse.ArgumentParser:
    from toolkit import __version__

    parser = _Parser(prog="toolkit", description="Robust DRL decision making for automated driving.")
    parser.add_argument("--version", action="version", version=f"toolkit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    hw = sub.add_parser(
        "highway", formatter_class=_Help, help="train/evaluate a highway driving-style agent on SUMO (thesis ch. 3)",
        description="Train (or load with --model) a PPO agent of a driving style on the SUMO highway, "
        "evaluate it and write per-episode and aggregated tables (Table 3.4) under the run folder.",
    )
    hw.add_argument("--style", help=f"comfort, standard or aggressive (Table 3.3; default standard; {AS_RECORDED})")
    hw.add_argument("--actions", choices=["maneuver", "low-level"],
                    help="maneuver-level (Discrete 3) or low-level (Discrete 5) actions (default maneuver; "
                    f"{AS_RECORDED})")
    hw.add_argument("--config", nargs="+", metavar="SOURCE",
                    help='env config overrides, layered in order (later wins): preset names (e.g. rightmost-assist), '
                    'JSON files or inline JSON, e.g. \'{"traffic": {"npv_count": [10, 15]}}\' (default: none; '
                    f'{RECORDED_CONFIG})')
    _add_common(hw, default_n_envs=4, timesteps="200000 from scratch, 100000 fine-tuning (§3.2)")

    pk = sub.add_parser(
        "parking", formatter_class=_Help,
        help="train/evaluate a parking agent on the pymunk simulator (thesis ch. 4.2-4.3)",
        description="Train a PPO agent (MLP 2x512) on a parking layout with the curriculum of §4.2.1 (or "
        "fine-tune another layout's agent with --from-model, or load one with --model), evaluate it and "
        "write per-episode and success-rate tables (Table 4.13) under the run folder.",
    )
    pk.add_argument("--layout",
                    help="the training layout: perpendicular, skewed or parallel, or §4.1's Unity scenes: garage or "
                    f"obstacles (default perpendicular; {AS_RECORDED})")
    pk.add_argument("--level", type=int, metavar="N",
                    help="obstacles: Table 4.5's level by its number of obstacles, 0, 1, 3, 4, 5 or 6 (default 6); "
                    "the curriculum climbs the levels up to N, --no-curriculum trains at N from the start")
    pk.add_argument("--one-lot", action="store_true",
                    help="garage: train on one lot only (§4.1.1 subexperiment 1), test on all 10")
    pk.add_argument("--eval-layouts", nargs="+", metavar="LAYOUT",
                    help="layouts to evaluate on (default: the training layout; 'all' for Table 4.13's baseline row)")
    pk.add_argument("--observation", choices=["thesis", "ego_frame", "camera"],
                    help="Table 4.12's world-frame observation, the target pose in the ego frame, or (garage and "
                    "obstacles) §4.1.1's camera: an 84x84 top-down image and 8 state values, a CNN policy (default "
                    f"thesis; {AS_RECORDED})")
    pk.add_argument("--no-curriculum", action="store_true", help="train in the final phase from the start")
    pk.add_argument("--stochastic-when-held", action="store_true",
                    help="evaluate with the most likely action, but sample (seeded per episode) each decision "
                    "after one the brake assist held (needs assist.enabled in --config)")
    pk.add_argument("--std-scale", type=float, default=1.0, metavar="S",
                    help="with --stochastic or --stochastic-when-held, sample with the policy's action standard "
                    "deviation times S (default: 1, the trained policy's)")
    pk.add_argument("--config", nargs="+", metavar="SOURCE",
                    help='env config overrides (dotted keys), layered in order (later wins): preset or recipe names '
                    '(e.g. low-speed lidar10, perpendicular-headline), JSON files or inline JSON, e.g. '
                    f'\'{{"lidar.n_rays": 36}}\' (default: none; {RECORDED_CONFIG})')
    pk.add_argument("--net", default="512,512", metavar="W,W", help="MLP hidden sizes (default 512,512, §4.2.1)")
    from toolkit.experiments.demos import DEFAULT_BC_EPOCHS

    pk.add_argument("--from-demos", type=Path, metavar="FILE",
                    help="before PPO, behaviour-clone the new policy's actor on these demonstrations (toolkit demos, "
                    "recorded in this run's env) and warm its value net on their discounted returns")
    pk.add_argument("--bc-epochs", type=int, metavar="N",
                    help="with --from-demos: epochs of behaviour cloning over the demonstrations (default "
                    f"{DEFAULT_BC_EPOCHS}, the measured cloning run's)")
    _add_common(pk, default_n_envs=8, timesteps="10000000, also fine-tuning")

    adv = sub.add_parser("adversarial", help="attack a trained agent with a learned adversary and harden it (ch. 5)")
    scenes = adv.add_subparsers(dest="scene", required=True, metavar="SCENE")
    ah = scenes.add_parser(
        "highway", formatter_class=_Help, help="adversarial highway on SUMO (§5.1, Table 5.1)",
        description="Train an adversary car against a frozen highway victim, fine-tune the victim against the "
        "frozen adversary, repeat --cycles times, and evaluate the victim before and after, alone and against "
        "the adversary (Table 5.1), on the same seeded episodes.",
    )
    ah.add_argument("--victim", type=Path, required=True, metavar="PATH",
                    help="the victim's trained model ('{seed}' in PATH: one victim per --seed)")
    ah.add_argument("--config", nargs="+", metavar="SOURCE", help="the victim's env overrides (as for `toolkit "
                    "highway`): presets, JSON files or inline, later wins; the scene adds §5.1's 10-15 NPVs")
    ah.add_argument("--cycles", type=int, default=1, metavar="N", help="attack-then-harden cycles")
    ah.add_argument("--adversary-timesteps", type=int, default=200_000, metavar="N",
                    help="phase 1's step budget per cycle")
    ah.add_argument("--victim-timesteps", type=int, default=100_000, metavar="N",
                    help="phase 2's step budget per cycle")
    ah.add_argument("--adversary-stop", type=float, default=0.30, metavar="RATE",
                    help="phase 1 ends once the victim collides in this share of the adversary's last "
                    "--stop-window training episodes (0 turns the rule off)")
    ah.add_argument("--victim-stop", type=float, default=0.05, metavar="RATE",
                    help="phase 2 ends once the victim collides in at most this share of its last --stop-window "
                    "episodes (negative: off)")
    ah.add_argument("--stop-window", type=int, default=200, metavar="N", help="episodes the stop rules look at")
    ah.add_argument("--reattack", action="store_true",
                    help="also train a fresh adversary against the hardened victim with phase 1's budget and "
                    "evaluate it (the re-attack column)")
    ah.add_argument("--n-envs", type=int, default=2, metavar="N", help="parallel env processes")
    ah.add_argument("--eval-episodes", type=int, default=1000, metavar="N",
                    help="episodes per column and seed (0: train only)")
    ah.add_argument("--out", type=Path, metavar="DIR", help="run folder (default: runs/adversarial/highway)")
    _add_adversarial_common(ah)

    ap = scenes.add_parser(
        "parking", formatter_class=_Help, help="RAFT for self-parking on pymunk (§5.2, Tables 5.2-5.5)",
        description="Train an adversary car (reward variant --reward) against a frozen perpendicular parking "
        "victim, fine-tune the victim against the frozen adversary until it parks in --victim-stop of its "
        "episodes, repeat --cycles times, and evaluate the victim before and after, alone in its static ODD "
        "(Table 5.2) and against the adversary (Tables 5.3-5.5), with its brake assist on and off.",
    )
    ap.add_argument("--victim", type=Path, required=True, metavar="PATH",
                    help="the victim's trained model ('{seed}' in PATH: one victim per --seed), e.g. the committed "
                    "results/parking/table_4_13/headline-seed2/seed2/model.zip")
    ap.add_argument("--adversary", type=Path, metavar="PATH",
                    help="a trained adversary ('{seed}' as for --victim) as cycle 1's phase 1 instead of a new one: "
                    "harden V against it, or with --victim-timesteps 0 only evaluate V against it")
    ap.add_argument("--config", nargs="+", metavar="SOURCE", help="the victim's env overrides (dotted keys, as "
                    "for `toolkit parking`, with \"obs.mode\"): presets (raft-victim), JSON files or inline, later "
                    "wins; default: the committed victim's settings (--set applies on top of either)")
    ap.add_argument("--reward", default="raft", choices=["baseline", "raft", "region", "collision"],
                    help="the adversary's reward: -R_V, RAFT's -R_V + ω(R_r + R_s), or the ablations -R_V + ωR_s "
                    "(region) and -R_V + ωR_r (collision)")
    ap.add_argument("--omega", type=float, default=1.0, metavar="W", help="ω of Eq. 5.3")
    ap.add_argument("--cycles", type=int, default=1, metavar="N", help="attack-then-harden cycles")
    ap.add_argument("--adversary-timesteps", type=int, default=2_000_000, metavar="N",
                    help="phase 1's step budget per cycle")
    ap.add_argument("--victim-timesteps", type=int, default=2_000_000, metavar="N",
                    help="phase 2's step budget per cycle (0: train and evaluate the adversary only, "
                    "as Tables 5.4-5.5 need)")
    ap.add_argument("--victim-stop", type=float, default=0.70, metavar="RATE",
                    help="phase 2 ends once the victim parks in this share of its last --stop-window episodes "
                    "(negative: off)")
    ap.add_argument("--stop-window", type=int, default=200, metavar="N", help="episodes the stop rule looks at")
    ap.add_argument("--guard-episodes", type=int, default=300, metavar="N",
                    help="the forgetting guard's held-out lots (0: no guard): while V is re-trained, a check below "
                    "the pre-trained V's success on them by more than 1 point rolls V back")
    ap.add_argument("--guard-every", type=int, default=5, metavar="K", help="rollouts between the guard's checks")
    ap.add_argument("--reattack", action="store_true",
                    help="also train a fresh adversary against the hardened V with phase 1's budget, and evaluate "
                    "V against it")
    ap.add_argument("--n-envs", type=int, default=8, metavar="N", help="envs per training (in one process)")
    ap.add_argument("--eval-episodes", type=int, default=2000, metavar="N",
                    help="episodes per column, assist mode and seed against the adversary (0: none)")
    ap.add_argument("--static-episodes", type=int, default=10_000, metavar="N",
                    help="episodes per column, assist mode and seed in the static ODD (Table 5.2)")
    ap.add_argument("--out", type=Path, metavar="DIR",
                    help="run folder (default: runs/adversarial/parking/<reward>[-omega<W>])")
    _add_adversarial_common(ap)
    ad = scenes.add_parser(
        "dynamic", formatter_class=_Help, help="parking victims against a scripted car leaving a nearby slot "
        "(§5.2.3's dynamic test)", description="Evaluate each --victim on the same seeded RAFT lots with a "
        "scripted car pulling out of a slot next to or across from the target (parking.adversarial.scripted), with "
        "its brake assist on and off; success, collision and timeout with Wilson CIs (thesis: 89% -> 93%).")
    ad.add_argument("--victim", nargs="+", required=True, metavar="PATH",
                    help="the models, each PATH or LABEL=PATH (pre-trained=... re-trained=... stand beside the "
                    "thesis's 89%% and 93%%)")
    ad.add_argument("--config", nargs="+", metavar="SOURCE", help="the victims' env overrides, as for `toolkit "
                    "adversarial parking` (default: the committed victim's settings)")
    _add_set(ad)
    ad.add_argument("--script", metavar="JSON", help="the leaving car's settings (LeaveSlotConfig: delay_s, "
                    "speed_mps, reach_slots, random_alignment, yield_gap_m), inline JSON or a file")
    ad.add_argument("--episodes", type=int, default=2000, metavar="N", help="episodes per victim and assist mode")
    ad.add_argument("--eval-seed", type=int, default=1_000_000, metavar="N", help="seed of the first episode")
    ad.add_argument("--out", type=Path, metavar="DIR", help="run folder (default: runs/adversarial/dynamic)")
    ad.add_argument("--force", action="store_true", help="discard what --out holds when its settings differ")
    ad.add_argument("--no-progress", action="store_true", help="no progress bar on a terminal")

    ex = sub.add_parser("export", help="export a run's per-episode table as CSV or parquet")
    ex.add_argument("run", type=Path, metavar="RUN", help="run folder (or one of its seed/chunk folders)")
    ex.add_argument("--format", default="csv", help="csv or parquet (default csv)")
    ex.add_argument("--out", type=Path, metavar="PATH", help="output file, replaced atomically; - for stdout; a pipe "
                    "or /dev/null is written into, a folder or another device refused (default "
                    "RUN/export/episodes.<format>)")

    rp = sub.add_parser("report", help="assemble the thesis tables and figures from finished run folders")
    rp.add_argument("experiment", nargs="?", choices=["highway", "parking", "adversarial", "raft", "plan"],
                    help="which chapter's runs to assemble (adversarial: one adversarial highway run folder's "
                    "avoidability of collisions and episode figures; raft: Tables 5.2-5.5 from the adversarial "
                    "parking run folders under --results; plan: Tables 4.4 and 4.6's cell-size claims from the "
                    "Hybrid A* runs); none: REPORT.md and report.html of every thesis "
                    "table from the committed files under --results (default results)")
    rp.add_argument("--results", type=Path, metavar="DIR",
                    help="folder holding the run folders (default results/<experiment>, results/parking/table_4_13, "
                    "results/adversarial/table_5_1, results/adversarial/raft or results/parking/hybrid_astar; or "
                    "results)")
    rp.add_argument("--out", type=Path, metavar="DIR",
                    help="where to write (default <results>/report, or <results> without an experiment)")
    rp.add_argument("--figures", action="store_true", help="raft: also Fig. 5.5, the trajectories and a GIF of "
                    "an episode of the baseline and raft run folders' adversaries")

    fl = sub.add_parser("failures", help="which lots several parking runs, evaluated on the same lots, fail "
                        "together (markdown)")
    fl.add_argument("runs", type=Path, nargs="+", metavar="RUN", help="two or more parking run folders")
    fl.add_argument("--layout", default="perpendicular",
                    help="the evaluation layout to compare: perpendicular, skewed or parallel (default perpendicular)")

    tb = sub.add_parser("table", help="print a run's aggregated table beside the thesis's numbers (markdown)")
    tb.add_argument("runs", type=Path, nargs="+", metavar="RUN", help="one or more run folders")
    tb.add_argument("--thesis-table", default="3.4", help="3.4 (from scratch) or 3.5 (curriculum)")

    cp = sub.add_parser("compact", help="compact finished run folders for committing: evaluation chunks into one "
                        "episodes.parquet, training logs as parquet, checkpoints/ and tb/ deleted")
    cp.add_argument("runs", type=Path, nargs="+", metavar="RUN", help="one or more run folders")

    sw = sub.add_parser("sweep", help="run a grid or list of toolkit commands, or a hyperparameter search, from a "
                        "TOML/YAML file (docs/training.md#sweeps-and-searches)")
    sw.add_argument("file", type=Path, metavar="FILE", help="the sweep file, e.g. sweeps/table_3_4.toml")
    sw.add_argument("--search", type=int, metavar="N", help="run the file's [search] until its study holds N trials")
    sw.add_argument("--workers", type=int, metavar="N", help="trials at a time (default: the file's, else 1)")
    sw.add_argument("--retries", type=int, metavar="N", help="retries of a crashed trial (default: the file's, else 1)")
    sw.add_argument("--ray", action="store_true", help="trials as Ray tasks (cluster in RAY_ADDRESS, else local)")
    sw.add_argument("--storage", metavar="URL", help="the search's study database (default: sqlite in the folder)")
    sw.add_argument("--out", type=Path, metavar="DIR", help="sweep folder (default: the file's, else runs/sweeps/NAME)")
    from toolkit.experiments.plan import add_plan_parser

    add_plan_parser(sub, _Help)
    from toolkit.experiments.demos import add_demos_parser

    add_demos_parser(sub, _Help, _add_set)
    from toolkit.reproduce import add_parser as add_reproduce_parser

    add_reproduce_parser(sub, _Help)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    parser = build_parser()
    args = parser.parse_args(argv)
    record_command(sys.argv[1:] if argv is None else argv)
    try:
        code = _dispatch(args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler, not at interpreter exit
        return code
    except BrokenPipeError:  # `toolkit table ... | head`: the reader has what it wanted
        with contextlib.suppress(OSError):  # Python's flush at exit must not complain either
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except ToolkitError as exc:
        print(f"toolkit: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("toolkit: interrupted; rerun the same command (with --resume for training) to continue",
              file=sys.stderr)
        return 130


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "highway":
        return _highway(args)
    if args.command == "parking":
        return _parking(args)
    if args.command == "adversarial" and args.scene == "dynamic":
        return _adversarial_dynamic(args)
    if args.command == "adversarial":
        return _adversarial_parking(args) if args.scene == "parking" else _adversarial_highway(args)
    if args.command == "export":
        from toolkit.evaluation.export import check_format, export_table

        fmt = check_format(args.format)
        written = export_table(_run_episodes(args.run), fmt, args.out or args.run / "export" / f"episodes.{fmt}")
        if written is not None:  # a file; a table streamed to stdout or a pipe is all the output there is
            print(written)
        return 0
    if args.command == "table":
        return _table(args)
    if args.command == "reproduce":
        from toolkit.reproduce import main_reproduce

        return main_reproduce(args)
    if args.command == "demos":
        return _demos(args)
    if args.command == "plan":
        from toolkit.experiments.plan import main_plan

        return main_plan(args)
    if args.command == "compact":
        from toolkit.evaluation.compact import compact_run

        for run in args.runs:
            print(compact_run(run).summary())
        return 0
    if args.command == "failures":
        from toolkit.experiments.parking_report import shared_failures

        print(shared_failures(args.runs, args.layout))
        return 0
    if args.command == "sweep":
        from toolkit.sweep import run_sweep

        return run_sweep(args)
    if args.command == "report" and args.experiment is None:
        from toolkit.report import build_report

        for path in build_report(args.results or Path("results"), args.out):
            print(path)
        return 0
    if args.command == "report":
        from toolkit.experiments.adversarial_highway import build_adversarial_report
        from toolkit.experiments.highway_report import build_highway_report
        from toolkit.experiments.parking_report import build_parking_report
        from toolkit.experiments.plan_report import build_plan_report
        from toolkit.experiments.raft_report import build_raft_report

        build = {"highway": build_highway_report, "parking": build_parking_report,
                 "adversarial": build_adversarial_report, "raft": build_raft_report,
                 "plan": build_plan_report}[args.experiment]
        default = {"adversarial": Path("results") / "adversarial" / "table_5_1",
                   "raft": Path("results") / "adversarial" / "raft",
                   "parking": Path("results") / "parking" / "table_4_13",
                   "plan": Path("results") / "parking" / "hybrid_astar"}
        results = args.results or default.get(args.experiment, Path("results") / args.experiment)
        if args.figures:
            if args.experiment != "raft":
                raise ToolkitError("--figures is for `toolkit report raft`")
            build = functools.partial(build_raft_report, figures=True)
        for path in build(results, args.out or results / "report"):
            print(path)
        return 0
    raise ToolkitError(f"unknown command {args.command!r}")


def _highway(args: argparse.Namespace) -> int:
    from toolkit.experiments.highway import HighwayRun, run_highway
    from toolkit.experiments.options import EVAL_BASE_SEED, EVAL_EPISODES
    from toolkit.training.config import PPOConfig

    chosen, env_base = _as_trained(args, "highway", {"style": "--style", "actions": "--actions"})
    resolved = _overrides(args, "highway", env_base)
    overrides = resolved.env
    ppo = PPOConfig().with_overrides(resolved.ppo) if resolved.ppo else PPOConfig()
    run = HighwayRun(
        **_given(**chosen), timesteps=args.timesteps, seeds=tuple(args.seed),
        n_envs=args.n_envs, eval_episodes=EVAL_EPISODES if args.eval_episodes is None else args.eval_episodes,
        model=args.model, from_model=args.from_model, out=args.out, resume=args.resume,
        progress=not args.no_progress, env_overrides=overrides, ray=args.ray, deterministic=not args.stochastic,
        ppo=ppo, eval_seed=EVAL_BASE_SEED if args.eval_seed is None else args.eval_seed,
        force=args.force, keep_checkpoints=args.keep_checkpoints, checkpoint_every=args.checkpoint_every,
    )
    run_highway(run)
    _print_run(run.tables_dir)
    return 0


def _parking(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from toolkit.experiments.options import EVAL_BASE_SEED, EVAL_EPISODES
    from toolkit.experiments.parking import LAYOUTS, THESIS_PPO, ParkingRun, run_parking

    try:
        net = tuple(int(w) for w in args.net.split(","))
    except ValueError:
        raise ToolkitError(f"--net takes comma-separated layer widths like 512,512, got {args.net!r}") from None
    if not net or min(net) < 1:
        raise ToolkitError(f"--net layer widths must be positive, got {args.net!r}")
    ppo = replace(THESIS_PPO, net_arch=net)
    chosen, env_base = _as_trained(args, "parking", {"layout": "--layout", "observation": "--observation"})
    resolved = _overrides(args, "parking", env_base)
    if resolved.ppo:
        ppo = ppo.with_overrides(resolved.ppo)
    eval_layouts = tuple(LAYOUTS if args.eval_layouts == ["all"] else args.eval_layouts or ())
    run = ParkingRun(
        **_given(layout=chosen["layout"], observation_mode=chosen["observation"]), timesteps=args.timesteps,
        seeds=tuple(args.seed), n_envs=args.n_envs,
        eval_episodes=EVAL_EPISODES if args.eval_episodes is None else args.eval_episodes,
        eval_layouts=eval_layouts, model=args.model, from_model=args.from_model, out=args.out,
        resume=args.resume, progress=not args.no_progress, ray=args.ray, curriculum=not args.no_curriculum,
        ppo=ppo,
        env_overrides=resolved.env, deterministic=not args.stochastic,
        sample_when_held=args.stochastic_when_held, std_scale=args.std_scale,
        eval_seed=EVAL_BASE_SEED if args.eval_seed is None else args.eval_seed,
        force=args.force, keep_checkpoints=args.keep_checkpoints, checkpoint_every=args.checkpoint_every,
        level=args.level, one_lot=args.one_lot,
        from_demos=args.from_demos, bc_epochs=args.bc_epochs,
    )
    run_parking(run)
    _print_run(run.tables_dir)
    return 0


def _demos(args: argparse.Namespace) -> int:
    from toolkit.experiments.demos import main_demos

    resolved = _overrides(argparse.Namespace(config=args.config, ppo=None, set=args.set), "parking")
    if resolved.ppo:
        raise ToolkitError(f"toolkit demos records in an env; --set ppo.* ({', '.join(resolved.ppo)}) is a PPO "
                           "setting of toolkit parking")
    return main_demos(args, resolved.env)


def _adversarial_highway(args: argparse.Namespace) -> int:
    from toolkit.adversarial.loop import StopRule
    from toolkit.experiments.adversarial_highway import AdversarialHighwayRun, run_adversarial_highway
    from toolkit.training.config import PPOConfig

    if args.stop_window < 1:
        raise ToolkitError(f"--stop-window must be at least 1, got {args.stop_window}")
    adversary_stop = (StopRule("victim_collided", args.adversary_stop, args.stop_window)
                      if args.adversary_stop > 0 else None)
    victim_stop = (StopRule("collision", args.victim_stop, args.stop_window, above=False)
                   if args.victim_stop >= 0 else None)
    resolved = _overrides(args, "adversarial highway")
    run = AdversarialHighwayRun(
        victim=args.victim, seeds=tuple(args.seed), cycles=args.cycles,
        victim_config=resolved.env,
        adversary_timesteps=args.adversary_timesteps, victim_timesteps=args.victim_timesteps,
        adversary_stop=adversary_stop, victim_stop=victim_stop, reattack=args.reattack,
        ppo=PPOConfig().with_overrides(resolved.ppo) if resolved.ppo else PPOConfig(),
        n_envs=args.n_envs, eval_episodes=args.eval_episodes, eval_seed=args.eval_seed, out=args.out,
        resume=args.resume, force=args.force, progress=not args.no_progress, ray=args.ray,
        keep_checkpoints=args.keep_checkpoints, checkpoint_every=args.checkpoint_every,
    )
    run_adversarial_highway(run)
    _print_run(run.out_dir)
    return 0


def _adversarial_parking(args: argparse.Namespace) -> int:
    from toolkit.adversarial.loop import StopRule
    from toolkit.experiments.adversarial_parking import (
        ADVERSARY_PPO,
        VICTIM_PPO,
        VICTIM_RECIPE,
        AdversarialParkingRun,
        run_adversarial_parking,
    )

    if args.stop_window < 1:
        raise ToolkitError(f"--stop-window must be at least 1, got {args.stop_window}")
    victim_stop = StopRule("is_success", args.victim_stop, args.stop_window) if args.victim_stop >= 0 else None
    resolved = _overrides(args, "adversarial parking", env_base=VICTIM_RECIPE)
    ppo = resolved.ppo
    run = AdversarialParkingRun(
        victim=args.victim, adversary=args.adversary, seeds=tuple(args.seed), cycles=args.cycles,
        reward=args.reward, omega=args.omega,
        victim_config=resolved.env,
        adversary_timesteps=args.adversary_timesteps, victim_timesteps=args.victim_timesteps,
        victim_stop=victim_stop, adversary_ppo=ADVERSARY_PPO.with_overrides(ppo),
        victim_ppo=VICTIM_PPO.with_overrides(ppo), n_envs=args.n_envs, eval_episodes=args.eval_episodes,
        static_episodes=args.static_episodes, eval_seed=args.eval_seed, out=args.out, resume=args.resume,
        force=args.force, progress=not args.no_progress, ray=args.ray, keep_checkpoints=args.keep_checkpoints,
        checkpoint_every=args.checkpoint_every, guard_episodes=args.guard_episodes, guard_every=args.guard_every,
        reattack=args.reattack,
    )
    run_adversarial_parking(run)
    _print_run(run.out_dir)
    return 0


def _adversarial_dynamic(args: argparse.Namespace) -> int:
    from toolkit.experiments.adversarial_dynamic import DynamicTestRun, parse_victims, run_dynamic_test
    from toolkit.experiments.adversarial_parking import VICTIM_RECIPE

    resolved = _overrides(argparse.Namespace(config=args.config, ppo=None, set=args.set), "adversarial parking",
                          env_base=VICTIM_RECIPE)
    run = DynamicTestRun(victims=parse_victims(args.victim), victim_config=resolved.env,
                         script=_read_json(args.script) if args.script else {}, episodes=args.episodes,
                         eval_seed=args.eval_seed, out=args.out, force=args.force, progress=not args.no_progress)
    run_dynamic_test(run)
    _print_run(run.out_dir)
    return 0


def _as_trained(args: argparse.Namespace, experiment: str,
                options: dict[str, str]) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The settings ``options`` names (setting: its CLI option) as given, else, with --model, as the model's run
    recorded them (``toolkit.experiments.model_record``); and its recorded env overrides, the default of --config
    (None: the command's own)."""
    given = {name: getattr(args, name) for name in options}
    if args.model is None:
        return given, None
    from toolkit.experiments.model_record import recorded_settings, settled

    recorded = recorded_settings(args.model, args.seed, experiment, (*options, "env_overrides"))
    return settled(given, recorded, options, args.model), recorded.get("env_overrides")


def _given(**values: Any) -> dict[str, Any]:
    """The options given (not None); the others take the run's defaults."""
    return {name: value for name, value in values.items() if value is not None}


def _print_run(tables: Path) -> None:
    print(f"run folder: {tables}")
    if (tables / "table.md").is_file():
        print((tables / "table.md").read_text())


def _table(args: argparse.Namespace) -> int:
    import pandas as pd

    from toolkit.evaluation import THESIS_TABLES, render_comparison

    if args.thesis_table not in THESIS_TABLES:
        raise ToolkitError(f"unknown thesis table {args.thesis_table!r}; choose one of {', '.join(THESIS_TABLES)}")
    frames = []
    for run in args.runs:
        path = run / "aggregated.csv"
        if not path.is_file():
            raise ToolkitError(f"no aggregated table in {run} (run the experiment first)")
        frames.append(pd.read_csv(path))
    print(render_comparison(pd.concat(frames, ignore_index=True), THESIS_TABLES[args.thesis_table]))
    return 0


def _run_episodes(run: Path) -> pd.DataFrame:
    """The per-episode table of a chunk folder, or of a whole run folder: its chunks (any depth) merged in memory,
    so that export writes its one output file and nothing else."""
    from toolkit.evaluation import read_episodes
    from toolkit.experiments.common import collect_episodes

    if (run / "episodes.csv").is_file() or not run.is_dir():
        return read_episodes(run)
    pattern = "seed*/eval/*/chunk*" if any(run.glob("seed*/eval/*/chunk*")) else "seed*/eval/chunk*"
    return collect_episodes(run, pattern)


def _read_json(source: str | Path) -> dict:
    """A JSON object from inline text (starting with ``{``) or from the file named."""
    from toolkit.presets import read_json

    return read_json(source)


def _overrides(args: argparse.Namespace, command: str, env_base: dict | None = None) -> Overrides:
    """``--config``, ``--ppo`` and ``--set`` layered into one env and one PPO override dict
    (``toolkit.presets.Overrides``); ``env_base`` stands for an absent --config."""
    from toolkit.presets import resolve_command

    return resolve_command(command, args.config, args.ppo, args.set, env_base)


if __name__ == "__main__":
    sys.exit(main())
