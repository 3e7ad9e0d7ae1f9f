"""The NBT ablation's summary: blocked shares and the first reconstructing action, from a
results file written by hand (no episode is run)."""

import json

from benchmarks.ablate_nbt import main, was_blocked


def _row(strategy, seed, first_action, outcomes):
    exploration = [{"actions": n, "num_points": 20 + n, "chamfer_m": 0.02 - 0.0005 * n} for n in range(first_action, 21)]
    return {"variant": "default", "settings": {}, "object": "can", "strategy": strategy, "seed": seed, "actions": 20,
            "error": "", "wall_s": 1.0, "sim_s": 1.0, "exploration": exploration, "outcomes": outcomes,
            "num_points": 40, "executed": len(outcomes)}


def test_blocked_is_read_from_the_flag_or_from_older_rows_reason():
    assert was_blocked({"blocked": True, "reason": ""})
    assert not was_blocked({"blocked": False, "reason": "stopped where something no taxel senses blocked"})
    assert was_blocked({"reason": "the closing stopped where something no taxel senses pushed back"})
    assert not was_blocked({"reason": ""})


def test_summary_prints_blocked_share_and_first_reconstructing_action(tmp_path, capsys):
    touch = {"kind": "touch", "outcome": "contact", "points": 3, "blocked": False, "reason": ""}
    stuck = {"kind": "touch", "outcome": "miss", "points": 0, "blocked": True, "reason": ""}
    rows = [_row("nbt", 0, 4, [touch] * 3 + [stuck]), _row("random", 0, 8, [touch, stuck])]
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    main(["--out", str(tmp_path), "--summary"])
    lines = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines() if line.strip()}
    # ... pts/action, touch pts, pinch pts, rejected, blocked %, recon from
    assert lines["nbt"][-2:] == ["25.0", "4.0"]
    assert lines["random"][-2:] == ["50.0", "8.0"]
    assert " ".join(lines["can"]) == "can 10.00 (1/1, 40.0, 25) 10.00 (1/1, 40.0, 50)"


def test_the_ablation_table_sets_each_variants_nbt_against_the_first_variants_random(tmp_path):
    from benchmarks.ablate_nbt import ablation_table, held_out_objects, parse_variant
    from benchmarks.bench_report import main as report

    touch = {"kind": "touch", "outcome": "contact", "points": 3, "blocked": False, "reason": ""}
    stuck = {"kind": "touch", "outcome": "miss", "points": 0, "blocked": True, "reason": ""}
    rows = [_row("nbt", 0, 4, [touch] * 3 + [stuck]), _row("random", 0, 8, [touch, stuck])]
    better = dict(_row("nbt", 0, 4, [touch] * 4), variant="better", settings={"n_nbt": 400})
    better["exploration"] = [dict(e, chamfer_m=e["chamfer_m"] - 0.002) for e in better["exploration"]]
    table = {r["variant"]: r for r in ablation_table(rows + [better])}
    assert table["default"]["nbt_final_m"] == table["default"]["random_final_m"] == 0.01
    assert table["default"]["blocked_share"] == 0.25 and table["default"]["points_per_action"] == 2.25
    assert table["better"]["nbt_final_m"] < table["better"]["random_final_m"] == 0.01
    assert table["better"]["blocked_share"] == 0.0 and table["better"]["actions_to_reach"] == 16
    assert table["default"]["pinch_share"] == 0.0
    pinch = dict(touch, kind="pinch")
    assert ablation_table([_row("nbt", 0, 4, [touch, pinch, pinch, stuck])])[0]["pinch_share"] == 0.5
    # The report renders it; settings with commas inside brackets parse as one value.
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows + [better]))
    assert report(["--ablation", str(tmp_path), "--out", str(tmp_path / "results.md"), "--no-readme"]) == 0
    text = (tmp_path / "results.md").read_text()
    assert "## Planner ablation on the held-out families" in text and "| better | n_nbt=400 |" in text
    assert parse_variant("x@nbt:gain_calibration={'by_region':True,'by_kind':False},n_nbt=7")[1] == {
        "gain_calibration": {"by_region": True, "by_kind": False}, "n_nbt": 7}
    assert sorted(held_out_objects(None, 1)) == ["bottle:square:0", "can:oval:0", "cup:square-handle:0",
                                                 "detergent:offset-neck:0", "spray:flat:0", "wineglass:coupe:0"]
    assert held_out_objects(("can",), 0) == ("can",)


def test_options_to_a_benchmark_that_takes_none_are_a_one_line_error():
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run([sys.executable, "-m", "benchmarks", "metrics", "--help"], capture_output=True, text=True,
                          cwd=Path(__file__).parents[1])
    assert done.returncode == 2
    assert done.stderr.strip() == "error: the metrics benchmark takes no options (got --help)"


def test_a_count_below_its_least_is_an_argparse_error(capsys):
    import pytest

    for flag, value in (("--held-out", "-1"), ("--seeds", "0"), ("--actions", "x"), ("--workers", "0")):
        with pytest.raises(SystemExit) as stopped:
            main(["--out", "unused", flag, value, "--summary"])
        assert stopped.value.code == 2
        assert flag in capsys.readouterr().err


def test_a_variant_sets_planner_settings_and_with_the_explore_prefix_the_explore_trees_own():
    from benchmarks.ablate_nbt import parse_variant, variant_config

    name, settings, only = parse_variant("touch@nbt:explore.grid_above_box_m=None,height_from_probe=True")
    assert (name, only) == ("touch", ("nbt",))
    config = variant_config(settings, object="can")
    assert config.grid_above_box_m is None and config.planner.height_from_probe and config.object == "can"
    assert variant_config({}).grid_above_box_m == 0.03 and not variant_config({}).planner.height_from_probe
