"""The ``actor-drake`` command line: a thin layer over the Python API.

Each module in this package is one sub-command and defines ``register(subparsers)``,
which adds its parser and sets ``func`` (called with the parsed arguments, returning
an exit code or None). Modules are discovered, so adding a command touches one file.
Heavy imports (drake, torch) happen inside ``func`` so that ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import warnings

from actor_drake.errors import ActorError

#: Exit status of bad input (argparse's own) and of an interrupt (128 + SIGINT).
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, like every other bad-input error."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="actor-drake",
        description="Active tactile reconstruction and pose estimation of transparent objects, in Drake.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    package_dir = os.path.dirname(__file__)
    for info in sorted(pkgutil.iter_modules([package_dir]), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(subparsers)
    return parser


def _one_line_warnings(command: str):
    """Print warnings as one line each on stderr, named by the command."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"actor-drake {command}: warning: {str(message).splitlines()[0]}", file=sys.stderr)

    return show


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit status: 0 done, 1 done with failures reported,
    2 bad input (one line on stderr naming the problem), 130 interrupted."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit:  # --help (0) or a bad argument (2, already printed)
        return exit.code if isinstance(exit.code, int) else EXIT_BAD_INPUT
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warnings(args.command)
    try:
        code = args.func(args)
    except ActorError as error:
        print(f"actor-drake {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FileNotFoundError as error:
        print(f"actor-drake {args.command}: error: file not found: {error.filename or error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:  # a user path the command's own checks did not foresee
        where = f"{error.filename}: " if error.filename else ""
        print(f"actor-drake {args.command}: error: {where}{error.strerror or error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"actor-drake {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        warnings.showwarning = shown
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
