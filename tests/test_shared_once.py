"""conftest's shared_once: a simulation several tests need runs once per session, and a run
that failed leaves nothing behind for the next to read."""

import pytest

from conftest import shared_once


def test_the_first_caller_produces_and_the_others_read_the_same_folder(tmp_path_factory):
    runs = []

    def produce(folder):
        runs.append(folder)
        (folder / "result.txt").write_text("made once")

    first = shared_once(tmp_path_factory, "test_shared_once_first", produce)
    again = shared_once(tmp_path_factory, "test_shared_once_first", produce)
    assert first == again == runs[0] and len(runs) == 1
    assert (again / "result.txt").read_text() == "made once"


def test_a_run_that_raised_is_run_again_from_an_empty_folder(tmp_path_factory):
    def broken(folder):
        (folder / "partial.txt").write_text("half")
        raise RuntimeError("the simulation broke")

    with pytest.raises(RuntimeError, match="broke"):
        shared_once(tmp_path_factory, "test_shared_once_broken", broken)
    folder = shared_once(tmp_path_factory, "test_shared_once_broken", lambda f: (f / "result.txt").write_text("ok"))
    assert sorted(p.name for p in folder.iterdir()) == ["result.txt"]
