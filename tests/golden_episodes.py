"""Fixed, seeded episodes whose results are pinned in ``tests/golden/`` (see test_golden.py).

Two kinds:

- :data:`ACTION_LISTS`: a fixed list of actions (touches, pinches, a miss) per test object,
  run one after the other through :class:`~actor_drake.actions.episode.Episode`;
- :data:`EXPLORES`: seeded NBT explore episodes on the can and on bottle_1 (the planner,
  the cloud and the pose estimate in the loop).

``summarise_*`` turn the results into the JSON documents stored as golden files, and
``compare_*`` check new results against them (outcomes and point counts exactly, points
within :data:`POINT_TOLERANCE_M`, robot time within :data:`ROBOT_TIME_TOLERANCE_S`).

The golden files come from the full physics (every step simulated: free space on the
contact solver too, ``FreeSpaceConfig(enabled=False)``), and the tests run the default path,
so they also pin that the default path gives the full physics' result. Regenerate them ONLY
for a deliberate change of behaviour (a new touch model, new physics), never to make a
speed-up or a refactor pass: those must pass unchanged::

    .venv/bin/python -m pytest tests/test_golden.py --regenerate-golden
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).parent / "golden"
ACTIONS_FILE = GOLDEN_DIR / "action_lists.json"

#: Every golden point has a new point this close, and every new point a golden one.
POINT_TOLERANCE_M = 1e-3
#: An action's recorded robot time (its simulated duration) may differ by this much: a
#: stop read one sensor period (10 ms) later or earlier, plus the executor's period.
ROBOT_TIME_TOLERANCE_S = 0.05
#: Planned actions (start points, directions) must be the same decisions.
ACTION_TOLERANCE = 1e-6
#: The instance-level pose error (ADI) of the explore episode, from points that may each
#: move by POINT_TOLERANCE_M (the global pose search can pick a neighbouring hypothesis).
ADI_TOLERANCE_M = 1e-3


def _touch(start, direction, travel=0.1):
    from actor_drake.actions.types import TouchAction

    return TouchAction(start_W=start, direction_W=direction, max_travel_m=travel)


def _pinch(start, yaw, depth):
    from actor_drake.actions.types import PinchAction

    return PinchAction(start_W=start, yaw_rad=yaw, depth_m=depth)


def action_lists() -> dict[str, list]:
    """Per test object, the actions run in one Episode (the object at the origin)."""
    return {
        # radius 33 mm, 115 mm tall: a side touch, a pinch over the top, a touch past it.
        "can": [_touch([-0.09, 0.0, 0.06], [1, 0, 0]),
                _pinch([0.0, 0.0, 0.2], 0.5, 0.1),
                _touch([-0.09, 0.12, 0.06], [1, 0, 0])],
        # radius 32 mm, 205 mm tall: a touch on the shoulder from +y, a pinch of the neck.
        "bottle_1": [_touch([0.0, 0.09, 0.15], [0, -1, 0]),
                     _pinch([0.0, 0.0, 0.3], 1.2, 0.12)],
        # radius 47 mm, 111 mm tall: a diagonal touch, a pinch of the rim.
        "cup_1": [_touch([0.08, -0.08, 0.07], [-1, 1, 0]),
                  _pinch([0.0, 0.0, 0.2], 0.0, 0.11)],
    }


#: The explore episodes (html off; the default planner, reconstruction and pose settings).
#: The tall bottle rocks on its base after a touch, which makes its touches the most
#: sensitive to how the free space before them was simulated.
EXPLORES = ({"object": "can", "strategy": "nbt", "actions": 6, "seed": 0},
            {"object": "bottle_1", "strategy": "nbt", "actions": 6, "seed": 0})


def explore_file(explore: dict) -> Path:
    return GOLDEN_DIR / f"explore_{explore['object']}_{explore['strategy']}.json"


def _result_entry(result) -> dict:
    return {"action": result.action.to_dict(), "outcome": result.outcome.value,
            "num_points": int(len(result.contact_points_W)),
            "points_W": np.round(np.asarray(result.contact_points_W), 6).tolist(),
            "sim_duration_s": round(float(result.sim_duration_s), 4)}


def run_action_lists(episode_config=None) -> dict:
    """Run :func:`action_lists` (a fresh Episode per object) and summarise."""
    from actor_drake.actions.episode import Episode
    from actor_drake.pipeline.explore import scenario_for
    from actor_drake.pipeline.results import ExploreConfig

    document = {}
    for name, actions in action_lists().items():
        episode = Episode(scenario_for(ExploreConfig(object=name)), episode_config)
        results = [episode.run(action) for action in actions]
        document[name] = {"results": [_result_entry(r) for r in results],
                          "object_displacement_m": round(episode.object_displacement_m(), 6)}
    return document


def full_physics_config():
    """The EpisodeConfig of the reference path (what the golden files are made with)."""
    from actor_drake.actions.episode import EpisodeConfig
    from actor_drake.actions.free_space import FreeSpaceConfig

    return EpisodeConfig(free_space=FreeSpaceConfig(enabled=False))


def run_explore_episode(explore: dict, full_physics: bool = False) -> dict:
    from actor_drake.pipeline.config import explore_config
    from actor_drake.pipeline.explore import run_explore

    result = run_explore(explore_config(**explore, html=False, full_physics=full_physics))
    metrics = result.metrics
    return {"config": explore,
            "results": [_result_entry(record.result) for record in result.records],
            "num_tactile_points": int(metrics["num_tactile_points"]),
            "num_actions": int(metrics["num_actions"]),
            "sim_time_s": round(float(metrics["sim_time_s"]), 4),
            "adi_instance_m": round(float(metrics["adi_instance"]), 7) if "adi_instance" in metrics else None}


def write(path: Path, document: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=1) + "\n")


def read(path: Path) -> dict:
    return json.loads(path.read_text())


def _points_match(golden: np.ndarray, new: np.ndarray, tolerance_m: float) -> float:
    """The largest distance from a point of either set to the nearest of the other."""
    if len(golden) == 0 and len(new) == 0:
        return 0.0
    distance = np.linalg.norm(golden[:, None, :] - new[None, :, :], axis=2)
    return float(max(distance.min(axis=1).max(), distance.min(axis=0).max()))


def compare_results(golden: list[dict], new: list[dict], what: str) -> list[str]:
    """Differences between two lists of result entries, as readable lines (empty: the same)."""
    problems = []
    if len(golden) != len(new):
        return [f"{what}: {len(new)} results, golden {len(golden)}"]
    for i, (g, n) in enumerate(zip(golden, new)):
        label = f"{what} action {i + 1} ({g['action']['kind']})"
        if g["action"]["kind"] != n["action"]["kind"]:
            problems.append(f"{label}: a {n['action']['kind']} instead")
            continue
        for key in ("start_W", "direction_W", "max_travel_m", "yaw_rad", "depth_m"):
            if key in g["action"] and not np.allclose(g["action"][key], n["action"][key], atol=ACTION_TOLERANCE):
                problems.append(f"{label}: action {key} {n['action'][key]} != golden {g['action'][key]}")
        if g["outcome"] != n["outcome"]:
            problems.append(f"{label}: outcome {n['outcome']} != golden {g['outcome']}")
        if g["num_points"] != n["num_points"]:
            problems.append(f"{label}: {n['num_points']} points != golden {g['num_points']}")
        elif g["num_points"]:
            worst = _points_match(np.asarray(g["points_W"]), np.asarray(n["points_W"]), POINT_TOLERANCE_M)
            if worst > POINT_TOLERANCE_M:
                problems.append(f"{label}: a point is {1e3 * worst:.2f} mm from the golden ones")
        if abs(g["sim_duration_s"] - n["sim_duration_s"]) > ROBOT_TIME_TOLERANCE_S:
            problems.append(f"{label}: robot time {n['sim_duration_s']:.3f} s != golden {g['sim_duration_s']:.3f} s")
    return problems

