"""The reconstruction benchmark's summary and targets (arithmetic only; no network runs)."""

import pytest

from benchmarks.bench_reconstruction import done_when, summarize
from benchmarks.explored_clouds import episode_object


def _records(subset: str, chamfers: dict) -> list[dict]:
    """``chamfers``: ``{cloud name: (actor CD, GPIS CD)}``; hull and input twice GPIS's."""
    records = []
    for name, (actor, gpis) in chamfers.items():
        for method, value in (("actor", actor), ("actor+input", actor), ("gpis", gpis), ("hull", 2 * gpis),
                              ("input", 2 * gpis)):
            records.append({"object": name, "category": "cup", "set": subset, "reach": "robot", "cloud": 0,
                            "method": method, "chamfer": value, "hausdorff": value, "emd": value})
    return records


def test_an_episode_name_gives_its_object():
    assert episode_object("cup_2_seed2") == "cup_2"
    assert episode_object("bottle_1_seed10") == "bottle_1"
    assert episode_object("can") == "can" and episode_object("odd_seedx") == "odd_seedx"


def test_explored_episodes_are_judged_per_object_with_the_worst_episode_kept():
    # cup_2: one episode 20 % below GPIS, its mean over three 35.3 % below; the can 50 % in each.
    summary = summarize(_records("explored", {
        "cup_2_seed0": (0.006, 0.010), "cup_2_seed1": (0.0054, 0.010), "cup_2_seed2": (0.008, 0.010),
        "can_seed0": (0.005, 0.010), "can_seed1": (0.005, 0.010), "can_seed2": (0.005, 0.010)}))
    entry = summary["explored/robot"]
    assert entry["actor_vs_gpis_worst_object_percent"]["chamfer"] == pytest.approx(100 * (1 - 0.0194 / 3 / 0.010))
    assert entry["actor_vs_gpis_worst_cloud_percent"]["chamfer"] == pytest.approx(20.0)
    assert len(entry["per_object"]) == 6  # the table still lists every episode
    every_object = {label: met for label, _, _, met in done_when(summary)}["explored/robot: CD below GPIS on every object"]
    assert every_object


def test_tactile_like_clouds_are_judged_per_object_as_before():
    summary = summarize(_records("test", {"cup_2_seed0": (0.008, 0.010), "can": (0.005, 0.010)}))
    entry = summary["test/robot"]
    # Outside the explore job a name is an object, whatever it looks like.
    assert entry["actor_vs_gpis_worst_object_percent"]["chamfer"] == pytest.approx(20.0)
    assert entry["actor_vs_gpis_worst_cloud_percent"] == entry["actor_vs_gpis_worst_object_percent"]
