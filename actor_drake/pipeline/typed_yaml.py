"""Read and write a tree of frozen config dataclasses as plain YAML mappings, naming a bad
setting by its path (``explore.planner.n_nbt: ...``).

``pydrake.common.yaml.yaml_load_typed`` fills a default-constructed object field by field
with ``setattr``: it cannot fill the systems' frozen configs (``PlannerConfig``,
``EpisodeConfig``, ``EstimatorConfig``...), would skip their ``__post_init__`` checks, and
cannot read field types written as strings (``from __future__ import annotations``). This
reader builds each dataclass with its constructor instead, so every check runs, and a
failing one is reported under the path of the dataclass it checks. The types it reads are
the ones the configs use: bool, int, float, str, ``X | None``, ``tuple[X, ...]`` and nested
dataclasses.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing

from actor_drake.errors import ConfigError


@functools.lru_cache(maxsize=None)
def field_types(cls) -> dict:
    """The resolved type of each field of the dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}


def _optional_of(kind):
    """``X`` when ``kind`` is ``X | None``, else None."""
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(kind)) == 2:
            return args[0]
    return None


def from_mapping(cls, data, path: str, base=None):
    """The dataclass ``cls`` built from ``data``, a mapping naming only what differs from
    ``base`` (default: ``cls()``; a parent's default for its field, e.g. the explore job's
    estimator on the table, stays the default of a section that names a few settings).
    ``None`` or empty: ``base``. Raises :class:`ConfigError` naming the first unknown key,
    mistyped value or failed check by its path under ``path``."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of settings, got {data!r}")
    kinds = field_types(cls)
    unknown = sorted(set(data) - set(kinds))
    if unknown:
        raise ConfigError(f"{path}.{unknown[0]}: unknown setting; known: {', '.join(kinds)}")
    try:
        base = cls() if base is None else base
    except (ConfigError, TypeError, ValueError) as error:
        raise ConfigError(check_message(cls, str(error), path)) from None
    values = {name: _value(kinds[name], data[name], f"{path}.{name}", getattr(base, name)) for name in data}
    try:
        return dataclasses.replace(base, **values)
    except (ConfigError, TypeError, ValueError) as error:
        raise ConfigError(check_message(cls, str(error), path)) from None


def check_message(cls, message: str, path: str) -> str:
    """A failed check of the dataclass ``cls`` at ``path``, named by the field it is about
    when one of its first words names one (``n_nbt must be...`` is ``path.n_nbt: must be...``)."""
    if message.startswith(f"{path}.") or message.startswith(f"{path}:"):
        return message  # already named by a nested section
    words = message.split(" ", 4)
    for i, word in enumerate(words[:4]):
        if word in field_types(cls):
            # "n_nbt must be..." reads "path.n_nbt: must be..."; other messages are kept whole
            rest = " ".join(words[1:]) if i == 0 and words[1:2] == ["must"] else message
            return f"{path}.{word}: {rest}"
    return f"{path}: {message}"


def _value(kind, value, path: str, base=None):
    inner = _optional_of(kind)
    if inner is not None:
        return None if value is None else _value(inner, value, path, base)
    if dataclasses.is_dataclass(kind):
        return from_mapping(kind, value, path, base)
    if typing.get_origin(kind) is tuple:
        item_kind = typing.get_args(kind)[0]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        return tuple(_value(item_kind, item, f"{path}[{i}]") for i, item in enumerate(value))
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, str) and value.lower().lstrip("+-.") in ("nan", "inf"):
            return float(value.replace(".", ""))  # YAML's nan and inf as Drake's reader takes them
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    raise ConfigError(f"{path}: settings of type {kind} cannot be read from YAML")


def to_mapping(node) -> dict:
    """Every field of the dataclass tree ``node`` (defaults included) as plain YAML values:
    what :func:`from_mapping` reads back to an equal tree."""
    return {name: _plain(getattr(node, name)) for name in field_types(type(node))}


def _plain(value):
    if dataclasses.is_dataclass(value):
        return to_mapping(value)
    if isinstance(value, (tuple, list)):
        return [_plain(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return value  # YAML writes .inf / .nan
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        return value.item()  # a numpy scalar
    return value


__all__ = ["check_message", "field_types", "from_mapping", "to_mapping"]
