"""The VideoEncoder contract (uint8 (T, H, W, 3) -> (D,)), shown on the training-free pixel-stats encoder."""

import json

import numpy as np
import pytest

from lerobot_vip.encoders import (
    PixelStatsEncoder,
    PixelStatsEncoderConfig,
    VideoInputError,
    load_video_encoder,
)


def clip(rng, t=10, h=20, w=20):
    return rng.integers(0, 255, size=(t, h, w, 3), dtype=np.uint8)


def test_encode_is_deterministic_and_unit_norm(rng, pixel_encoder):
    frames = clip(rng)
    a, b = pixel_encoder.encode(frames), pixel_encoder.encode(frames.copy())
    assert a.shape == (pixel_encoder.embedding_dim,) and a.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    assert abs(np.linalg.norm(a) - 1) < 1e-5


def test_save_load_round_trip(tmp_path, rng, pixel_encoder):
    pixel_encoder.save_pretrained(tmp_path / "enc")
    loaded = load_video_encoder(tmp_path / "enc")
    assert isinstance(loaded, PixelStatsEncoder)
    frames = clip(rng)
    np.testing.assert_array_equal(loaded.encode(frames), pixel_encoder.encode(frames))


def test_batch_matches_single(rng, pixel_encoder):
    clips = [clip(rng, t=t) for t in (4, 9, 30)]
    batch = pixel_encoder.encode_batch(clips)
    for c, row in zip(clips, batch, strict=True):
        np.testing.assert_allclose(pixel_encoder.encode(c), row, atol=1e-6)


@pytest.mark.parametrize(
    ("frames", "match"),
    [
        (np.zeros((5, 8, 8), np.uint8), "grayscale"),
        (np.zeros((5, 8, 8, 4), np.uint8), "alpha"),
        (np.zeros((5, 8, 8, 3), np.float32), "uint8"),
        (np.zeros((1, 8, 8, 3), np.uint8), "at least 2"),
        (np.zeros((8, 8, 3, 2, 1), np.uint8), "shape"),
    ],
)
def test_bad_frames_are_rejected(pixel_encoder, frames, match):
    with pytest.raises(VideoInputError, match=match):
        pixel_encoder.encode(frames)


def test_expected_dim_mismatch(tmp_path, pixel_encoder):
    pixel_encoder.save_pretrained(tmp_path / "enc")
    with pytest.raises(ValueError, match="re-embed"):
        load_video_encoder(tmp_path / "enc", expected_dim=pixel_encoder.embedding_dim + 1)


def test_weights_from_another_dimension_are_rejected(tmp_path):
    PixelStatsEncoder(PixelStatsEncoderConfig(embedding_dim=8)).save_pretrained(tmp_path / "enc")
    config = json.loads((tmp_path / "enc" / "config.json").read_text())
    config["embedding_dim"] = 16
    (tmp_path / "enc" / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="another backbone or dimension"):
        load_video_encoder(tmp_path / "enc")


def test_missing_encoder_names_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        load_video_encoder(tmp_path / "nowhere")
