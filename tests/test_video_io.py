"""Prompt-video reading: only the frames the encoder samples are kept, downscaled as they are decoded."""

import warnings

import numpy as np
import pytest

from lerobot_vip.encoders.base import sample_frame_indices
from lerobot_vip.video_io import PromptVideoError, probe_video, read_prompt_clip, read_video, write_video


def moving_square(num_frames: int, height: int = 48, width: int = 80) -> np.ndarray:
    """uint8 (T, H, W, 3): a bright square crossing a dark frame, so every frame differs."""
    frames = np.full((num_frames, height, width, 3), 30, np.uint8)
    for t in range(num_frames):
        x = int(t * (width - 12) / max(1, num_frames - 1))
        frames[t, 16:28, x : x + 12] = (250, 200, 40)
    return frames


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])  # MP4 stores its frame count, WebM does not
def test_sampled_read_keeps_exactly_the_frames_the_encoder_samples(tmp_path, suffix):
    path = write_video(tmp_path / f"clip{suffix}", moving_square(37))
    full = read_video(path)
    assert probe_video(path).num_frames == len(full) == 37
    sampled = read_video(path, num_frames=16)
    np.testing.assert_array_equal(sampled, full[sample_frame_indices(37, 16)])


def test_arrays_and_frame_folders_are_sampled_the_same_way(tmp_path):
    frames = moving_square(23)
    np.save(tmp_path / "clip.npy", frames)
    folder = tmp_path / "frames"
    folder.mkdir()
    from PIL import Image

    for i, frame in enumerate(frames):
        Image.fromarray(frame).save(folder / f"{i:04d}.png")
    expected = frames[sample_frame_indices(23, 8)]
    np.testing.assert_array_equal(read_video(tmp_path / "clip.npy", num_frames=8), expected)
    np.testing.assert_array_equal(read_video(folder, num_frames=8), expected)
    assert probe_video(folder).num_frames == probe_video(tmp_path / "clip.npy").num_frames == 23


def test_large_frames_are_downscaled_as_they_are_decoded(tmp_path):
    frames = np.repeat(np.repeat(moving_square(12, 60, 100), 4, axis=1), 4, axis=2)  # (12, 240, 400, 3)
    path = write_video(tmp_path / "big.mp4", frames)
    small = read_video(path, num_frames=6, max_side=100)
    assert small.shape == (6, 60, 100, 3)  # aspect ratio kept, longer side = max_side
    reference = read_video(path, num_frames=6, max_side=None)
    assert reference.shape == (6, 240, 400, 3)
    # The same picture: the 4x-smaller frames match the full frames averaged over 4 x 4 blocks.
    pooled = reference.reshape(6, 60, 4, 100, 4, 3).mean(axis=(2, 4))
    assert np.abs(small.astype(float) - pooled).mean() < 6.0
    # Arrays are downscaled the same way.
    assert read_video(_save(tmp_path, frames), num_frames=6, max_side=100).shape == (6, 60, 100, 3)


def _save(tmp_path, frames):
    np.save(tmp_path / "big.npy", frames)
    return tmp_path / "big.npy"


def test_prompt_clip_length_checks_name_the_encoders_minimum(tmp_path):
    np.save(tmp_path / "one.npy", moving_square(1))
    with pytest.raises(PromptVideoError, match="needs at least 2"):
        read_prompt_clip(tmp_path / "one.npy", num_frames=16, image_size=32, min_frames=2)
    np.save(tmp_path / "three.npy", moving_square(3))
    with pytest.warns(UserWarning, match="fewer than the 16 frames the encoder samples"):
        clip = read_prompt_clip(tmp_path / "three.npy", num_frames=16, image_size=32, min_frames=2)
    assert clip.shape[0] == 16
    np.save(tmp_path / "long.npy", moving_square(40))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_prompt_clip(tmp_path / "long.npy", 16, 32, 2).shape[0] == 16


def test_prompt_clip_embeds_like_the_whole_video(tmp_path, pixel_encoder):
    """Sampling before the encoder changes nothing when the frames are small enough to keep as they are."""
    c = pixel_encoder.config
    path = write_video(tmp_path / "clip.mp4", moving_square(30, 48, 4 * c.image_size))  # not downscaled
    clip = read_prompt_clip(path, c.num_frames, c.image_size, c.min_frames)
    np.testing.assert_allclose(pixel_encoder.encode(clip), pixel_encoder.encode(read_video(path)), atol=1e-6)
