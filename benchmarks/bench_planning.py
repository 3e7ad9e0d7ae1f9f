"""Next-best-touch planning: time per NBT decision (the whole of it: sampling feasible
candidates, ray traversal, information gain) for 100 and 1000 candidates on 1 cm and 5 mm
grids, grid memory, and baselines measured in the same run: the whole decision with the
executor's feasibility rule applied one candidate at a time (as before touch_lines), the
per-ray Python loop of the voxel traversal, and the per-candidate brute-force gain. Target:
a whole decision in 10 ms or less at 100 candidates on the 1 cm grid.
Then what the strategies find in voxel worlds (a cylinder, and three of the test objects):
surface cells touched and grid entropy after 30 actions.

The scene is a voxel cylinder (3.5 cm radius, 12 cm tall) in a 10 cm box; for the timings the
grid is first explored by 20 random actions, so that candidate rays stop as mid-episode.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from actor_drake.objects import make_test_object
from actor_drake.planning.nbt import (
    MEASUREMENT_MODELS,
    choose_next_best_touch,
    expected_information_gain,
    expected_information_gain_brute_force,
    sample_candidates,
)
from actor_drake.planning.action_space import ActionSpaceConfig
from actor_drake.planning.occupancy import BoundingBox2D, OccupancyGridConfig, make_grid
from actor_drake.planning.planner import PlannerConfig, make_planner
from actor_drake.planning.raycast import traverse, traverse_reference
from actor_drake.planning.voxel_world import VoxelWorld

BOX = [[-0.05, -0.05], [0.05, 0.05]]
TARGET_S = 0.010


def _timed(fn, repeats: int) -> tuple[float, object]:
    """Best wall time of ``repeats`` calls (the least disturbed by other load on a shared
    machine), and the last call's value."""
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - start)
    return float(np.min(times)), value


@contextmanager
def _feasibility_one_by_one():
    """The sampler's feasibility filter (touches) and pinch depths as the executor's rules
    applied to one candidate at a time."""
    import actor_drake.planning.nbt as nbt
    from actor_drake.actions.action_plan import touch_line
    from actor_drake.actions.motion import Aabb, GripperEnvelope, MotionConfig, MotionRejected
    from actor_drake.actions.types import TouchAction
    from actor_drake.tactile.layout import DEFAULT_GRIPPER

    def one_by_one(starts, directions, travels, bbox, height_m):
        box = Aabb([*bbox.min_xy_m, 0.0], [*bbox.max_xy_m, height_m])
        envelope = GripperEnvelope(*DEFAULT_GRIPPER.body_box_G(), DEFAULT_GRIPPER)
        executable = np.full(len(starts), np.nan)
        for i, (start, direction, travel) in enumerate(zip(starts, directions, travels)):
            try:
                executable[i] = touch_line(TouchAction(start, direction, float(travel)), box, envelope,
                                           MotionConfig())[2]
            except MotionRejected:
                pass
        return executable

    def pinches_one_by_one(starts, yaws, depths, bbox, height_m):
        from actor_drake.actions.action_plan import pinch_depth_m
        from actor_drake.actions.types import PinchAction

        box = Aabb([*bbox.min_xy_m, 0.0], [*bbox.max_xy_m, height_m])
        envelope = GripperEnvelope(*DEFAULT_GRIPPER.body_box_G(), DEFAULT_GRIPPER)
        return np.array([pinch_depth_m(PinchAction(start, yaw_rad=float(yaw), depth_m=float(depth)), box, envelope,
                                       MotionConfig()) for start, yaw, depth in zip(starts, yaws, depths)])

    originals = nbt.executable_touch_travel_m, nbt.executable_pinch_depth_m
    nbt.executable_touch_travel_m, nbt.executable_pinch_depth_m = one_by_one, pinches_one_by_one
    try:
        yield
    finally:
        nbt.executable_touch_travel_m, nbt.executable_pinch_depth_m = originals


CYLINDER_HEIGHT_M = 0.12


def _cylinder(grid) -> VoxelWorld:
    return VoxelWorld.cylinder(grid.geometry, radius_m=0.035, height_m=CYLINDER_HEIGHT_M)


def explored_grid(resolution_m: float, n_actions: int = 20, seed: int = 0):
    grid = make_grid(BOX, OccupancyGridConfig(resolution_m=resolution_m))
    world = _cylinder(grid)
    for action in sample_candidates(np.random.default_rng(seed), grid.bbox, n_actions, grid.config.height_m):
        grid.integrate_result(world.execute(action))
    return grid


def exploration(strategy: str, model: str, seed: int, mesh=None, n_actions: int = 30) -> tuple[int, float]:
    """Distinct surface cells touched and final entropy after ``n_actions`` actions (NBT's
    initial random touches included) in a voxel world: the cylinder, or ``mesh`` voxelised
    under a grid 5 cm taller than it."""
    # The planner knows the object's box, its height included, as in an episode
    # (pipeline.diagram): against a box as tall as the grid, the executor's rule would cut
    # every touch below the grid's top where the gripper body enters the box.
    if mesh is None:
        config = PlannerConfig(strategy=strategy, measurement_model=model,
                               action_space=ActionSpaceConfig(box_height_m=CYLINDER_HEIGHT_M))
        planner = make_planner(config, BOX)
        world = _cylinder(planner.grid)
    else:
        top = float(mesh.bounds[1][2])
        config = PlannerConfig(strategy=strategy, measurement_model=model, grid_height_m=round(top + 0.05, 3),
                               action_space=ActionSpaceConfig(box_height_m=top))
        planner = make_planner(config, BoundingBox2D.from_points(mesh.vertices))
        world = VoxelWorld.from_mesh(planner.grid.geometry, mesh)
    rng = np.random.default_rng(seed)
    touched: set[int] = set()
    for _ in range(n_actions):
        result = world.execute(planner.next_action(rng))
        planner.update(result)
        touched |= set(world.contact_cells(result).tolist())
    return len(touched), planner.grid.entropy_bits()


