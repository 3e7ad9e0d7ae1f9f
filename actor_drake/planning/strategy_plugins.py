"""A user's own exploration strategy, named by where its class is.

A strategy spec is a built-in name (:data:`~actor_drake.names.BUILTIN_STRATEGIES`) or
``TARGET:ClassName``, where ``TARGET`` is a Python file (``path/to/file.py``, relative to the
working directory) or an importable module (``my_package.strategies``). The class must follow
the strategy protocol (:class:`~actor_drake.planning.planner.Strategy`): built as
``ClassName(config, bbox)`` from the planner's settings and the object's bounding box, with
``next_action(rng)`` and ``update(result)``. Every way a spec can be wrong (a missing file, an
import that fails, no such class, a class that breaks the protocol) is a
:class:`~actor_drake.errors.ConfigError` naming it, which the command line prints as one
line and exits 2 on.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import os
import re
import sys
from pathlib import Path

from actor_drake.errors import ConfigError
from actor_drake.names import BUILTIN_STRATEGIES, LEARNED_STRATEGY

#: The methods a strategy class must define (the protocol's calls).
PROTOCOL_METHODS = ("next_action", "update")


def is_plugin_spec(spec: str) -> bool:
    """Whether ``spec`` names a user's class (``TARGET:ClassName``) rather than a built-in."""
    return isinstance(spec, str) and spec not in BUILTIN_STRATEGIES and ":" in spec


def split_spec(spec: str) -> tuple[str, str]:
    """``(target, class name)`` of a plug-in spec; the last colon splits them."""
    target, _, class_name = spec.rpartition(":")
    if not target or not class_name.isidentifier():
        raise ConfigError(f"strategy {spec!r}: expected path/to/file.py:ClassName or module.name:ClassName")
    return target, class_name


def _is_file_target(target: str) -> bool:
    return target.endswith(".py") or "/" in target or os.sep in target


def strategy_label(spec: str) -> str:
    """A short name of a strategy for tables, plots and file names: a built-in's own name,
    a plug-in's class name (with a few characters of its spec's hash, so two classes of the
    same name in different files stay apart)."""
    if not is_plugin_spec(spec):
        return spec
    _, class_name = split_spec(spec)
    digest = hashlib.sha1(spec.encode()).hexdigest()[:6]
    return f"{class_name}-{digest}"


def _module_from_file(path: Path):
    # One module per file and version, under a name that cannot clash with a real one.
    resolved = path.resolve()
    name = "actor_drake_user_strategy_" + re.sub(r"\W", "_", str(resolved))
    loader_spec = importlib.util.spec_from_file_location(name, resolved)
    if loader_spec is None or loader_spec.loader is None:
        raise ConfigError(f"strategy file {path} is not a Python module")
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[name] = module  # dataclasses and pickling look the module up by name
    try:
        loader_spec.loader.exec_module(module)
    except Exception as error:
        sys.modules.pop(name, None)
        raise ConfigError(f"strategy file {path} failed to import: {type(error).__name__}: "
                          f"{_first_line(error)}") from error
    return module


def _first_line(error: BaseException) -> str:
    text = str(error)
    return text.splitlines()[0] if text else ""


def _import_target(target: str):
    if _is_file_target(target):
        path = Path(target)
        if not path.is_file():
            raise ConfigError(f"strategy file not found: {target}")
        return _module_from_file(path)
    try:
        return importlib.import_module(target)
    except ModuleNotFoundError as error:
        raise ConfigError(f"strategy module {target!r} not found ({_first_line(error)})") from error
    except Exception as error:
        raise ConfigError(f"strategy module {target!r} failed to import: {type(error).__name__}: "
                          f"{_first_line(error)}") from error


def check_strategy_class(cls, spec: str) -> type:
    """``cls`` if it follows the protocol's shape (a class, built from ``(config, bbox)``,
    with the protocol's methods); else a ConfigError naming what is missing."""
    if not inspect.isclass(cls):
        raise ConfigError(f"strategy {spec!r} is not a class (got {type(cls).__name__})")
    missing = [name for name in PROTOCOL_METHODS if not callable(getattr(cls, name, None))]
    if missing:
        raise ConfigError(f"strategy {spec!r} breaks the strategy protocol: it has no "
                          f"{' or '.join(f'{name}()' for name in missing)}")
    try:
        inspect.signature(cls).bind(object(), object())
    except TypeError as error:
        raise ConfigError(f"strategy {spec!r} breaks the strategy protocol: it must be built as "
                          f"{cls.__name__}(config, bbox) ({error})") from None
    except ValueError:  # no signature to read (a builtin type): let the call say
        pass
    return cls


@functools.lru_cache(maxsize=32)
def _load_cached(spec: str, cwd: str, mtime_ns: int) -> type:
    target, class_name = split_spec(spec)
    module = _import_target(target)
    if not hasattr(module, class_name):
        where = f"file {target}" if _is_file_target(target) else f"module {target!r}"
        raise ConfigError(f"strategy {spec!r}: no class {class_name} in {where}")
    return check_strategy_class(getattr(module, class_name), spec)


def load_strategy_class(spec: str) -> type:
    """The class a plug-in spec names, imported once per file version (see the module
    docstring); ConfigError for any problem with it."""
    target, _ = split_spec(spec)
    mtime = 0
    if _is_file_target(target) and Path(target).is_file():
        mtime = Path(target).stat().st_mtime_ns
    return _load_cached(spec, os.getcwd(), mtime)


def check_strategy_spec(spec) -> str:
    """``spec`` if it is a built-in name or loads as a plug-in; else a ConfigError."""
    if not isinstance(spec, str) or not spec:
        raise ConfigError(f"a strategy must be a name or path/to/file.py:ClassName, got {spec!r}")
    if spec == LEARNED_STRATEGY:  # its policy file must be there (none is shipped yet)
        from actor_drake.planning.learned import check_policy_available

        check_policy_available()
        return spec
    if spec in BUILTIN_STRATEGIES:
        return spec
    if not is_plugin_spec(spec):
        raise ConfigError(f"unknown strategy {spec!r}; choose one of {', '.join(BUILTIN_STRATEGIES)}, "
                          f"or name your own class as path/to/file.py:ClassName or module.name:ClassName")
    load_strategy_class(spec)
    return spec


__all__ = ["PROTOCOL_METHODS", "check_strategy_class", "check_strategy_spec", "is_plugin_spec", "load_strategy_class",
           "split_spec", "strategy_label"]
