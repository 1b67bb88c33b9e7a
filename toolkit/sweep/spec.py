"""The sweep file (TOML, or YAML when pyyaml is installed) as typed dataclasses, checked before any work.

A sweep is a list of experiments, each one of the toolkit's own commands with its options: the keys of a block
are the command's CLI options (``eval-episodes`` or ``eval_episodes``), checked against the CLI's own parser, so
a sweep can say nothing the command line cannot. ``[[grid]]`` blocks expand every list into an axis (a nested
list is one list value, e.g. ``seed = [[0, 1, 2]]`` for three seeds in one run folder); ``[[trial]]`` blocks are
one experiment each, lists passed as they are. ``[search]`` declares a hyperparameter search (``search.py``).
Every mistake is refused with one line naming the file, the block and the key.
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from toolkit.errors import ToolkitError

COMMANDS = ("highway", "parking", "adversarial highway", "adversarial parking")
# Options the sweep sets itself: the trial's folder, resuming, and no bars in a log.
RESERVED = ("out", "resume", "force", "ray", "no_progress", "help")
JSON_OPTIONS = ("config", "ppo")  # options taking JSON: a TOML table is passed as inline JSON
DOTTED_CONFIG = ("parking", "adversarial parking")  # their --config takes dotted keys, the others nested objects
SWEEP_KEYS = ("name", "out", "workers", "retries")
BLOCK_KEYS = ("command", "name", "cpus")
SEARCH_KEYS = ("command", "name", "cpus", "metric", "direction", "stages", "stage-episodes", "storage",
               "startup-trials", "sampler-seed", "params")
PARAM_KEYS = ("low", "high", "log", "step", "choices")


@dataclass(frozen=True)
class Param:
    """One searched setting: a float or int range (``low``/``high``, ``log``, ``step``) or ``choices``."""

    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple[Any, ...] = ()

    @property
    def is_int(self) -> bool:
        return not self.choices and all(isinstance(v, int) for v in (self.low, self.high, self.step or 1))


@dataclass(frozen=True)
class Block:
    """One ``[[grid]]`` or ``[[trial]]`` entry: a command, its fixed options and its axes."""

    command: str
    options: dict[str, Any]  # dest -> value, fixed for every trial of the block
    axes: dict[str, list[Any]]  # dest -> values; the block's trials are their product
    name: str  # prefix of its trials' names
    cpus: float = 1.0

    def expand(self) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        """(options, the axis values that name the trial) of each trial, in the file's order."""
        keys = list(self.axes)
        combos = itertools.product(*(self.axes[k] for k in keys)) if keys else [()]
        return [({**self.options, **dict(zip(keys, c, strict=True))}, dict(zip(keys, c, strict=True)))
                for c in combos]


@dataclass(frozen=True)
class Search:
    """``[search]``: what to vary (``params``), what to optimise, how often to evaluate for pruning."""

    command: str
    options: dict[str, Any]
    params: dict[str, Param]
    metric: str  # a per-episode column; its mean (a rate in % for a yes/no column) over the trial's episodes
    direction: str = "maximize"
    stages: int = 1  # training cut into this many --resume stages, each evaluated and reported to the pruner
    stage_episodes: int = 20  # evaluation episodes after each stage but the last
    storage: str | None = None  # database URL; default sqlite file study.db in the sweep folder
    startup_trials: int = 2  # trials run to the end before the median pruner stops any
    sampler_seed: int | None = None
    name: str = "search"
    cpus: float = 1.0


@dataclass(frozen=True)
class SweepSpec:
    """A whole sweep file."""

    source: Path
    name: str
    out: Path
    workers: int = 1
    retries: int = 1
    blocks: tuple[Block, ...] = ()
    search: Search | None = None


def load_spec(path: Path) -> SweepSpec:
    """Read and check a sweep file; every problem is one ``ToolkitError`` line."""
    if not path.is_file():
        raise ToolkitError(f"sweep file not found: {path}")
    raw = _read(path)
    where = str(path)
    _known(raw, ("sweep", "grid", "trial", "search"), where)
    head = _table(raw.get("sweep", {}), f"{where}: [sweep]")
    _known(head, SWEEP_KEYS, f"{where}: [sweep]")
    name = _typed(head.get("name", path.stem), str, f"{where}: [sweep] name")
    workers = _typed(head.get("workers", 1), int, f"{where}: [sweep] workers")
    retries = _typed(head.get("retries", 1), int, f"{where}: [sweep] retries")
    if workers < 1 or retries < 0:
        raise ToolkitError(f"{where}: [sweep] workers must be >= 1 and retries >= 0")
    out = Path(_typed(head.get("out", str(Path("runs") / "sweeps" / name)), str, f"{where}: [sweep] out"))
    blocks = []
    for kind in ("grid", "trial"):
        entries = raw.get(kind, [])
        if not isinstance(entries, list):
            raise ToolkitError(f"{where}: [[{kind}]] must be a list of tables (write [[{kind}]], not [{kind}])")
        for i, entry in enumerate(entries, 1):
            blocks.append(_block(_table(entry, f"{where}: [[{kind}]] {i}"), kind == "grid", f"{where}: [[{kind}]] {i}"))
    search = _search(_table(raw["search"], f"{where}: [search]"), f"{where}: [search]") if "search" in raw else None
    if not blocks and search is None:
        raise ToolkitError(f"{where}: no [[grid]], [[trial]] or [search] to run")
    return SweepSpec(path, name, out, workers, retries, tuple(blocks), search)


