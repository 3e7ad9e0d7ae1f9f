"""Helpers of the tests that run ``actor-drake evaluate`` in-process and read its CSV files."""

import contextlib
import csv
import io

from actor_drake.cli import main


def csv_rows(path) -> list[dict]:
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def run_cli(argv) -> tuple[int, str]:
    """The exit code and what the command printed on stdout."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(argv)
    return code, printed.getvalue()