def main() -> None:
    print(f"{'grid':>6s} {'cells':>8s} {'memory':>9s} {'N_nbt':>6s} {'rays':>7s} {'visits':>8s} "
          + " ".join(f"{model + ' ms':>15s}" for model in MEASUREMENT_MODELS) + f" {'target':>8s}")
    grids = {res: explored_grid(res) for res in (0.01, 0.005)}
    for res, grid in grids.items():
        for n in (100, 1000):
            seconds = {}
            for model in MEASUREMENT_MODELS:
                rng = np.random.default_rng(1)
                seconds[model], decision = _timed(lambda: choose_next_best_touch(rng, grid, n, model=model),
                                                  15 if n == 100 else 5)
            rays = decision.candidates.rays()
            visits = len(traverse(rays.origins_W, rays.ends_W, grid.geometry))
            verdict = ("ok" if max(seconds.values()) < TARGET_S else "MISSED") if (res, n) == (0.01, 100) else ""
            print(f"{res * 1e3:4.0f}mm {grid.num_cells:8d} {grid.nbytes / 1024:7.1f}KB {n:6d} {len(rays):7d} {visits:8d} "
                  + " ".join(f"{seconds[m] * 1e3:15.2f}" for m in MEASUREMENT_MODELS) + f" {verdict:>8s}")

    grid = grids[0.01]
    rng = np.random.default_rng(1)
    whole_s, _ = _timed(lambda: choose_next_best_touch(rng, grid, 100), 15)
    with _feasibility_one_by_one():
        rng = np.random.default_rng(1)
        one_by_one_s, _ = _timed(lambda: choose_next_best_touch(rng, grid, 100), 3)
    rng = np.random.default_rng(1)
    sampling_s, _ = _timed(lambda: sample_candidates(rng, grid.bbox, 100, grid.config.height_m), 15)
    print(f"\nwhole decision, 1 cm grid, 100 candidates (expected model): {whole_s * 1e3:.2f} ms "
          f"(sampling feasible candidates {sampling_s * 1e3:.2f} ms), target {TARGET_S * 1e3:.0f} ms: "
          f"{'MET' if whole_s <= TARGET_S else 'MISSED'}; baseline, feasibility and depths one candidate at a time: "
          f"{one_by_one_s * 1e3:.1f} ms ({one_by_one_s / whole_s:.0f} x)")

    candidates = sample_candidates(np.random.default_rng(2), grid.bbox, 100, grid.config.height_m)
    rays = candidates.rays()
    fast_s, fast = _timed(lambda: traverse(rays.origins_W, rays.ends_W, grid.geometry), 15)
    loop_s, loop = _timed(lambda: traverse_reference(rays.origins_W, rays.ends_W, grid.geometry), 2)
    assert np.array_equal(fast.cell_index, loop.cell_index) and np.array_equal(fast.t_exit_m, loop.t_exit_m)
    rows = [("traversal, vectorised over rays", fast_s, loop_s), ("traversal baseline: per-ray Python loop", loop_s, loop_s)]
    for model in MEASUREMENT_MODELS:
        gain_s, gains = _timed(lambda: expected_information_gain(grid, candidates, model), 15)
        brute_s, brute = _timed(lambda: expected_information_gain_brute_force(grid, candidates, model), 1)
        assert np.allclose(gains, brute) and np.argmax(gains) == np.argmax(brute)
        rows += [(f"gain ({model}), all candidates in one batch", gain_s, brute_s),
                 (f"gain ({model}) baseline: per-candidate brute force", brute_s, brute_s)]
    print(f"\n{'1 cm grid, 100 candidates (' + str(len(rays)) + ' rays)':58s} {'ms':>10s} {'x faster':>9s}")
    for name, seconds, baseline in rows:
        print(f"{name:58s} {seconds * 1e3:10.2f} {baseline / seconds:9.1f}")

    # Why N_nbt = 100: how much better is the best candidate among ten times as many?
    best = {n: np.mean([choose_next_best_touch(np.random.default_rng(s), grid, n).gains_bits.max() for s in range(10)])
            for n in (100, 1000)}
    print(f"\nbest expected gain (expected model, 1 cm, mean of 10 draws): N_nbt=100 {best[100]:.3f} bits, "
          f"N_nbt=1000 {best[1000]:.3f} bits ({(best[1000] / best[100] - 1) * 100:+.1f} %)")

    strategies = (("nbt", "expected"), ("nbt", "most_likely"), ("uniform", "expected"), ("random", "expected"))
    labels = [f"{s} ({m})" if s == "nbt" else s for s, m in strategies]
    print("\nsurface cells touched in 30 actions (voxel worlds, 1 cm; mean over seeds)")
    print(f"{'object':24s} " + " ".join(f"{label:>17s}" for label in labels))
    runs = [[exploration(s, m, seed) for seed in range(8)] for s, m in strategies]
    print(f"{'cylinder (8 seeds)':24s} " + " ".join(f"{np.mean([r[0] for r in rs]):17.1f}" for rs in runs))
    print(f"{'  its grid entropy, bits':24s} " + " ".join(f"{np.mean([r[1] for r in rs]):17.0f}" for rs in runs))
    for name in ("bottle_1", "cup_1", "wineglass"):
        mesh = make_test_object(name)
        runs = [[exploration(s, m, seed, mesh) for seed in range(3)] for s, m in strategies]
        print(f"{name + ' (3 seeds)':24s} " + " ".join(f"{np.mean([r[0] for r in rs]):17.1f}" for rs in runs))

if __name__ == "__main__":
    main()
