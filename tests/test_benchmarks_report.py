"""``python -m benchmarks report``: docs/results.md and the README's summary table written
from stored results (hand-made summary.json files here: no simulation)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import bench_report
from benchmarks.bench_report import BEGIN_MARKER, END_MARKER

REPO = Path(__file__).resolve().parents[1]


def _evaluation_summary(contact: str = "dynamic") -> dict:
    """The parts of evaluate's summary.json the report reads, at the full protocol's settings."""
    from actor_drake.pipeline.evaluate import evaluation_config
    from actor_drake.pipeline.evaluation_tables import PAPER

    settings = evaluation_config(seeds=2, workers=2, contact=contact).summary_settings()
    settings.update(episodes=54, wall_time_s=600.0, max_initial_rotation_deg=30.0)
    final = [{"strategy": s, "episodes": 18, "reconstructed": 17, "final_chamfer_mean_m": cd,
              "final_chamfer_median_m": cd, "final_fscore_5mm_mean": 0.5, "final_fscore_10mm_mean": 0.8,
              "num_points_mean": points, "moved_episodes": 0, "max_object_displacement_m": 0.0009,
              "episode_wall_median_s": 84.2, "sim_time_median_s": 70.7, "analysis_wall_median_s": 15.0}
             for s, cd, points in (("nbt", 0.01121, 155.0), ("uniform", 0.03892, 64.0), ("random", 0.01281, 62.0))]
    pose = {level: {"num_points": n, "paper_num_points": n, "paper_bound_m": bound, "paper_reduction_vs_baselines": 0.25,
                    "median_adi_m": {"tiqf": adi, "icp": 0.004, "sparse-icp": 0.0042},
                    "tiqf_reduction": {"icp": 0.044, "sparse-icp": -0.093}}
            for level, n, bound, adi in (("instance", 20, 0.01, 0.00382), ("category", 120, 0.02, 0.0100))}
    headline = {
        "reconstruction": {"clouds": 18, "short_clouds": 3, "improvement": {"chamfer": 0.534, "hausdorff": 0.416,
                                                                            "emd": 0.591},
                           "paper_improvement": PAPER["reconstruction_improvement"]},
        "exploration": {"final_actions": 20, "final_chamfer_mean_m": {"nbt": 0.01121, "uniform": 0.03892,
                                                                      "random": 0.01281},
                        "nbt_versus": {"random": {"objects": ["can"], "count": 20, "nbt_m": 0.0114, "other_m": 0.0123,
                                                  "actions_to_reach": 15}},
                        "nbt_lowest_at_final": True},
        "pose": pose, "final": final}
    reconstruction = [{"object": "can", "clouds": 2, "actor_chamfer_m": 0.0068, "gpis_chamfer_m": 0.015,
                       "hull_chamfer_m": 0.03, "chamfer_improvement": 0.55, "chamfer_improvement_vs_hull": 0.77,
                       "actor_fscore_5mm": 0.6, "actor_fscore_10mm": 0.9}]
    by_object = [{"object": "can", "strategy": s, "final_chamfer_mean_m": cd} for s, cd in
                 (("nbt", 0.00678), ("random", 0.00804))]
    return {"settings": settings, "paper": PAPER, "headline": headline, "failures": [],
            "tables": {"reconstruction": reconstruction, "final": final, "final_by_object": by_object}}


def _contact_summary() -> dict:
    block = {"episodes": 2, "actions": 40, "outcome_agreement": 0.975, "blocked_agreement": 0.95,
             "median_point_m": 0.0006, "p95_point_m": 0.0025, "chamfer_dynamic_m": 0.0078,
             "chamfer_quasi_static_m": 0.0072, "chamfer_difference": 0.05, "simulation_speedup": 22.5,
             "explore_speedup": 11.0, "simulation_wall_s": [40.0, 1.8], "explore_wall_s": [60.0, 5.5]}
    return {"overall": block, "objects": {"can": block}, "targets": {"outcome_agreement": 0.95, "explore_speedup": 10.0},
            "met": {"outcome_agreement": True, "explore_speedup": True},
            "command": "python -m benchmarks contact_modes --objects can --seeds 1", "workers": 2}


@pytest.fixture
def stored(tmp_path) -> dict:
    """Two evaluation folders (one with a plot), a contact-modes folder and a README copy."""
    folders = {}
    for label, contact in (("dynamic", "dynamic"), ("qs", "quasi_static")):
        folder = tmp_path / f"eval_{label}"
        folder.mkdir()
        (folder / "summary.json").write_text(json.dumps(_evaluation_summary(contact)))
        folders[label] = folder
    (folders["dynamic"] / "exploration.png").write_bytes(b"\x89PNG not really")
    contact = tmp_path / "contact_modes"
    contact.mkdir()
    (contact / "summary.json").write_text(json.dumps(_contact_summary()))
    readme = tmp_path / "README.md"
    readme.write_text(f"# project\n\nintro\n\n{BEGIN_MARKER}\n| an old | table |\n{END_MARKER}\n\n## after\n")
    return {"tmp": tmp_path, "contact": contact, "readme": readme, **folders}


def _run(stored, *extra) -> Path:
    out = stored["tmp"] / "docs" / "results.md"
    bench_report.main(["--evaluation", f"dynamic={stored['dynamic']}", "--evaluation", f"qs={stored['qs']}",
                       "--contact-modes", str(stored["contact"]), "--out", str(out), "--readme",
                       str(stored["readme"]), *extra])
    return out


def test_results_header_names_version_machine_and_commands(stored):
    import actor_drake

    text = _run(stored).read_text()
    assert text.startswith("# Results\n")
    assert f"actor-drake {actor_drake.__version__}" in text
    assert "cores" in text and "torch" in text and "Drake" in text and "Python" in text
    assert f"python -m benchmarks report --evaluation dynamic={stored['dynamic']}" in text
    # evaluate's command rebuilt from its recorded settings, the benchmark's as it recorded it
    # (evaluate runs quasi-static by default: the dynamic run's command names its mode)
    assert f"actor-drake evaluate --seeds 2 --contact dynamic --workers 2 --out {stored['dynamic']}" in text
    assert f"actor-drake evaluate --seeds 2 --workers 2 --out {stored['qs']}" in text
    assert "`python -m benchmarks contact_modes --objects can --seeds 1`" in text
    assert "`--replay`" not in text  # only a replay's dynamic times are the stored ones


def test_results_tables_and_plots(stored):
    out = _run(stored)
    text = out.read_text()
    assert "| the paper's claim | paper | dynamic | qs |" in text
    assert "| experiment 1: ACTOR's Chamfer / Hausdorff / EMD below GPIS's | 45 / 23.5 / 28 % | 53.4 / 41.6 / 59.1 % |" \
        in text
    assert "NBT 11.21, uniform 38.92, random 12.81 mm (NBT lowest)" in text
    assert "| NBT reaches random's final Chamfer after | within 15 actions | 15 actions | 15 actions |" in text
    assert "3.82 mm; 4.4 % below ICP, 9.3 % above Sparse ICP" in text
    assert "| tactile points per action | about 5 | 7.8 (NBT); uniform 3.2, random 3.1 |" in text
    assert "| all | 2 | 40 | 97.5 % | 95.0 % | 0.600 | 2.500 | 7.80 | 7.20 | 5.0 % | 22.5 | 11.0 |" in text
    # the plot that exists is copied beside the document and linked relative to it
    assert (out.parent / "results" / "dynamic-exploration.png").read_bytes() == b"\x89PNG not really"
    assert "](results/dynamic-exploration.png)" in text
    assert "dynamic-pose.png" not in text


def test_readme_table_replaced_between_markers(stored):
    out = _run(stored)
    readme = stored["readme"].read_text()
    assert "| an old | table |" not in readme
    assert readme.startswith("# project\n\nintro\n\n" + BEGIN_MARKER + "\n")
    assert readme.endswith(END_MARKER + "\n\n## after\n")
    block = readme.split(BEGIN_MARKER)[1].split(END_MARKER)[0]
    table_lines = [line for line in block.splitlines() if line.startswith("|")]
    results_lines = out.read_text().splitlines()
    start = results_lines.index(table_lines[0])
    assert results_lines[start:start + len(table_lines)] == table_lines  # copied, figure for figure
    assert "docs/results.md" in block
    _run(stored)  # again: the same README (the block is replaced, not appended)
    assert stored["readme"].read_text() == readme


def test_missing_folder_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "README.md").write_text(f"{BEGIN_MARKER}\n{END_MARKER}\n")
    result = subprocess.run([sys.executable, "-m", "benchmarks", "report", "--evaluation", str(tmp_path / "nowhere"),
                             "--out", str(tmp_path / "results.md"), "--readme", str(tmp_path / "README.md")],
                            cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith("python -m benchmarks report: error: --evaluation ")
    assert "no summary.json" in result.stderr and not (tmp_path / "results.md").exists()


def test_missing_contact_modes_folder_is_an_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit:
        bench_report.main(["--contact-modes", str(tmp_path / "nowhere"), "--out", str(tmp_path / "results.md"),
                           "--no-readme"])
    assert exit.value.code == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "--contact-modes" in error and "contact_modes --out" in error


def test_readme_without_markers_writes_nothing(stored, capsys):
    stored["readme"].write_text("# no markers\n")
    with pytest.raises(SystemExit) as exit:
        _run(stored)
    assert exit.value.code == 2
    assert "no summary markers" in capsys.readouterr().err
    assert not (stored["tmp"] / "docs" / "results.md").exists()


def test_report_is_run_only_when_named():
    # benchmarks/__main__.py runs the benchmarks when imported: read its source instead.
    source = (REPO / "benchmarks" / "__main__.py").read_text()
    assert 'ON_REQUEST = ("report", "soak")' in source


def test_reconstruction_benchmark_json(tmp_path):
    overall = {m: {"chamfer": cd, "hausdorff": 0.02, "emd": 0.01} for m, cd in
               (("actor+input", 0.00593), ("gpis", 0.01135), ("hull", 0.01466))}
    entry = {"overall": overall, "actor+input_vs_gpis_percent": {"chamfer": 47.7},
             "actor+input_vs_hull_percent": {"chamfer": 59.6}, "actor+input_vs_gpis_worst_object_percent": {"chamfer": 24.5}}
    data = {"command": "python -m benchmarks.bench_reconstruction --quick --json F.json", "n_clouds": 2,
            "exact_emd": False, "targets_method": "actor+input",
            "targets": [["test/robot: CD below GPIS on average", 47.7, 45.0, True]],
            "summary": {"groups": {"test/robot": entry}, "latency": {"actor_median_s": 0.03, "forward_median_s": 0.02,
                                                                     "threads": 2, "gpis_s": 1.5, "num_points": 120}}}
    (tmp_path / "bench.json").write_text(json.dumps(data))
    out = tmp_path / "results.md"
    bench_report.main(["--reconstruction", str(tmp_path / "bench.json"), "--out", str(out), "--no-readme"])
    text = out.read_text()
    assert "`python -m benchmarks.bench_reconstruction --quick --json F.json`" in text
    assert "| test/robot | 5.93 | 11.35 | 14.66 | 10.00 | 10.00 | 47.7 % | 59.6 % | 24.5 % |" in text
    assert "| test/robot: CD below GPIS on average | >= 45 % | 47.7 % | met |" in text
    assert "30.0 ms" in text


def test_the_soak_section_gives_its_summary_and_command(tmp_path):
    from dataclasses import asdict

    from benchmarks.bench_soak import SoakSettings

    settings = asdict(SoakSettings(episodes=2, actions=3, repeats=0))
    record = {"settings": settings, "index": 0, "object": "can", "strategy": "nbt", "seed": 0, "executed": 3,
              "attempts": 3, "rejected": [], "max_displacement_mm": 0.2, "non_finite": [], "exception": "",
              "stall": "", "wall_s": 9.5, "kept": {"actions": 3, "tactile_points": 40, "reconstruction": 1,
                                                   "pose_estimates": 1}}
    episodes = tmp_path / "episodes.jsonl"
    episodes.write_text("\n".join(json.dumps({**record, "index": i}) for i in range(2)) + "\n{torn")
    out = tmp_path / "results.md"
    bench_report.main(["--soak", str(episodes), "--out", str(out), "--no-readme"])
    text = out.read_text()
    assert "## Soak" in text and "python -m benchmarks soak --episodes 2 --actions 3 --seed 0 --repeats 0" in text
    assert "soak: 2 of 2 episodes, 2 clean" in text and "80 tactile points" in text
    with pytest.raises(SystemExit) as exit:
        bench_report.main(["--soak", str(tmp_path / "none.jsonl"), "--out", str(out), "--no-readme"])
    assert exit.value.code == 2


def test_the_pipeline_section_gives_the_stages_the_speed_up_and_the_profile(tmp_path):
    row = {"object": "bottle_1", "total": 50.0, "cpu": 50.0, "startup": 2.0, "simulation": 45.0, "planning": 0.2,
           "inference": 0.3, "metrics": 0.0, "final": 2.0, "robot_time_s": 77.0}
    data = {"command": "python -m benchmarks pipeline --no-baseline --json x.json",
            "rows": [{**row, "path": "default"}, {**row, "path": "quasi-static", "total": 5.0, "simulation": 3.0}],
            "quasi_static_profile": ["   ncalls  tottime", "       13    2.371  linear_sum_assignment"]}
    source = tmp_path / "pipeline.json"
    source.write_text(json.dumps(data))
    out = tmp_path / "results.md"
    bench_report.main(["--pipeline", str(source), "--out", str(out), "--no-readme"])
    text = out.read_text()
    assert "python -m benchmarks pipeline --no-baseline --json x.json" in text
    assert "15.0 x faster" in text and "10.0 x." in text and "linear_sum_assignment" in text
    # Repeated runs: the medians, and the paired runs' spread of the speed-up.
    data.update(repeats=3, rows=[{**row, "path": "default", "simulation_runs": [45.0, 40.0, 50.0],
                                  "total_runs": [50.0, 45.0, 55.0]},
                                 {**row, "path": "quasi-static", "total": 5.0, "simulation": 3.0,
                                  "simulation_runs": [3.0, 2.0, 2.5], "total_runs": [5.0, 5.0, 5.5]}])
    data.pop("quasi_static_profile")
    source.write_text(json.dumps(data))
    bench_report.main(["--pipeline", str(source), "--out", str(out), "--no-readme"])
    text = out.read_text()
    assert "3 NBT episodes per path" in text and "the paired runs: 15.0 to 20.0 x and 9.0 to 10.0 x" in text
    # A repeated run and a profiled one, each its own section.
    profiled = tmp_path / "profiled.json"
    profiled.write_text(json.dumps({**data, "repeats": 1, "quasi_static_profile": ["   ncalls  tottime"]}))
    bench_report.main(["--pipeline", str(source), "--pipeline", str(profiled), "--out", str(out), "--no-readme"])
    text = out.read_text()
    assert "## An episode's cost, stage by stage\n" in text and "## An episode's cost, stage by stage, profiled" in text


def test_the_pipeline_benchmark_takes_the_medians_of_paired_runs():
    from benchmarks.bench_pipeline import median_row, speedups

    runs = [{"object": "can", "path": "default", "total": t, "cpu": t, "startup": 1.0, "simulation": t - 2,
             "planning": 0.1, "inference": 0.1, "metrics": 0.0, "final": 0.5} for t in (30.0, 50.0, 40.0)]
    row = median_row(runs)
    assert row["total"] == 40.0 and row["simulation"] == 38.0 and row["simulation_runs"] == [28.0, 48.0, 38.0]
    fast = median_row([{**r, "simulation": 2.0, "total": 4.0} for r in runs])
    assert speedups(row, fast, "simulation") == [14.0, 24.0, 19.0]


def test_the_final_chamfers_fall_back_to_each_strategys_reconstructed_episodes():
    summary = _evaluation_summary()
    summary["headline"]["exploration"].update(final_chamfer_mean_m={}, nbt_lowest_at_final=None)
    text = bench_report._final_chamfers(summary)
    assert "NBT 11.21" in text and "random 12.81" in text
    assert "NBT lowest, over the episodes each strategy reconstructs" in text


def test_the_evaluate_command_is_rebuilt_from_a_summarys_settings_template_included():
    """The flags of the settings that have one (an explore template's under their flat
    names), the template's other settings named by their path; a summary written before the
    template (flat settings only) gives the same command."""
    from dataclasses import replace

    from actor_drake.pipeline.evaluate import EvaluationConfig, evaluation_config

    config = evaluation_config(EvaluationConfig.quick_mode(), actions=12, contact="dynamic")
    config = replace(config, explore=replace(config.explore, planner=replace(config.explore.planner, n_nbt=40)))
    command = bench_report.evaluate_command(config.summary_settings(), "runs/x")
    assert command == ("actor-drake evaluate --quick --actions 12 --contact dynamic --out runs/x; "
                       "settings no flag sets: explore.planner.n_nbt=40")
    flat = {k: v for k, v in evaluation_config(EvaluationConfig.quick_mode(), actions=12).summary_settings().items()
            if k != "explore"}
    assert bench_report.evaluate_command(flat, "runs/x") == "actor-drake evaluate --quick --actions 12 --out runs/x"


def test_a_replayed_contact_modes_run_says_its_dynamic_times_are_the_stored_ones():
    summary = {**_contact_summary(), "command": "python -m benchmarks contact_modes --out x --replay"}
    text = "\n".join(bench_report.contact_modes_section(bench_report.Source("contact modes", "x", summary, "today")))
    assert "`--replay`: the dynamic episodes, and their wall times, are the ones stored" in text
