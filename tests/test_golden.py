"""Golden episodes: fixed actions on three objects and seeded NBT explore episodes, run on
the default path, give the outcomes, point counts and points (within 1 mm) stored in
tests/golden/, which were made on the full physics (first before any speed-up). Speed-ups and
refactors must pass this unchanged; see tests/golden_episodes.py for the tolerances and for
when (rarely) to regenerate."""

import pytest

pytest.importorskip("pydrake")

import golden_episodes as golden  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture
def regenerate(request):
    return request.config.getoption("--regenerate-golden")


def test_fixed_actions_on_three_objects_match_the_golden_results(regenerate):
    if regenerate:
        golden.write(golden.ACTIONS_FILE, golden.run_action_lists(golden.full_physics_config()))
        pytest.skip(f"regenerated {golden.ACTIONS_FILE} on the full physics")
    new = golden.run_action_lists()
    stored = golden.read(golden.ACTIONS_FILE)
    assert set(new) == set(stored)
    problems = []
    for name in stored:
        problems += golden.compare_results(stored[name]["results"], new[name]["results"], name)
        if abs(new[name]["object_displacement_m"] - stored[name]["object_displacement_m"]) > golden.POINT_TOLERANCE_M:
            problems.append(f"{name}: object moved {1e3 * new[name]['object_displacement_m']:.2f} mm, golden "
                            f"{1e3 * stored[name]['object_displacement_m']:.2f} mm")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("explore", golden.EXPLORES, ids=lambda e: e["object"])
def test_seeded_explore_episode_matches_the_golden_episode(regenerate, explore, golden_explore):
    path = golden.explore_file(explore)
    if regenerate:
        golden.write(path, golden.run_explore_episode(explore, full_physics=True))
        pytest.skip(f"regenerated {path} on the full physics")
    new = golden_explore(explore)  # the suite's one run of this episode (conftest)
    stored = golden.read(path)
    assert new["config"] == stored["config"]
    problems = golden.compare_results(stored["results"], new["results"], "explore")
    for key in ("num_actions", "num_tactile_points"):
        if new[key] != stored[key]:
            problems.append(f"explore: {key} {new[key]} != golden {stored[key]}")
    budget = golden.ROBOT_TIME_TOLERANCE_S * len(stored["results"])
    if abs(new["sim_time_s"] - stored["sim_time_s"]) > budget:
        problems.append(f"explore: robot time {new['sim_time_s']:.2f} s != golden {stored['sim_time_s']:.2f} s")
    if (new["adi_instance_m"] is None) != (stored["adi_instance_m"] is None) or (
            stored["adi_instance_m"] is not None
            and abs(new["adi_instance_m"] - stored["adi_instance_m"]) > golden.ADI_TOLERANCE_M):
        problems.append(f"explore: instance ADI {new['adi_instance_m']} != golden {stored['adi_instance_m']}")
    assert not problems, "\n".join(problems)
