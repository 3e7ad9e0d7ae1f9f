"""The README shows only what exists: every ``actor-drake`` sub-command and flag it names is
one the parser knows, and its Python examples run."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
FENCE = re.compile(r"```(\w*)\n(.*?)```", re.S)
INLINE = re.compile(r"`([^`\n]+)`")
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
#: Placeholders the README writes where a sub-command goes.
PLACEHOLDERS = {"COMMAND", "NAME"}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(actions[0].choices) if actions else {}


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {option for action in parser._actions for option in action.option_strings}


def _code_texts() -> list[str]:
    """Every fenced block's lines and every inline code span (the README's tables are spans)."""
    blocks = [line for _, body in FENCE.findall(README) for line in body.splitlines()]
    prose = FENCE.sub("", README)
    return blocks + INLINE.findall(prose)


def command_uses(commands: set[str]) -> list[tuple[str, list[str], str]]:
    """``(sub-command, words after it, where)`` for each use: ``actor-drake SUB ...`` anywhere
    in code, or a code span that starts with a sub-command's name (the command table's rows)."""
    uses = []
    for text in _code_texts():
        text = text.replace("\\|", "|")
        for match in re.finditer(r"actor-drake\s+(\S+)(.*)", text):
            uses.append((match.group(1).rstrip(":"), match.group(2).split("#")[0].split(), text))
        words = text.split()
        if words and words[0] in commands and "actor-drake" not in text:
            uses.append((words[0], words[1:], text))
    return uses


def _check(parser: argparse.ArgumentParser, sub: str, words: list[str], where: str) -> list[str]:
    problems = []
    subs = _subparsers(parser)
    if sub not in subs:
        return [] if sub in PLACEHOLDERS else [f"{where!r}: no sub-command {sub!r}"]
    command = subs[sub]
    nested = _subparsers(command)
    segments = [segment.split() for segment in " ".join(words).split(" / ")]  # `objects list` / `objects check`
    for segment in segments:
        target = command
        if nested:
            actions = [w for w in segment if w in nested]
            if not actions and segment and not segment[0].startswith("-"):
                problems.append(f"{where!r}: {sub} has no action {segment[0]!r}")
                continue
            target = nested[actions[0]] if actions else command
        known = _options(target)
        problems += [f"{where!r}: {sub} has no option {flag}" for flag in FLAG.findall(" ".join(segment))
                     if flag not in known]
    return problems


def test_every_command_and_flag_the_readme_shows_exists():
    from actor_drake.cli import build_parser

    parser = build_parser()
    uses = command_uses(set(_subparsers(parser)))
    assert len({sub for sub, _, _ in uses}) >= 10  # the table's rows were found
    problems = [p for sub, words, where in uses for p in _check(parser, sub, words, where)]
    assert not problems, "\n".join(problems)


def test_the_checker_catches_a_flag_that_does_not_exist():
    from actor_drake.cli import build_parser

    parser = build_parser()
    assert _check(parser, "explore", ["--object", "can", "--no-such-flag"], "x") == ["'x': explore has no option --no-such-flag"]
    assert _check(parser, "objects", ["make", "--y-up"], "x") == []
    assert _check(parser, "objects", ["make", "--name", "can", "--strategy"], "x")
    assert _check(parser, "explode", [], "x")


def test_the_report_command_the_readme_shows_exists():
    from benchmarks.bench_report import build_parser

    known = _options(build_parser())
    uses = [text for text in _code_texts() if text.startswith("python -m benchmarks report")]
    assert uses
    missing = [(text, flag) for text in uses for flag in FLAG.findall(text) if flag not in known]
    assert not missing


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len([1 for kind, _ in FENCE.findall(README) if kind == "python"])))
def test_the_python_examples_run(index, tmp_path):
    """Each ``python`` block of the README, as written, in a fresh interpreter (the first runs
    two quasi-static actions: about 5 s after the imports)."""
    code = [body for kind, body in FENCE.findall(README) if kind == "python"][index]
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=180,
                            env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert result.returncode == 0, result.stderr[-2000:]
