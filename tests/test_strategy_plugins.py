"""A user's own strategy class: loaded from a file or a module, run through explore, accepted
by evaluate's settings; every bad plug-in is one line and exit 2."""

import contextlib
import io
import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from actor_drake.cli import main
from actor_drake.errors import ConfigError
from actor_drake.planning.planner import CheckedStrategy, PlannerConfig, make_planner
from actor_drake.planning.strategy_plugins import check_strategy_spec, strategy_label

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "strategies" / "top_first.py"
BOX = [[-0.03, -0.03], [0.03, 0.03]]


def run_cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def write_module(folder: Path, name: str, body: str) -> Path:
    path = folder / f"{name}.py"
    path.write_text(textwrap.dedent(body))
    return path


def test_the_example_loads_from_its_file_and_keeps_a_grid_beside_it():
    config = PlannerConfig(strategy=f"{EXAMPLE}:TopFirst", grid_height_m=0.24)
    planner = make_planner(config, BOX)
    assert isinstance(planner, CheckedStrategy)
    rng = np.random.default_rng(0)
    kinds = [planner.next_action(rng).kind for _ in range(5)]
    assert kinds[0] == "pinch" and "touch" in kinds  # the top first, then the sides
    assert planner.grid.shape == make_planner(PlannerConfig(grid_height_m=0.24), BOX).grid.shape


def test_a_module_spec_loads_the_class(tmp_path, monkeypatch):
    write_module(tmp_path, "my_strategies", """
        from actor_drake.planning.planner import RandomStrategy

        class Again(RandomStrategy):
            pass
    """)
    monkeypatch.syspath_prepend(str(tmp_path))
    planner = make_planner(PlannerConfig(strategy="my_strategies:Again"), BOX)
    # A strategy that keeps its own grid is shown as it is.
    assert planner.grid is planner.strategy.grid
    assert planner.next_action(np.random.default_rng(1)).kind in ("touch", "pinch")


@pytest.mark.parametrize("spec, message", [
    ("no-such-strategy", "unknown strategy 'no-such-strategy'"),
    ("missing/file.py:A", "strategy file not found: missing/file.py"),
    (f"{EXAMPLE}:Nope", "no class Nope in file"),
    ("no_such_module_xyz:A", "strategy module 'no_such_module_xyz' not found"),
    ("actor_drake.names:STRATEGIES", "is not a class"),
])
def test_bad_specs_name_the_problem(spec, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(".", r"\.")):
        check_strategy_spec(spec)


def test_a_class_without_the_protocol_methods_or_constructor_is_refused(tmp_path):
    path = write_module(tmp_path, "broken", """
        class NoUpdate:
            def __init__(self, config, bbox):
                pass
            def next_action(self, rng):
                return None

        class NoArguments:
            def __init__(self):
                pass
            def next_action(self, rng):
                return None
            def update(self, result):
                pass

        class FailsToImport:
            pass
    """)
    with pytest.raises(ConfigError, match=r"breaks the strategy protocol: it has no update\(\)"):
        check_strategy_spec(f"{path}:NoUpdate")
    with pytest.raises(ConfigError, match=r"must be built as NoArguments\(config, bbox\)"):
        check_strategy_spec(f"{path}:NoArguments")
    bad_import = write_module(tmp_path, "bad_import", "import no_such_module_for_sure\n")
    with pytest.raises(ConfigError, match="failed to import: ModuleNotFoundError"):
        check_strategy_spec(f"{bad_import}:A")


def test_an_action_of_the_wrong_type_is_a_config_error_naming_the_strategy(tmp_path):
    path = write_module(tmp_path, "wrong_action", """
        class Wrong:
            def __init__(self, config, bbox):
                pass
            def next_action(self, rng):
                return "touch over there"
            def update(self, result):
                pass
    """)
    planner = make_planner(PlannerConfig(strategy=f"{path}:Wrong"), BOX)
    with pytest.raises(ConfigError, match=r"next_action returned str, not a TouchAction or PinchAction"):
        planner.next_action(np.random.default_rng(0))


def test_labels_are_file_names_and_tell_two_classes_of_one_name_apart():
    assert strategy_label("nbt") == "nbt"
    first, second = strategy_label("a/x.py:TopFirst"), strategy_label("b/x.py:TopFirst")
    assert first.startswith("TopFirst-") and first != second
    assert "/" not in first and ":" not in first


@pytest.mark.parametrize("spec, message", [
    ("missing/file.py:A", "strategy file not found: missing/file.py"),
    (f"{EXAMPLE}:Nope", "no class Nope"),
])
def test_explore_exits_2_with_one_line_on_a_bad_plugin(tmp_path, spec, message):
    code, _, err = run_cli(["explore", "--object", "can", "--strategy", spec, "--contact", "quasi-static",
                            "--actions", "2", "--no-html", "--out", str(tmp_path / "out")])
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert err.startswith("actor-drake explore: error: explore.planner.strategy:")


def test_evaluate_exits_2_with_one_line_on_a_bad_plugin(tmp_path):
    code, _, err = run_cli(["evaluate", "--quick", "--strategies", "nbt,missing/file.py:A", "--out", str(tmp_path)])
    assert code == 2
    assert err.strip() == "actor-drake evaluate: error: strategy file not found: missing/file.py"


def test_evaluate_settings_accept_a_plugin_and_name_its_episodes_by_label():
    from actor_drake.pipeline.evaluate import EvaluationConfig
    from actor_drake.pipeline.evaluation_report import METHOD_LABELS

    spec = f"{EXAMPLE}:TopFirst"
    config = EvaluationConfig.quick_mode(strategies=("nbt", "random", spec))
    episodes = [e for e in config.episode_configs() if e.planner.strategy == spec]
    assert len(episodes) == len(config.objects) * config.seeds
    assert METHOD_LABELS[spec] == strategy_label(spec)
    with pytest.raises(ConfigError, match="must include nbt"):
        EvaluationConfig.quick_mode(strategies=("random", spec))


@pytest.mark.slow
def test_a_plugin_from_a_file_runs_through_explore_quasi_static(tmp_path):
    out = tmp_path / "out"
    spec = f"{EXAMPLE}:TopFirst"
    code, printed, err = run_cli(["explore", "--object", "can", "--strategy", spec, "--contact", "quasi-static",
                                  "--actions", "2", "--no-html", "--out", str(out)])
    assert code == 0, err
    actions = json.loads((out / "actions.json").read_text())["actions"]
    assert len(actions) >= 2
    assert actions[0]["action"]["kind"] == "pinch"  # TopFirst's first patch is on the top
    # The scenario it wrote names the strategy and repeats it.
    assert spec in (out / "scenario.yaml").read_text()


@pytest.mark.slow
def test_a_strategy_that_breaks_the_protocol_mid_run_is_exit_2(tmp_path):
    path = write_module(tmp_path, "late_break", """
        class Late:
            def __init__(self, config, bbox):
                pass
            def next_action(self, rng):
                return 42
            def update(self, result):
                pass
    """)
    code, _, err = run_cli(["explore", "--object", "can", "--strategy", f"{path}:Late", "--contact",
                            "quasi-static", "--actions", "2", "--no-html", "--out", str(tmp_path / "out")])
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "next_action returned int" in err
