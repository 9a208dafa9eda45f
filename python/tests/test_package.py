"""The package as a user first meets it: import, frames from images, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import p2t


def test_the_package_imports_with_its_surface() -> None:
    for name in ["learn", "Model", "Controller", "System", "frame", "Run", "KNOWN"]:
        assert hasattr(p2t, name), name
    assert "Pendulum-v1" in p2t.KNOWN
    assert p2t.learn.__doc__ and "frame_skip" in p2t.learn.__doc__


def test_a_frame_is_the_area_averaged_luma_of_an_image() -> None:
    image = np.zeros((4, 4, 3), dtype=np.uint8)
    image[:2, :2] = 255  # a white top-left quadrant
    image[2:, 2:, 0] = 255  # a red bottom-right quadrant
    frame = p2t.frame(image, 2)
    assert frame.shape == (2, 2) and frame.dtype == np.float32
    np.testing.assert_allclose(frame, [[1.0, 0.0], [0.0, 0.299]], atol=1e-6)


def test_a_float_gray_image_of_the_frame_size_is_kept_as_it_is() -> None:
    image = np.linspace(0.0, 1.0, 9, dtype=np.float32).reshape(3, 3)
    np.testing.assert_array_equal(p2t.frame(image, 3), image)


def test_a_non_contiguous_image_is_read_in_its_logical_order() -> None:
    image = np.arange(16, dtype=np.uint8).reshape(4, 4)
    np.testing.assert_allclose(p2t.frame(image.T, 4), image.T / 255.0, atol=1e-6)


@pytest.mark.parametrize(
    ("image", "error", "words"),
    [
        (np.zeros(5, dtype=np.uint8), ValueError, "shape (5,)"),
        (np.zeros((4, 4, 2), dtype=np.uint8), ValueError, "channels, got 2"),
        (np.full((4, 4), 255.0), ValueError, "outside [0, 1]"),
        (np.zeros((4, 4), dtype=np.int64), TypeError, "dtype int64"),
    ],
)
def test_a_bad_image_is_refused_with_what_is_wrong(
    image: np.ndarray, error: type[Exception], words: str
) -> None:
    with pytest.raises(error, match=None) as caught:
        p2t.frame(image, 2)
    assert words in str(caught.value)


def test_a_model_from_nowhere_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no such folder"):
        p2t.Model.load(tmp_path / "nowhere")
    with pytest.raises(FileNotFoundError, match="loading the model in .*model.json"):
        p2t.Model.load(tmp_path)
