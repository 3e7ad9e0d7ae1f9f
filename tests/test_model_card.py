"""The model card generator's refresh of its benchmark part (no training run needed)."""

import importlib.util
from pathlib import Path

from benchmarks.bench_reconstruction import METHODS, done_when, summarize

SCRIPT = Path(__file__).parents[1] / "scripts" / "make_model_card.py"


def _generator():
    spec = importlib.util.spec_from_file_location("make_model_card", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _bench():
    scale = {"actor": 1.0, "actor+input": 0.8, "gpis": 1.6, "hull": 2.0, "input": 2.2}
    records = [{"object": name, "category": "can", "set": "test", "reach": "robot", "cloud": 0, "method": method,
                "chamfer": 0.005 * scale[method] * factor, "hausdorff": 0.01 * scale[method],
                "emd": 0.006 * scale[method]}
               for name, factor in (("can", 1.0), ("bottle_1", 1.2)) for method in METHODS]
    summary = summarize(records)
    return {"summary": {"groups": summary, "latency": {"actor_median_s": 0.015, "gpis_s": 0.9, "threads": 2},
                        "training": {}},
            "n_clouds": 1, "exact_emd": False, "targets": done_when(summary, "actor+input"),
            "targets_method": "actor+input"}


def test_refreshing_the_benchmark_keeps_the_training_part_and_replaces_the_rest(tmp_path):
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# Card\n\n## Training\n- **1234 steps of batch 8 in all**\n\n"
                    "## Benchmark: the old one\n| stale | 9.99 |\n\n## Known limits\n- old\n")
    _generator().refresh_benchmark(card, _bench(), {"can": 0.001, "bottle_1": 0.001})
    text = card.read_text()
    assert text.startswith("# Card\n\n## Training\n- **1234 steps of batch 8 in all**\n\n## Benchmark: ACTOR vs GPIS")
    assert "stale" not in text and "- old" not in text and text.count("## Benchmark:") == 1
    assert "1234 steps in all" in text and "| test/robot: CD below GPIS on average | 50.0 % | >= 45 % | met |" in text
    assert "(`actor+input` against `actor`; CD, EMD lower by): test/robot 20.0 %, 20.0 %" in text


def test_a_card_without_a_benchmark_or_a_bad_bench_file_is_a_one_line_error(tmp_path, capsys):
    import pytest

    generator = _generator()
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# Card\n\nno training here\n")
    for call, needle in ((lambda: generator.refresh_benchmark(card, _bench(), {}), "no benchmark heading"),
                         (lambda: generator.refresh_benchmark(tmp_path / "none.md", _bench(), {}), "cannot read"),
                         (lambda: generator.main(["--refresh-benchmark", "--bench", str(card), "--out", str(card)]),
                          "not a reconstruction benchmark's JSON")):
        with pytest.raises(SystemExit) as stop:
            call()
        err = capsys.readouterr().err.strip()
        assert stop.value.code == 2 and len(err.splitlines()) == 1 and needle in err
    assert card.read_text() == "# Card\n\nno training here\n"


def test_the_card_says_whether_the_network_is_told_the_category_and_gives_the_flag(tmp_path):
    from dataclasses import replace

    from actor_drake.reconstruction.dataset import DatasetConfig, primitive_factory
    from actor_drake.reconstruction.network import NetworkConfig
    from actor_drake.reconstruction.train import TrainConfig, export_weights, train

    data = DatasetConfig(categories=("can", "cup"), train_instances_per_category=2, val_instances_per_category=1,
                         n_points=256)
    plain = TrainConfig(steps=2, batch_size=2, log_every_steps=1, val_every_steps=2, prefetch_batches=1,
                        recalibration_batches=1, network=NetworkConfig.tiny(), dataset=data)
    validation = {"chamfer_m": {"can": 0.01, "cup": 0.02}, "chamfer_m_mean": 0.015, "chamfer_m_tactile": 0.015}
    texts = {}
    for name, config in (("plain", plain),
                         ("told", replace(plain, network=replace(NetworkConfig.tiny(), category_count=2)))):
        train(config, tmp_path / name, factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False)
        export_weights(tmp_path / name / "checkpoint.pt", tmp_path / f"{name}.pt", factory=primitive_factory,
                       cache_dir=tmp_path / "cache")
        texts[name] = _generator().card(tmp_path / name, tmp_path / f"{name}.pt", _bench(), validation,
                                        {"can": 0.001, "bottle_1": 0.001}, earlier=(10, 1.0, "before"))
    assert "not conditioned on the category" in texts["plain"] and "--category-conditioning" not in texts["plain"]
    assert "told the category" in texts["told"] and "not conditioned" not in texts["told"]
    assert "--category-conditioning --category-dropout 0.25 --category-lr-factor 20" in texts["told"]
    # The benchmark's JSON says whether ACTOR ran with the canonicalisation; the card says so too.
    canonical = _generator().card(tmp_path / "told", tmp_path / "told.pt", {**_bench(), "canonical_aspect": True,
                                                                            "yaw_hypotheses": 1}, validation,
                                  {"can": 0.001, "bottle_1": 0.001}, earlier=(10, 1.0, "before"))
    assert "for the cloud canonicalised" in canonical and "1 turn(s)" in canonical
    assert "(no canonicalisation)" in texts["told"] and "canonicalised" not in texts["told"]
