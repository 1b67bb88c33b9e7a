"""Config dataclasses as the plain JSON values a run records in its ``run.json``, and back.

:func:`resolved` writes a config (``HighwayConfig``, ``ParkingEnvConfig``, a scene's config, the planner's) as
JSON values, paths inside the repository relative to it so that a moved checkout, or another machine, holds the
same settings. :func:`from_resolved` builds the config back from them: a mapping as its field's dataclass, a list
as the tuple the field holds (of paths, of dataclasses, ...), a relative path under the repository. A run's recorded
settings thus load into a config equal to the one that recorded them, and the env built from it runs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import types
import typing
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

from toolkit.errors import ToolkitError

REPO = Path(__file__).resolve().parents[1]  # the repository root: recorded paths are relative to it

T = TypeVar("T")


def resolved(config: Any) -> dict[str, Any]:
    """A config dataclass as plain JSON values; paths inside the repository relative to it."""
    return json.loads(json.dumps(dataclasses.asdict(config), default=_relative))


def from_resolved(cls: type[T], values: Mapping[str, Any]) -> T:
    """``cls`` from the plain ``values`` of its fields (:func:`resolved`'s, or some of them: a field not given
    takes its default, a nested dataclass given as a mapping is built the same way); an unknown key is refused."""
    return cls(**_typed_fields(cls, values))


def updated(config: T, values: Mapping[str, Any]) -> T:
    """``config`` with the fields ``values`` gives (plain values, as :func:`from_resolved` takes them), a nested
    dataclass given as a mapping updated in turn: a partial section keeps the rest of ``config``'s."""
    current = {key: getattr(config, key) for key in values if key in field_types(type(config))}
    nested = {key: updated(current[key], value) for key, value in values.items()
              if dataclasses.is_dataclass(current.get(key)) and isinstance(value, Mapping)}
    plain = _typed_fields(type(config), {k: v for k, v in values.items() if k not in nested})
    return dataclasses.replace(config, **plain, **nested)


def typed(hint: Any, value: Any) -> Any:
    """A plain (JSON) ``value`` as the type ``hint`` of the field it is for; a value that fits none of the hint's
    types is passed on as it is, for the config's own checks to refuse."""
    if value is None:
        return None
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        for arg in args:
            converted = typed(arg, value)
            if converted is not value:
                return converted
        return value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
        return from_resolved(hint, value)
    if origin is tuple and isinstance(value, list | tuple):
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(typed(args[0], item) for item in value)
        if len(args) == len(value):
            return tuple(typed(arg, item) for arg, item in zip(args, value, strict=True))
        return tuple(value)
    if hint is Path and isinstance(value, str):
        return repo_path(value)
    return value


def repo_path(value: str | Path) -> Path:
    """A path as recorded: absolute, or relative to the repository (:func:`resolved` writes in-repository paths so)."""
    path = Path(value)
    return path if path.is_absolute() else REPO / path


@cache
def field_types(cls: type) -> dict[str, Any]:
    """The init fields of a dataclass and their type hints, resolved (the modules postpone their annotations)."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}


def _typed_fields(cls: type, values: Mapping[str, Any]) -> dict[str, Any]:
    fields = field_types(cls)
    unknown = [key for key in values if key not in fields]
    if unknown:
        raise ToolkitError(f"unknown config key(s) {', '.join(map(repr, unknown))} for {cls.__name__}; known: "
                           f"{', '.join(fields)}")
    return {key: typed(fields[key], value) for key, value in values.items()}


def _relative(value: Any) -> str:
    if isinstance(value, Path):
        with contextlib.suppress(ValueError):
            return str(value.resolve().relative_to(REPO))
    return str(value)
