"""The pieces for a loop of one's own: a run's model, its features and predictions, and a
controller driving Pendulum-v1 frame by frame."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import p2t


@pytest.fixture(scope="module")
def model(tiny_run: p2t.Run) -> p2t.Model:
    return p2t.Model.load(tiny_run.out)


def test_a_run_folder_and_its_checkpoint_load_the_same_model(
    tiny_run: p2t.Run, model: p2t.Model
) -> None:
    checkpoint = p2t.Model.load(tiny_run.out / "checkpoints" / "trial-2")
    image = gymnasium.make("Pendulum-v1", render_mode="rgb_array")
    image.reset(seed=1)
    frame = image.render()
    np.testing.assert_array_equal(model.encode(frame), checkpoint.encode(frame))
    assert model.image_side == 40 and model.n_controls == 1 and model.u_max == [2.0]
    assert model.system["name"] == "Pendulum-v1" and model.system["steps_per_decision"] == 4


def test_encode_predict_and_decode_have_the_models_shapes(model: p2t.Model) -> None:
    env = gymnasium.make("Pendulum-v1", render_mode="rgb_array")
    env.reset(seed=2)
    frames = [env.render()]
    env.step(np.array([2.0], dtype=np.float32))
    frames.append(env.render())
    z = model.encode_batch(frames)
    assert z.shape == (2, model.latent_dim) and np.all(np.isfinite(z))
    # The matrix kernels are chosen by shape, so a frame alone and in a batch agree to rounding.
    np.testing.assert_allclose(z[1], model.encode(frames[1]), rtol=1e-5, atol=1e-6)
    z_next = model.predict(z[0], z[1], [2.0])
    assert z_next.shape == (model.latent_dim,)
    assert not np.allclose(z_next, model.predict(z[0], z[1], [-2.0])), "the input matters"
    image = model.decode(z_next)
    assert image.shape == (40, 40) and 0.0 <= image.min() and image.max() <= 1.0
    assert model.frame(frames[0]).shape == (40, 40)
    with pytest.raises(ValueError, match="z_now must hold 2 finite value"):
        model.predict(z[0], [0.0], [1.0])
    with pytest.raises(ValueError, match="u must hold 1 finite value"):
        model.predict(z[0], z[1], [1.0, 2.0])


def test_a_controller_drives_pendulum_frame_by_frame(model: p2t.Model) -> None:
    env = gymnasium.make("Pendulum-v1", render_mode="rgb_array")
    controller = p2t.Controller(model, p2t.pendulum_upright(env), seed=1)

    def episode() -> list[float]:
        env.reset(seed=7)
        controller.reset()
        torques = []
        for _ in range(5):
            u = controller.act(env.render())
            assert u.shape == (1,) and abs(u[0]) <= 2.0
            torques.append(float(u[0]))
            for _ in range(4):
                env.step(u.astype(np.float32))
        return torques

    first = episode()
    assert len(set(first)) > 1, "the decisions follow the frames"
    again = p2t.Controller(model, p2t.pendulum_upright(env), seed=1)
    controller = again
    assert episode() == first, "the same seed and frames give the same decisions"


def test_a_controller_refuses_a_target_of_another_kind(model: p2t.Model) -> None:
    with pytest.raises(ValueError, match="the target image"):
        p2t.Controller(model, np.full((40, 40), 2.0))
    with pytest.raises(ValueError, match="horizon"):
        p2t.Controller(model, np.zeros((40, 40)), overrides=["nmpc.horizon=0"])
