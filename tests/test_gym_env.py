"""The touch environment: Gymnasium's checker, seeded repeats, the candidate wrapper with NBT
as a policy, the Chamfer loss and its gradient, ACTOR's prediction, vectorised runs."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("ap_gym")
torch = pytest.importorskip("torch")

import actor_drake.gym  # noqa: E402
from actor_drake.gym import ENV_ID, ChamferLossFn, TouchReconstructionEnv  # noqa: E402
from actor_drake.gym.candidates import CandidateActionWrapper, nbt_policy  # noqa: E402
from actor_drake.gym.spaces import occupancy_window, padded_cloud  # noqa: E402
from actor_drake.planning.occupancy import BoundingBox2D, OccupancyGridConfig, make_grid  # noqa: E402
from actor_drake.reconstruction.losses import CHAMFER_ALPHA, chamfer_brute_force  # noqa: E402

pytestmark = pytest.mark.slow


def make(**settings):
    return gymnasium.make(ENV_ID, **{"object": "can", "max_actions": 3, **settings})


def rollout(env, seed: int, steps: int):
    """Observations' digests, rewards and outcomes of ``steps`` seeded random steps."""
    observation, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    trace = []
    for _ in range(steps):
        observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
        trace.append((observation["tactile_points"].tobytes(), observation["occupancy"].tobytes(),
                      observation["gripper_pose"].tobytes(), reward, info["outcome"], info["action"]))
    return trace


def test_the_environment_passes_gymnasiums_checker():
    from gymnasium.utils.env_checker import check_env

    env = make()
    check_env(env.unwrapped, skip_render_check=True)
    # The ap_gym interface: an inner action space, a prediction space, a loss.
    assert set(env.action_space.spaces) == {"action", "prediction"}
    assert env.unwrapped.inner_action_space["kind"].n == 2
    assert env.unwrapped.prediction_space.shape == (2048, 3)
    assert isinstance(env.unwrapped.loss_fn, ChamferLossFn)


def test_a_seeded_rollout_repeats_and_another_seed_differs():
    env = make()
    first, second, other = rollout(env, 5, 3), rollout(env, 5, 3), rollout(env, 6, 3)
    assert first == second
    assert [step[-1] for step in first] != [step[-1] for step in other]


def test_an_episode_ends_at_its_budget_and_reports_the_truth_and_the_loss():
    env = make(max_actions=2)
    _, info = env.reset(seed=0)
    truth = info["prediction"]["target"]
    assert truth.shape == (2048, 3) and truth[:, 2].min() >= -1e-6  # on the table, the object's own surface
    prediction = truth + np.float32(0.001)
    _, reward, terminated, _, info = env.step({"action": env.action_space["action"].sample(), "prediction": prediction})
    assert not terminated
    chamfer_m = float(info["prediction"]["metrics"]["chamfer_m"])
    expected = float(chamfer_brute_force(torch.tensor(prediction[None], dtype=torch.float64),
                                         torch.tensor(truth[None], dtype=torch.float64))[0])
    assert chamfer_m == pytest.approx(expected, rel=1e-4)
    assert 0.0005 < chamfer_m <= 2 * np.sqrt(3) * 0.001  # 1 mm off along each axis, either way
    assert reward == pytest.approx(-0.01 - CHAMFER_ALPHA * chamfer_m, rel=1e-5)
    assert info["base_reward"] == pytest.approx(-0.01)
    assert info["outcome"] in ("contact", "miss", "rejected") and "kind" in info["action"]
    _, _, terminated, _, _ = env.step({"action": env.action_space["action"].sample(), "prediction": prediction})
    assert terminated


def test_the_loss_is_the_packages_chamfer_with_a_finite_gradient(rng):
    prediction = torch.tensor(rng.random((2, 300, 3)), requires_grad=True)
    target = torch.tensor(rng.random((2, 250, 3)))
    loss = ChamferLossFn().torch(prediction, target, batch_shape=(2,))
    assert torch.allclose(loss, CHAMFER_ALPHA * chamfer_brute_force(prediction, target))
    loss.sum().backward()
    assert torch.isfinite(prediction.grad).all() and prediction.grad.abs().sum() > 0
    numpy_loss = ChamferLossFn().numpy(prediction.detach().numpy()[0], target.numpy()[0])
    assert numpy_loss == pytest.approx(float(loss[0].detach()), rel=1e-5)