def command_options(command: str) -> dict[str, argparse.Action]:
    """The CLI's options of ``command`` by dest (from ``toolkit.cli.build_parser``, the one source of truth)."""
    from toolkit.cli import build_parser

    parser: argparse.ArgumentParser = build_parser()
    for word in command.split():
        parser = _subparsers(parser)[word]
    return {a.dest: a for a in parser._actions if a.option_strings and a.dest not in RESERVED}


def option_argv(actions: dict[str, argparse.Action], options: dict[str, Any]) -> list[str]:
    """The argv tokens of checked options (a flag only when true, a table as inline JSON)."""
    argv: list[str] = []
    for dest, value in options.items():
        flag = actions[dest].option_strings[-1]
        if actions[dest].nargs == 0:
            argv += [flag] if value else []
        elif isinstance(value, dict):
            argv += [flag, json.dumps(value, sort_keys=True)]
        elif isinstance(value, list):
            argv += [flag, *map(str, value)]
        else:
            argv += [flag, str(value)]
    return argv


def _read(path: Path) -> dict[str, Any]:
    text = path.read_text()
    if path.suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise ToolkitError(f"{path}: YAML sweep files need pyyaml (pip install pyyaml); or write TOML") from None
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ToolkitError(f"{path} is not valid YAML: {str(exc).splitlines()[0]}") from None
        return _table(value or {}, str(path))
    try:
        import tomllib  # the standard library's from Python 3.11
    except ModuleNotFoundError:
        try:
            import tomli as tomllib  # the same parser for Python 3.10
        except ModuleNotFoundError:
            raise ToolkitError(f"{path}: TOML sweep files need Python >= 3.11 or tomli (pip install tomli)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ToolkitError(f"{path} is not valid TOML: {exc}") from None


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _command(entry: dict[str, Any], where: str) -> str:
    command = entry.get("command")
    if not isinstance(command, str) or " ".join(command.split()) not in COMMANDS:
        raise ToolkitError(f"{where}: command must be one of {', '.join(map(repr, COMMANDS))}, got {command!r}")
    return " ".join(command.split())


def _block(entry: dict[str, Any], grid: bool, where: str) -> Block:
    command = _command(entry, where)
    actions = command_options(command)
    options: dict[str, Any] = {}
    axes: dict[str, list[Any]] = {}
    for key, value in entry.items():
        if key in BLOCK_KEYS:
            continue
        dest = _dest(key, actions, command, where)
        if grid and isinstance(value, list):
            if not value:
                raise ToolkitError(f"{where}: {key} is an empty list (a grid axis needs at least one value)")
            axes[dest] = [_check(actions[dest], v, f"{where}: {key}") for v in value]
        else:
            options[dest] = _check(actions[dest], value, f"{where}: {key}")
    name = _typed(entry.get("name", command.replace(" ", "-")), str, f"{where}: name")
    cpus = _number(entry.get("cpus", 1), f"{where}: cpus")
    return Block(command, options, axes, name, cpus)


def _search(entry: dict[str, Any], where: str) -> Search:
    command = _command(entry, where)
    actions = command_options(command)
    options: dict[str, Any] = {}
    for key, value in entry.items():
        if key not in SEARCH_KEYS:
            dest = _dest(key, actions, command, where)
            options[dest] = _check(actions[dest], value, f"{where}: {key}")
    params_raw = _table(entry.get("params", {}), f"{where}.params")
    if not params_raw:
        raise ToolkitError(f"{where}: [search.params] declares no setting to search")
    params = {key: _param(key, value, command, actions, f"{where}.params: {key}") for key, value in params_raw.items()}
    metric = entry.get("metric")
    if not isinstance(metric, str) or not metric:
        raise ToolkitError(f"{where}: metric (a per-episode column, e.g. 'return' or 'collided') is required")
    direction = entry.get("direction", "maximize")
    if direction not in ("maximize", "minimize"):
        raise ToolkitError(f"{where}: direction must be 'maximize' or 'minimize', got {direction!r}")
    stages = _typed(entry.get("stages", 1), int, f"{where}: stages")
    stage_episodes = _typed(entry.get("stage-episodes", 20), int, f"{where}: stage-episodes")
    startup = _typed(entry.get("startup-trials", 2), int, f"{where}: startup-trials")
    if stages < 1 or stage_episodes < 1 or startup < 0:
        raise ToolkitError(f"{where}: stages and stage-episodes must be >= 1, startup-trials >= 0")
    if stages > 1 and "timesteps" not in options:
        raise ToolkitError(f"{where}: stages > 1 cuts --timesteps into stages: set timesteps")
    storage = entry.get("storage")
    if storage is not None:
        _typed(storage, str, f"{where}: storage")
    seed = entry.get("sampler-seed")
    if seed is not None:
        _typed(seed, int, f"{where}: sampler-seed")
    return Search(command, options, params, metric, direction, stages, stage_episodes, storage, startup, seed,
                  _typed(entry.get("name", "search"), str, f"{where}: name"), _number(entry.get("cpus", 1), where))


def _param(key: str, value: Any, command: str, actions: dict[str, argparse.Action], where: str) -> Param:
    head = key.split(".")[0]
    if head in JSON_OPTIONS and "." in key:
        pass  # a field inside --ppo or --config: the command checks it when the trial starts
    else:
        dest = _dest(key, actions, command, where.rsplit(":", 1)[0])
        if actions[dest].type not in (int, float):
            raise ToolkitError(f"{where}: only numeric options, ppo.<field> or config.<key> can be searched")
    table = _table(value, where)
    _known(table, PARAM_KEYS, where)
    if "choices" in table:
        choices = table["choices"]
        if not isinstance(choices, list) or not choices:
            raise ToolkitError(f"{where}: choices must be a non-empty list")
        return Param(choices=tuple(choices))
    if "low" not in table or "high" not in table:
        raise ToolkitError(f"{where}: give low and high, or choices")
    low, high = _number(table["low"], f"{where}.low"), _number(table["high"], f"{where}.high")
    if not low < high:
        raise ToolkitError(f"{where}: low must be below high, got {low} and {high}")
    log = table.get("log", False)
    if not isinstance(log, bool) or (log and low <= 0):
        raise ToolkitError(f"{where}: log must be true or false, and a log range positive")
    step = table.get("step")
    return Param(table["low"], table["high"], log, None if step is None else _number(step, f"{where}.step"))


def _dest(key: str, actions: dict[str, argparse.Action], command: str, where: str) -> str:
    dest = key.replace("-", "_")
    if dest in RESERVED:
        raise ToolkitError(f"{where}: {key} is set by the sweep itself (each trial gets its own run folder)")
    if dest not in actions:
        known = ", ".join(sorted(a.option_strings[-1].lstrip("-") for a in actions.values()))
        raise ToolkitError(f"{where}: unknown key {key!r} for `toolkit {command}`; known: {known}")
    return dest


def _check(action: argparse.Action, value: Any, where: str) -> Any:
    """``value`` if the CLI option would take it, else one line saying what it takes."""
    if action.nargs == 0:
        return _typed(value, bool, where)
    if action.nargs in ("+", "*") and isinstance(value, list):
        if not value:
            raise ToolkitError(f"{where}: an empty list")
        return [_scalar(action, v, where) for v in value]
    if action.dest in JSON_OPTIONS and isinstance(value, dict):
        return value
    return _scalar(action, value, where)


def _scalar(action: argparse.Action, value: Any, where: str) -> Any:
    if action.type is int:
        value = _typed(value, int, where)
    elif action.type is float:
        value = _number(value, where)
    else:
        value = _typed(value, str, where)
    if action.choices is not None and value not in action.choices:
        raise ToolkitError(f"{where}: {value!r} is not one of {', '.join(map(repr, action.choices))}")
    return value


def _typed(value: Any, kind: type, where: str) -> Any:
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ToolkitError(f"{where} must be {_KIND_NAMES[kind]}, got {value!r}")
    return value


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ToolkitError(f"{where} must be a number, got {value!r}")
    return value


def _table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ToolkitError(f"{where} must be a table of keys, got {value!r}")
    return value


def _known(table: dict[str, Any], keys: tuple[str, ...], where: str) -> None:
    unknown = [k for k in table if k not in keys]
    if unknown:
        raise ToolkitError(f"{where}: unknown key {unknown[0]!r}; known: {', '.join(keys)}")


_KIND_NAMES = {bool: "true or false", int: "an integer", str: "a string", float: "a number"}

