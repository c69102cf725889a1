"""The ViP video encoders: f_theta's contract, persistence, VideoMAE adapter, training, DVD, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from lerobot_vip.encoders import (
    Conv3dBackbone,
    Conv3dBackboneConfig,
    VideoInputError,
    VideoMAEBackbone,
    ViPEncoderConfig,
    ViPVideoEncoder,
    load_video_encoder,
)
from lerobot_vip.encoders.augment import VideoAugmentation
from lerobot_vip.encoders.human_clips import preprocess_items
from lerobot_vip.encoders.train_encoder import TrainEncoderConfig, parse_args, train_all
from lerobot_vip.similarity.dvd import DVDSimilarity, sample_pairs

TINY_BACKBONE = {"widths": [4, 8], "num_classes": 3}


def synthetic_clips(
    num_classes: int, per_class: int, seed: int, frames: int = 10, size: int = 24
) -> list[dict]:
    """A bright square moving right (class 0), left (1) or down (2) over a random dark background."""
    rng = np.random.default_rng(seed)
    directions = [(0, 1), (0, -1), (1, 0)]
    items = []
    for label in range(num_classes):
        for _ in range(per_class):
            video = rng.integers(0, 60, (frames, size, size, 3), dtype=np.uint8)
            colour = rng.integers(150, 256, 3)
            dy, dx = directions[label]
            y, x = rng.integers(6, size - 10, 2)
            for t in range(frames):
                cy, cx = y + dy * (t - frames // 2) // 2 + 2, x + dx * (t - frames // 2) // 2 + 2
                video[t, max(cy, 0) : cy + 5, max(cx, 0) : cx + 5] = colour
            items.append({"frames": video, "label": label, "class_name": f"class {label}"})
    return items


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
    torch.set_num_threads(1)


@pytest.fixture
def clip() -> np.ndarray:
    return np.random.default_rng(1).integers(0, 256, (12, 20, 30, 3), dtype=np.uint8)


def tiny_encoder(head: str = "projection", **overrides) -> ViPVideoEncoder:
    backbone = Conv3dBackbone(Conv3dBackboneConfig(**{**TINY_BACKBONE, **overrides}))
    return ViPVideoEncoder.from_backbone(backbone, head=head, embedding_dim=16, num_frames=6, image_size=16)


@pytest.mark.parametrize("head", ["projection", "none", "class_probs"])
def test_encode_contract_and_determinism(clip, head):
    enc = tiny_encoder(head)
    e = enc.encode(clip)
    assert e.dtype == np.float32 and e.shape == (enc.embedding_dim,)
    assert np.linalg.norm(e) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_array_equal(e, enc.encode(clip.copy()))
    batch = enc.encode_batch([clip, clip[:5], clip[:, :10]])
    assert batch.shape == (3, enc.embedding_dim)
    np.testing.assert_allclose(batch[0], e, atol=1e-6)  # batching does not change an embedding


def test_preprocess_samples_and_resizes(clip):
    enc = tiny_encoder()
    x = enc.preprocess(clip)
    assert x.shape == (6, 3, 16, 16) and x.dtype == torch.float32 and 0 <= x.min() and x.max() <= 1
    # a clip shorter than num_frames (but >= min_frames) repeats frames instead of failing
    assert enc.preprocess(clip[:3]).shape == (6, 3, 16, 16)


@pytest.mark.parametrize("head", ["projection", "none", "class_probs"])
def test_save_load_round_trip(tmp_path, clip, head):
    enc = tiny_encoder(head, inputs=["rgb", "diff", "change"], temporal_pool="max")
    enc.save_pretrained(tmp_path / "enc")
    config = json.loads((tmp_path / "enc" / "config.json").read_text())
    assert config["encoder_type"] == "vip" and config["backbone_type"] == "conv3d" and config["head"] == head
    loaded = load_video_encoder(tmp_path / "enc", expected_dim=enc.embedding_dim)
    assert isinstance(loaded, ViPVideoEncoder)
    np.testing.assert_array_equal(enc.encode(clip), loaded.encode(clip))
    for (k, a), (_, b) in zip(enc.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert torch.equal(a, b), k


def test_load_errors_for_other_dimension_or_backbone(tmp_path):
    enc = tiny_encoder()
    enc.save_pretrained(tmp_path / "enc")
    with pytest.raises(ValueError, match="16-dimensional.*32 are needed"):
        load_video_encoder(tmp_path / "enc", expected_dim=32)
    config = json.loads((tmp_path / "enc" / "config.json").read_text())
    config["backbone"]["widths"] = [4, 12]  # weights saved for [4, 8]
    (tmp_path / "enc" / "config.json").write_text(json.dumps(config))
    with pytest.raises((ValueError, RuntimeError), match="another backbone or dimension|size mismatch"):
        load_video_encoder(tmp_path / "enc")
    config["backbone_type"] = "no_such_backbone"
    (tmp_path / "enc" / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="Unknown backbone type"):
        load_video_encoder(tmp_path / "enc")


def test_head_dimension_checked():
    backbone = {"widths": [4, 8], "num_classes": 3, "temporal_pool": "mean"}
    with pytest.raises(ValueError, match="set embedding_dim=8"):
        ViPVideoEncoder(ViPEncoderConfig(embedding_dim=16, head="none", backbone=backbone))
    with pytest.raises(ValueError, match="classifier"):
        ViPVideoEncoder(
            ViPEncoderConfig(embedding_dim=8, head="class_probs", backbone={**backbone, "num_classes": 0})
        )
    with pytest.raises(ValueError, match="head must be one of"):
        ViPEncoderConfig(head="mlp")


@pytest.mark.parametrize(
    "frames, match",
    [
        (np.zeros((8, 16, 16), np.uint8), "grayscale"),
        (np.zeros((8, 16, 16, 4), np.uint8), "alpha"),
        (np.zeros((8, 16, 16, 3), np.float32), "uint8"),
        (np.zeros((1, 16, 16, 3), np.uint8), "at least 2"),
        (np.zeros((16, 16, 3), np.uint8), "grayscale"),
    ],
)
def test_bad_frames(frames, match):
    with pytest.raises(VideoInputError, match=match):
        tiny_encoder().encode(frames)


@pytest.mark.parametrize("extra", [{}, {"grayscale_prob": 1.0, "zoom_out_prob": 1.0, "zoom_out_min": 0.4}])
def test_augmentation_is_seeded_and_keeps_shape(extra):
    x = torch.rand(2, 6, 3, 16, 16)
    aug = VideoAugmentation(**extra)
    a = aug(x, torch.Generator().manual_seed(3))
    assert a.shape == x.shape and 0 <= a.min() and a.max() <= 1
    assert torch.equal(a, aug(x, torch.Generator().manual_seed(3)))
    assert not torch.equal(a, aug(x, torch.Generator().manual_seed(4)))
    if extra:
        assert torch.equal(a[:, :, 0], a[:, :, 1])  # gray


def test_zoom_out_places_a_shrunk_clip_on_a_flat_canvas():
    x = torch.zeros(1, 4, 3, 20, 20)
    x[..., 8:12, 8:12] = 1.0
    out = VideoAugmentation._zoom_out(x[0], 0.5, torch.Generator().manual_seed(0))  # (4, 3, 20, 20)
    assert out.shape == (4, 3, 20, 20)
    assert (out == x.mean()).float().mean() >= 0.75 - 1e-6  # three quarters of the frame is canvas


# --- VideoMAE through transformers, offline with a tiny random config ---------------------------------------
def tiny_videomae_config():
    from transformers import VideoMAEConfig

    return VideoMAEConfig(
        image_size=32, patch_size=16, num_frames=4, tubelet_size=2, hidden_size=32, num_hidden_layers=2,
        num_attention_heads=2, intermediate_size=64, num_labels=3, use_mean_pooling=True,
    )  # fmt: skip


@pytest.mark.parametrize("head", ["projection", "none", "class_probs"])
def test_videomae_adapter_round_trip(tmp_path, clip, head):
    backbone = VideoMAEBackbone.from_hf_config(tiny_videomae_config())
    enc = ViPVideoEncoder.from_backbone(backbone, head=head, embedding_dim=8)
    assert (enc.config.num_frames, enc.config.image_size) == (4, 32)
    e = enc.encode(clip)
    assert e.shape == (enc.embedding_dim,) and np.isfinite(e).all()
    enc.save_pretrained(tmp_path / "mae")
    np.testing.assert_array_equal(load_video_encoder(tmp_path / "mae").encode(clip), e)


def test_videomae_from_local_transformers_dir(tmp_path, clip):
    """The Hub path (`from_hf_pretrained`) on a local transformers-format directory: no download."""
    from transformers import VideoMAEForVideoClassification

    hf = VideoMAEForVideoClassification(tiny_videomae_config()).eval()
    hf.save_pretrained(tmp_path / "hf")
    (tmp_path / "hf" / "preprocessor_config.json").write_text(
        json.dumps({"image_mean": [0.5] * 3, "image_std": [0.5] * 3})
    )
    backbone = VideoMAEBackbone.from_hf_pretrained(str(tmp_path / "hf"))
    assert backbone.config.image_mean == [0.5] * 3 and backbone.config.num_classes == 3
    enc = ViPVideoEncoder.from_backbone(backbone, head="class_probs")
    x = enc.preprocess(clip)[None]
    with torch.no_grad():
        expected = hf(pixel_values=(x - 0.5) / 0.5).logits.softmax(-1)
    np.testing.assert_allclose(
        enc.encode(clip), torch.nn.functional.normalize(expected, dim=-1)[0].numpy(), atol=1e-5
    )
    with pytest.raises(ValueError, match="needs 4"):
        ViPVideoEncoder(
            ViPEncoderConfig(
                num_frames=16, image_size=32, backbone_type="videomae", backbone=backbone.config_dict()
            )
        )


# --- DVD-style discriminator ------------------------------------------------------------------------------
def test_dvd_score_symmetric_and_round_trip(tmp_path):
    dvd = DVDSimilarity(feature_dim=6, hidden_dim=8).eval()
    lib = np.random.default_rng(0).normal(size=(5, 6)).astype(np.float32)
    s = dvd.score(lib[0], lib)
    assert s.shape == (5,) and ((0 <= s) & (s <= 1)).all()
    np.testing.assert_allclose(dvd.score(lib, lib), dvd.score(lib, lib).T, atol=1e-6)
    dvd.save_pretrained(tmp_path / "dvd")
    np.testing.assert_array_equal(
        DVDSimilarity.from_pretrained(tmp_path / "dvd", 6).score(lib[:2], lib), dvd.score(lib[:2], lib)
    )
    with pytest.raises(ValueError, match="6-dimensional"):
        DVDSimilarity.from_pretrained(tmp_path / "dvd", expected_feature_dim=7)
    with pytest.raises(ValueError, match="width 6"):
        dvd.score(lib[0, :3], lib)


def test_dvd_pairs_balanced():
    labels = np.array([0, 0, 1, 1, 2, 2])
    a, b, same = sample_pairs(labels, 100, np.random.default_rng(0), num_views=2)
    assert same.mean() == pytest.approx(0.5, abs=0.05)
    np.testing.assert_array_equal(same, (labels[a // 2] == labels[b // 2]).astype(np.float32))
    assert not np.any(a == b)
    with pytest.raises(ValueError, match="single class"):
        sample_pairs(np.zeros(4, int), 10, np.random.default_rng(0))


# --- training command -------------------------------------------------------------------------------------
def test_train_all_end_to_end(tmp_path):
    cfg = TrainEncoderConfig(
        dataset="synthetic", output_dir=str(tmp_path / "out"), num_frames=6, image_size=16, widths="4,8",
        epochs=2, batch_size=8, head_epochs=3, num_views=2, dvd_steps=20, embedding_dim=8, progress=False,
    )  # fmt: skip
    probe = tiny_encoder()
    train = preprocess_items(synthetic_clips(3, 8, seed=0), probe, progress=False)
    val = preprocess_items(synthetic_clips(3, 3, seed=1), probe, progress=False)
    metrics = train_all(cfg, train, val)
    assert set(metrics["retrieval"]) == {"vip", "backbone_cosine", "class_probs", "dvd"}
    assert 0 <= metrics["validation_top1"] <= 1 and metrics["num_train_clips"] == 24
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["seed"] == 0
    clip = synthetic_clips(1, 1, seed=2)[0]["frames"]
    assert load_video_encoder(tmp_path / "out" / "vip", expected_dim=8).encode(clip).shape == (8,)
    assert load_video_encoder(tmp_path / "out" / "backbone_cosine").embedding_dim == 16  # meanmax of width 8
    DVDSimilarity.from_pretrained(tmp_path / "out" / "dvd", expected_feature_dim=16)


def test_single_class_dataset_rejected(tmp_path):
    probe = tiny_encoder()
    one = preprocess_items(
        [c for c in synthetic_clips(2, 4, seed=0) if c["label"] == 0], probe, progress=False
    )
    with pytest.raises(ValueError, match="1 class"):
        train_all(TrainEncoderConfig(dataset="x", output_dir=str(tmp_path), progress=False), one, one)


def test_cli_flags_parse():
    cfg = parse_args(["--dataset", "d", "--temperature", "0.2", "--no-progress", "--widths", "8,16"])
    assert cfg.temperature == 0.2 and not cfg.progress and cfg.widths == "8,16"


def test_train_all_with_a_frozen_videomae(tmp_path):
    """The paper's setting: a given classifier backbone (here a tiny local one), only f^p_theta and DVD train."""
    from transformers import VideoMAEForVideoClassification

    VideoMAEForVideoClassification(tiny_videomae_config()).save_pretrained(tmp_path / "hf")
    cfg = TrainEncoderConfig(
        dataset="synthetic", output_dir=str(tmp_path / "out"), backbone="videomae", videomae_id=str(tmp_path / "hf"),
        batch_size=8, head_epochs=2, num_views=2, dvd_steps=10, embedding_dim=8, progress=False,
    )  # fmt: skip
    probe = ViPVideoEncoder.from_backbone(VideoMAEBackbone.from_hf_pretrained(str(tmp_path / "hf")))
    train = preprocess_items(synthetic_clips(3, 4, seed=0), probe, progress=False)
    metrics = train_all(cfg, train, preprocess_items(synthetic_clips(3, 2, seed=1), probe, progress=False))
    assert metrics["validation_top1"] is None and metrics["timings"]["backbone_seconds"] == 0.0
    loaded = load_video_encoder(tmp_path / "out" / "vip", expected_dim=8)
    assert loaded.config.backbone_type == "videomae" and (
        loaded.config.num_frames,
        loaded.config.image_size,
    ) == (4, 32)


