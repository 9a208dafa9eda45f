"""p2t's own systems as Gymnasium environments."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import p2t  # noqa: F401  (registers the environments)

IDS = [
    "p2t/Pendulum-v0",
    "p2t/DoublePendulum-v0",
    "p2t/PendulumGravity-v0",
    "p2t/CartPoleSwingup-v0",
]


@pytest.mark.parametrize("env_id", IDS)
def test_each_passes_gymnasiums_checker(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize(("env_id", "links", "side"), [(IDS[0], 1, 40), (IDS[1], 2, 48)])
def test_observations_are_frames_and_the_state_is_in_info(
    env_id: str, links: int, side: int
) -> None:
    env = gymnasium.make(env_id)
    observation, info = env.reset(seed=0)
    assert observation.shape == (side, side, 1) and observation.dtype == np.uint8
    assert observation.max() == 255 and observation.min() == 0
    np.testing.assert_array_equal(info["state"], np.zeros(2 * links))
    assert env.action_space.shape == (links,)
    np.testing.assert_array_equal(env.action_space.high, np.full(links, 6.0))
    base_only = np.eye(links, dtype=np.float32)[0] * 6.0
    observation, reward, terminated, truncated, info = env.step(base_only)
    assert info["state"][0] > 0.0, "a positive base torque turns link 1 counter-clockwise"
    assert not (terminated or truncated)
    assert env.observation_space.contains(observation)


def test_the_reward_is_minus_the_squared_angle_error_to_up() -> None:
    env = gymnasium.make("p2t/Pendulum-v0")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert reward == pytest.approx(-math.pi**2)
    system = env.unwrapped.system
    for _ in range(30):
        reward = system.step([6.0])
    error = math.pi - abs(math.remainder(system.link_angles()[0], 2 * math.pi))
    assert reward == pytest.approx(-(error**2))


def test_the_cartpole_pushes_its_cart_and_rewards_the_tip_distance() -> None:
    env = gymnasium.make("p2t/CartPoleSwingup-v0")
    observation, info = env.reset(seed=0)
    assert observation.shape == (48, 48, 1)
    np.testing.assert_array_equal(info["state"], np.zeros(4))
    np.testing.assert_array_equal(env.action_space.high, [10.0])
    _, reward, _, _, info = env.step(np.array([10.0], dtype=np.float32))
    theta, _, x, velocity = info["state"]
    assert x > 0.0 and velocity > 0.0, "a positive force pushes the cart towards +x"
    assert theta < 0.0, "the pole lags behind the cart"
    pole = 0.5  # PILCO's code's pole, metres
    tip = math.hypot(x + pole * math.sin(theta), -pole * math.cos(theta) - pole)
    assert reward == pytest.approx(-tip)
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([10.0], dtype=np.float32))
    assert abs(info["state"][2]) < 1.1, "the stop holds the cart at the rail's end"


def test_an_episode_lasts_p2ts_100_steps() -> None:
    env = gymnasium.make("p2t/Pendulum-v0")
    env.reset(seed=0)
    steps = 0
    truncated = False
    while not truncated:
        _, _, _, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        steps += 1
    assert steps == 100


def test_an_unknown_preset_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="triple-pendulum"):
        p2t.System("triple-pendulum")
