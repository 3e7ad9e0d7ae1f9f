"""The learned baseline: a smoke training run that resumes, and the ``learned`` strategy
running its policy through explore; without a policy, ``learned`` is one line and exit 2."""

import contextlib
import io
import json

import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("ap_gym")
pytest.importorskip("sb3_contrib")

from actor_drake.cli import main  # noqa: E402

pytestmark = pytest.mark.slow

SMOKE = ["--steps", "8", "--n-steps", "4", "--batch-size", "4", "--max-actions", "3", "--candidates", "10",
         "--checkpoint-every", "4", "--category", "can"]


def run_cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("policy")
    code, printed, err = run_cli(["train-policy", "--out", str(run), *SMOKE])
    assert code == 0, err
    return run, printed


def test_a_smoke_training_writes_a_policy_with_its_settings(trained):
    run, printed = trained
    settings = json.loads((run / "policy.json").read_text())
    assert settings["num_candidates"] == 10 and settings["max_actions"] == 3 and settings["steps"] >= 8
    assert json.loads((run / "progress.json").read_text())["steps"] == settings["steps"]
    assert "wrote" in printed


def test_training_resumes_from_its_checkpoint(trained, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(trained[0], run)
    before = json.loads((run / "progress.json").read_text())["steps"]
    more = ["12" if value == "8" else value for value in SMOKE]  # four more steps
    code, printed, err = run_cli(["train-policy", "--out", str(run), *more])
    assert code == 0, err
    assert f"resuming from {run / 'checkpoint.zip'} at {before} steps" in printed
    assert json.loads((run / "policy.json").read_text())["steps"] >= 12 > before


def test_the_learned_strategy_runs_its_policy_through_explore(trained, tmp_path, monkeypatch):
    monkeypatch.setenv("ACTOR_DRAKE_POLICY", str(trained[0] / "policy.zip"))
    out = tmp_path / "out"
    code, printed, err = run_cli(["explore", "--object", "can", "--strategy", "learned", "--contact", "quasi-static",
                                  "--actions", "2", "--no-html", "--out", str(out)])
    assert code == 0, err
    assert "can (can), learned: 2 actions" in printed


def test_learned_without_a_policy_is_one_line_and_exit_2(tmp_path, monkeypatch):
    monkeypatch.setenv("ACTOR_DRAKE_POLICY", str(tmp_path / "none.zip"))
    code, _, err = run_cli(["explore", "--object", "can", "--strategy", "learned", "--out", str(tmp_path / "out")])
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "the learned strategy has no policy at" in err and "train-policy" in err