def test_merge_clips_maps_labels_by_class_name():
    import numpy as np
    import torch

    from lerobot_vip.encoders.human_clips import HumanClips, merge_clips

    base = HumanClips(
        torch.zeros(3, 2, 3, 4, 4, dtype=torch.uint8), np.array([0, 1, 2]), {0: "a", 1: "b", 2: "c"}
    )
    extra = HumanClips(torch.ones(2, 2, 3, 4, 4, dtype=torch.uint8), np.array([0, 1]), {0: "c", 1: "a"})
    merged = merge_clips(base, extra)
    assert merged.labels.tolist() == [0, 1, 2, 2, 0] and len(merged) == 5
    with pytest.raises(ValueError, match="not in the base split"):
        merge_clips(base, HumanClips(extra.clips, np.array([0, 0]), {0: "zzz"}))


def test_persist_stream_keeps_a_lasting_change_and_drops_a_passing_hand():
    """conv3d's ``persist`` stream: a pixel that changes at frame 2 and stays changed shows from 4 frames later on;
    a pixel a "hand" covers for two frames never does; the stream has the shape of the others."""
    from lerobot_vip.encoders.conv3d import (
        PERSIST_WINDOW,
        Conv3dBackbone,
        Conv3dBackboneConfig,
        persistent_change,
    )

    clips = torch.zeros(1, 10, 3, 4, 4)
    clips[:, 2:, :, 0, 0] = 1.0  # the object: changed from frame 2 to the end
    clips[:, 5:7, :, 3, 3] = 1.0  # the hand: passes over pixel (3, 3) during frames 5-6
    persist = persistent_change(clips)  # (1, 9, 3, 4, 4); index t - 1 is frame t
    assert persist.shape == (1, 9, 3, 4, 4)
    lasting = persist[0, :, 0, 0, 0]
    assert torch.all(lasting[: 2 + PERSIST_WINDOW - 2] == 0) and torch.all(
        lasting[2 + PERSIST_WINDOW - 2 :] == 1
    )
    assert torch.all(persist[0, :, :, 3, 3] == 0)
    change = clips[:, 1:] - clips[:, :1]
    assert torch.all(change[0, 4:6, :, 3, 3] == 1)  # the plain change stream does show the hand
    backbone = Conv3dBackbone(Conv3dBackboneConfig(inputs=["diff", "persist"], widths=[4, 8], num_classes=0))
    assert backbone.streams(clips).shape == (1, 6, 9, 4, 4)