def test_nbt_is_a_policy_over_the_candidate_wrapper_and_masks_hold():
    env = CandidateActionWrapper(make(max_actions=4), num_candidates=20)
    observation, _ = env.reset(seed=2)
    assert observation["candidate_features"].shape == (20, 10)
    assert env.observation_space.contains(observation)
    points = []
    for _ in range(4):
        index = nbt_policy(env, n_init_points=0)  # NBT's argmax from the start
        assert env.action_masks()[index]
        prediction = np.zeros((2048, 3), np.float32)
        observation, _, _, _, info = env.step({"action": index, "prediction": prediction})
        assert info["candidate"] == index and not info["invalid_action"]
        points.append(info["num_tactile_points"])
    assert points[-1] > 0  # NBT's touches find the can


def test_a_masked_out_choice_runs_nbts_pick_and_says_so():
    env = CandidateActionWrapper(make(max_actions=2), num_candidates=10)
    env.reset(seed=3)
    env.view.mask[:] = False
    env.view.mask[4] = True
    _, _, _, _, info = env.step({"action": 0, "prediction": np.zeros((2048, 3), np.float32)})
    assert info["invalid_action"] and info["candidate"] == 4


def test_actor_prediction_uses_the_network_once_there_are_points():
    from actor_drake.gym.prediction import actor_prediction

    env = CandidateActionWrapper(make(max_actions=6), num_candidates=20)
    env.reset(seed=0)
    blind = actor_prediction(env)
    lower, upper = env.unwrapped.episode.obstacle.lower, env.unwrapped.episode.obstacle.upper
    assert blind.shape == (2048, 3)
    assert np.all(blind >= lower - 1e-6) and np.all(blind <= upper + 1e-6)  # the box's surface
    for _ in range(6):
        info = env.step({"action": nbt_policy(env, n_init_points=0), "prediction": actor_prediction(env)})[-1]
    assert info["num_tactile_points"] >= 10
    final = actor_prediction(env)
    truth = info["prediction"]["target"]
    loss = ChamferLossFn()
    assert loss.numpy(final, truth) < loss.numpy(blind, truth)  # the network beats the blind guess


def test_a_training_object_is_drawn_per_seed_from_the_families_not_the_test_objects():
    from actor_drake.objects import TEST_OBJECTS

    env = make(object=None, category="cup", max_actions=1)
    _, first = env.reset(seed=11)
    _, again = env.reset(seed=11)
    _, other = env.reset(seed=12)
    assert first["object"] == again["object"] != other["object"]
    assert first["object"].startswith("cup:") and first["category"] == "cup"
    assert first["object"] not in TEST_OBJECTS
    family = first["object"].split(":")[1]
    from actor_drake.objects.families import HELD_OUT_FAMILIES

    assert family != HELD_OUT_FAMILIES["cup"]


def test_it_runs_vectorised_one_diagram_per_process():
    envs = gymnasium.vector.AsyncVectorEnv([lambda: make(max_actions=2) for _ in range(2)])
    try:
        observations, infos = envs.reset(seed=[0, 1])
        assert observations["occupancy"].shape == (2, 32, 32, 40)
        actions = envs.action_space.sample()
        observations, rewards, terminated, _, infos = envs.step(actions)
        assert rewards.shape == (2,) and np.all(np.isfinite(rewards))
        assert observations["num_actions"].tolist() == [1, 1]
    finally:
        envs.close()


def test_the_dynamic_mode_runs_on_request():
    env = make(contact="dynamic", max_actions=1)
    _, info = env.reset(seed=0)
    assert info["contact"] == "dynamic"
    _, _, terminated, _, info = env.step(env.action_space.sample())
    assert terminated and info["sim_duration_s"] > 0


def test_observation_helpers_pad_and_window():
    rows, mask, dropped = padded_cloud(np.ones((5, 3)) * 0.1, 3)
    assert rows.shape == (3, 3) and mask.tolist() == [1, 1, 1] and dropped == 2
    grid = make_grid(BoundingBox2D((-0.05, -0.05), (0.05, 0.05)), OccupancyGridConfig(height_m=0.2))
    grid.log_odds[:] = 0.0  # every cell unknown (p = 0.5)
    window = occupancy_window(grid, (20, 20, 30))
    assert window.shape == (20, 20, 30)
    assert np.isclose(window[10, 10, 5], 0.5) and window[0, 0, 0] < 0.5  # the grid inside, "free" around it
    assert np.allclose(window[:, :, 25], window[0, 0, 0])  # above the grid's top
    assert np.isclose(window[4:16, 4:16, :20], 0.5).all()  # 14 cells (10 cm + 2 cm margins) centred
