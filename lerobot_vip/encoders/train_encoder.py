"""Train the video encoders and similarities from a human-video dataset (paper III-D, IV-C ablations).

    python -m lerobot_vip.encoders.train_encoder --dataset <dir or Hub id> --output-dir outputs/encoders/default

Reads the ``train`` and ``validation`` splits with ``lerobot_vip.human_video_dataset.load_human_videos``,
then: pretrains the conv3d backbone f^b for classification (or, with ``--backbone videomae``, loads
``--videomae-id`` as a given, frozen classifier), trains the SupCon projection head f^p_theta (backbone
frozen) and the DVD-style pair discriminator (human pairs only). Writes, under ``--output-dir``:

    vip/              ViP encoder f_theta = f^p_theta(f^b(.))   (head="projection"; load_video_encoder)
    backbone_cosine/  cosine in representation space, e = f^b / |f^b| (head="none"; ablation)
    class_probs/      e = softmax(classifier(f^b)) / |.|         (head="class_probs"; lever)
    dvd/              DVDSimilarity over backbone_cosine's features (ablation)
    metrics.json      human-validation top-1 and k-NN retrieval accuracy per similarity, timings

and prints the metrics as JSON. Run it with ``nice`` on a shared machine; ``--threads`` sets torch's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lerobot_vip.encoders.augment import VideoAugmentation
from lerobot_vip.encoders.conv3d import Conv3dBackbone, Conv3dBackboneConfig
from lerobot_vip.encoders.human_clips import HumanClips, load_human_split, merge_clips
from lerobot_vip.encoders.human_metrics import classification_accuracy, retrieval_metrics
from lerobot_vip.encoders.training import (
    extract_view_features,
    pretrain_backbone,
    train_dvd,
    train_projection_head,
)
from lerobot_vip.encoders.videomae import DEFAULT_VIDEOMAE_ID, VideoMAEBackbone
from lerobot_vip.encoders.vip_encoder import ViPEncoderConfig, ViPVideoEncoder
from lerobot_vip.human_video_dataset import read_dataset_info
from lerobot_vip.similarity.dvd import DVDSimilarity


@dataclasses.dataclass
class TrainEncoderConfig:
    """Args: see ``--help``; every field is a command-line flag (underscores -> dashes)."""

    dataset: str = ""
    output_dir: str = "outputs/encoders/default"
    seed: int = 0
    threads: int = 1
    # encoder input
    num_frames: int = 16
    image_size: int = 64
    # backbone f^b: "conv3d" (pretrained here) or "videomae" (loaded from videomae_id, kept frozen)
    backbone: str = "conv3d"
    videomae_id: str = DEFAULT_VIDEOMAE_ID
    # diff,change measured better than rgb,diff on human validation (0.41 vs 0.32 top-1 at 8 epochs)
    inputs: str = "diff,change"
    widths: str = "16,32,64,128"
    temporal_pool: str = "meanmax"
    epochs: int = 14
    batch_size: int = 32
    lr: float = 3e-3
    max_train_clips: int = 0  # 0 = all
    # Also train on the dataset's "train_workspace" split: human clips filmed in the robot's TableTop scene
    # (no robot in them). A named variant, not the paper's setting: the robot's scene is seen in training,
    # so the in-workspace prompt tier then has no unseen scenes. Measured: docs/bridge_experiments.md (e6).
    include_workspace_train: bool = False
    # augmentations (both stages); never a horizontal flip: left/right classes exist
    grayscale_prob: float = 0.0
    zoom_out_prob: float = 0.0
    zoom_out_min: float = 0.5
    # SupCon head f^p_theta (eq. 2)
    embedding_dim: int = 128
    temperature: float = 0.1  # tau
    head_epochs: int = 60
    num_views: int = 4  # augmentations per clip whose frozen features are cached
    # DVD-style discriminator
    dvd_steps: int = 1500
    progress: bool = True


def train_all(cfg: TrainEncoderConfig, train: HumanClips, val: HumanClips) -> dict[str, Any]:
    """Train every similarity on ``train``, evaluate on ``val``, save under cfg.output_dir; returns the metrics."""
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    train.check_classes("train split")
    class_ids = sorted(train.class_names)
    if class_ids != list(range(len(class_ids))):
        remap = {c: i for i, c in enumerate(class_ids)}
        train = dataclasses.replace(train, labels=np.array([remap[c] for c in train.labels]))
        val = dataclasses.replace(val, labels=np.array([remap.get(c, -1) for c in val.labels]))
    else:
        remap = {c: c for c in class_ids}
    names = [train.class_names[c] for c in class_ids]
    out = Path(cfg.output_dir)
    timings: dict[str, float] = {}

    augment = VideoAugmentation(
        grayscale_prob=cfg.grayscale_prob, zoom_out_prob=cfg.zoom_out_prob, zoom_out_min=cfg.zoom_out_min
    )
    if cfg.backbone == "videomae":
        # an already-trained action classifier (the paper's setting): no pretraining here
        backbone = VideoMAEBackbone.from_hf_pretrained(cfg.videomae_id)
        pre = {"train_seconds": 0.0, "train_accuracy": float("nan")}
    elif cfg.backbone == "conv3d":
        backbone = Conv3dBackbone(
            Conv3dBackboneConfig(
                num_classes=len(names),
                class_names=names,
                inputs=cfg.inputs.split(","),
                widths=[int(w) for w in cfg.widths.split(",")],
                temporal_pool=cfg.temporal_pool,
            )
        )
        pre = pretrain_backbone(
            backbone,
            train,
            cfg.epochs,
            cfg.batch_size,
            cfg.lr,
            augment=augment,
            seed=cfg.seed,
            progress=cfg.progress,
        )
    else:
        raise ValueError(f"TrainEncoderConfig.backbone must be 'conv3d' or 'videomae', got {cfg.backbone!r}.")
    timings["backbone_seconds"] = pre["train_seconds"]

    t0 = time.perf_counter()
    feats = extract_view_features(
        backbone, train, cfg.num_views, augment, seed=cfg.seed + 1, progress=cfg.progress
    )
    timings["view_features_seconds"] = time.perf_counter() - t0
    for p in backbone.parameters():
        p.requires_grad_(False)  # frozen from here on (paper III-D)
    vip = ViPVideoEncoder(
        ViPEncoderConfig(
            embedding_dim=cfg.embedding_dim,
            num_frames=backbone.required_num_frames or cfg.num_frames,
            image_size=backbone.required_image_size or cfg.image_size,
            head="projection",
            backbone_type=backbone.backbone_type,
            backbone=backbone.config_dict(),
        ),
        backbone=backbone,
    )
    head = train_projection_head(
        vip.projection,
        feats,
        train.labels,
        cfg.temperature,
        cfg.head_epochs,
        seed=cfg.seed,
        progress=cfg.progress,
    )
    timings["head_seconds"] = head["train_seconds"]
    encoders = {
        "vip": vip,
        "backbone_cosine": vip.with_head("none"),
        "class_probs": vip.with_head("class_probs"),
    }
    dvd = DVDSimilarity(backbone.representation_dim)
    dvd_summary = train_dvd(dvd, feats, train.labels, cfg.dvd_steps, seed=cfg.seed, progress=cfg.progress)
    timings["dvd_seconds"] = dvd_summary["train_seconds"]

    for name, enc in encoders.items():
        enc.eval().save_pretrained(out / name)
    dvd.save_pretrained(out / "dvd")

    known = val.labels >= 0
    val = HumanClips(val.clips[torch.as_tensor(known)], val.labels[known], val.class_names)
    metrics: dict[str, Any] = {
        "dataset": cfg.dataset,
        "seed": cfg.seed,
        "num_train_clips": len(train),
        "num_validation_clips": len(val),
        "classes": names,
        "backbone_train_accuracy": pre["train_accuracy"],
        # top-1 only where the classifier's classes are the dataset's (a Hub checkpoint's are its own)
        "validation_top1": classification_accuracy(backbone, val)
        if backbone.config.class_names == names
        else None,
        "supcon_final_loss": head["final_loss"],
        "dvd_final_pair_accuracy": dvd_summary["final_pair_accuracy"],
        "retrieval": {},
    }
    train_emb = {n: _embed(e, train) for n, e in encoders.items()}
    val_emb = {n: _embed(e, val) for n, e in encoders.items()}
    for name in encoders:
        metrics["retrieval"][name] = retrieval_metrics(
            val_emb[name] @ train_emb[name].T, val.labels, train.labels
        )
    metrics["retrieval"]["dvd"] = retrieval_metrics(
        dvd.score(val_emb["backbone_cosine"], train_emb["backbone_cosine"]), val.labels, train.labels
    )
    timings["total_train_seconds"] = sum(timings.values())
    metrics["timings"] = timings
    metrics["config"] = dataclasses.asdict(cfg)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


@torch.no_grad()
def _embed(encoder: ViPVideoEncoder, data: HumanClips, batch_size: int = 64) -> np.ndarray:
    encoder.eval()
    out = [
        encoder.embed(data.batch(np.arange(s, min(s + batch_size, len(data)))))
        for s in range(0, len(data), batch_size)
    ]
    return torch.cat(out).numpy()


def parse_args(argv: list[str] | None = None) -> TrainEncoderConfig:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    for f in dataclasses.fields(TrainEncoderConfig):
        flag = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default)
        else:
            kind = {"int": int, "float": float, "str": str}[
                f.type if isinstance(f.type, str) else f.type.__name__
            ]
            parser.add_argument(flag, type=kind, default=f.default, required=f.name == "dataset")
    return TrainEncoderConfig(**vars(parser.parse_args(argv)))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    cfg = parse_args(argv)
    torch.set_num_threads(cfg.threads)
    if cfg.backbone == "videomae":  # clips are sampled and resized as the checkpoint needs
        from transformers import VideoMAEConfig

        hf = VideoMAEConfig.from_pretrained(cfg.videomae_id)
        cfg = dataclasses.replace(cfg, num_frames=hf.num_frames, image_size=hf.image_size)
    probe = ViPVideoEncoder(
        ViPEncoderConfig(
            num_frames=cfg.num_frames, image_size=cfg.image_size, backbone={"inputs": cfg.inputs.split(",")}
        )
    )
    t0 = time.perf_counter()
    train = load_human_split(cfg.dataset, "train", probe, cfg.progress)
    val = load_human_split(cfg.dataset, "validation", probe, cfg.progress)
    if cfg.include_workspace_train:
        try:
            workspace = load_human_split(cfg.dataset, "train_workspace", probe, cfg.progress)
        except (KeyError, ValueError, FileNotFoundError) as err:
            raise ValueError(
                f"--include-workspace-train: '{cfg.dataset}' has no usable train_workspace split ({err}); build it "
                "with dataset_builders.build_human_videos --workspace-train-clips-per-class N."
            ) from err
        train = merge_clips(train, workspace)
    if cfg.max_train_clips and len(train) > cfg.max_train_clips:
        keep = np.random.default_rng(cfg.seed).permutation(len(train))[: cfg.max_train_clips]
        train = HumanClips(train.clips[torch.as_tensor(keep)], train.labels[keep], train.class_names)
    load_seconds = time.perf_counter() - t0
    metrics = train_all(cfg, train, val)
    metrics["timings"]["load_seconds"] = load_seconds
    metrics["training_scenes"] = (
        "wild+workspace (named variant)" if cfg.include_workspace_train else "wild only"
    )
    # a dataset rendered without the hand (build_human_videos --agent-agnostic) makes an encoder of the named
    # agent-agnostic variant: its prompts and robot library must be rendered without the manipulator too
    metrics["agent_agnostic"] = bool(read_dataset_info(cfg.dataset).get("agent_agnostic", False))
    Path(cfg.output_dir, "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(json.dumps(metrics, indent=2))
    return metrics


if __name__ == "__main__":
    main()
