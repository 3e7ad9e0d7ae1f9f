"""Robot-explored clouds for the reconstruction benchmark: one NBT episode of the explore job
per test object and seed (20 actions, seeds 0 to N - 1, no replay), its final tactile cloud and
true surface saved to ``DIR/<object>_seed<seed>.npz`` (``points``, ``normals``, ``truth``,
``category``).

    .venv/bin/python -m benchmarks.explored_clouds --out out/explored [--objects can cup_1] [--seeds 1]

``python -m benchmarks.bench_reconstruction --explored DIR`` then scores every method on
them (each cloud cut to a random 100 to 120 points when larger, as ``evaluate`` does; smaller
ones used whole). An episode takes one to three minutes; the clouds do not depend on the
network (NBT plans on the occupancy grid), so they are recorded once and reused.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def record(out_dir: Path, objects, seeds: int = 1, actions: int = 20) -> list[Path]:
    from actor_drake.objects import TEST_OBJECTS
    from actor_drake.pipeline.explore import run_explore
    from actor_drake.pipeline.config import explore_config

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name in objects:
        for seed in range(seeds):
            path = out_dir / f"{name}_seed{seed}.npz"
            if path.exists():  # interrupted runs keep what they finished
                written.append(path)
                continue
            start = time.perf_counter()
            result = run_explore(explore_config(object=name, category=TEST_OBJECTS[name], actions=actions,
                                                seed=seed, html=False), out_dir=None)
            temporary = path.with_name(path.stem + ".tmp.npz")
            np.savez_compressed(temporary, points=result.tactile_points_W, normals=result.tactile_normals_W,
                                truth=result.truth_points_W, category=TEST_OBJECTS[name])
            temporary.replace(path)
            written.append(path)
            print(f"{name} seed {seed}: {len(result.tactile_points_W)} points in {time.perf_counter() - start:.0f} s",
                  flush=True)
    return written


def episode_object(name: str) -> str:
    """The test object of a recorded episode's name (``<object>_seed<seed>``, the file's stem)."""
    stem, separator, seed = name.rpartition("_seed")
    return stem if separator and seed.isdigit() else name


def load(directory) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """``(name, category, points, truth)`` of every recorded episode under ``directory``."""
    episodes = []
    for path in sorted(Path(directory).glob("*.npz")):
        if path.name.endswith(".tmp.npz"):
            continue
        with np.load(path) as data:
            episodes.append((path.stem, str(data["category"]), data["points"], data["truth"]))
    return episodes


def main(argv=None) -> None:
    from actor_drake.objects import TEST_OBJECTS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--objects", nargs="+", default=list(TEST_OBJECTS), choices=list(TEST_OBJECTS))
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--actions", type=int, default=20)
    args = parser.parse_args(argv)
    record(args.out, args.objects, args.seeds, args.actions)


if __name__ == "__main__":
    main()
