"""The DVD-style similarity trained on human videos plus labelled robot demos: the paper's Table I setting.

    python -m lerobot_vip.encoders.train_dvd_robot_demos --encoders S/encoders --human-videos HUMAN \
        --robot-demos v1/expert_close_drawer:close_drawer v4/expert_close_drawer:close_drawer ... \
        --output-dir S/dvd_seen_robot_demos

NOT zero-shot, and named for it: the paper's Table I ("using robot demonstrations") trains DVD's video similarity
on task-related human classes and on labelled robot demos, either of the target tasks ("seen robot demos") or of
other tasks only ("unseen robot demos"), collected in env 1 and its rearranged version (env 4 here). This module
does exactly that on top of a ``train_encoder`` output: f^b is the encoder's frozen backbone (``backbone_cosine``,
so the policy's saved library features stay valid), each robot demo is labelled with the human class of its task
(``human_video_dataset.ROBOT_TASK_CLASSES``: a human clip and a robot demo of the same task form a "same task"
pair, as in DVD), and a fresh ``DVDSimilarity`` is trained on pairs drawn from both domains. Writes

    dvd/              the discriminator (DVDSimilarity.save_pretrained)
    backbone_cosine/  a copy of the encoder's feature encoder f^b, so the folder is a ``--policy.dvd_path``
    metrics.json      which demos (dataset, task, episodes), the setting, the pair accuracy, timings

An existing output folder is refused.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lerobot_vip.encoders.augment import VideoAugmentation
from lerobot_vip.encoders.human_clips import HumanClips, load_human_split, merge_clips, preprocess_items
from lerobot_vip.encoders.training import train_dvd
from lerobot_vip.similarity.dvd import DVDSimilarity


def parse_demo(spec: str) -> tuple[Path, str]:
    """'DATASET_ROOT:TASK' -> (root, task); the task must have a human class."""
    from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

    root, sep, task = spec.rpartition(":")
    if not sep or not root:
        raise ValueError(
            f"--robot-demos '{spec}': give DATASET_ROOT:TASK, e.g. outputs/v1/expert_close_drawer:close_drawer."
        )
    if task not in ROBOT_TASK_CLASSES:
        raise ValueError(
            f"--robot-demos '{spec}': unknown task '{task}'; known: {sorted(ROBOT_TASK_CLASSES)}."
        )
    return Path(root), task


def robot_demo_clips(
    demos: list[tuple[Path, str]], encoder, camera_key: str | None = None
) -> tuple[HumanClips, list[dict]]:
    """Every episode of every demo dataset as a clip labelled with its task's human class name."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_vip.episode_video import episode_frames
    from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES, canonical_class_name

    items, sources = [], []
    for root, task in demos:
        if not (Path(root) / "meta" / "info.json").is_file():
            raise FileNotFoundError(
                f"--robot-demos '{root}:{task}': '{root}' is not a LeRobotDataset folder (no meta/info.json); build "
                f"one with `python -m dataset_builders.build_play_dataset --behaviour expert:{task} --out {root}`."
            )
        dataset = LeRobotDataset(f"local/{root.name}", root=root)
        camera = camera_key or dataset.meta.camera_keys[0]
        name = canonical_class_name(ROBOT_TASK_CLASSES[task])
        for episode in range(dataset.meta.total_episodes):
            frames = episode_frames(dataset, episode, camera, encoder.config.num_frames)
            items.append({"frames": frames, "label": -1, "class_name": name})
        sources.append(
            {"dataset": str(root), "task": task, "class_name": name, "episodes": dataset.meta.total_episodes}
        )
    # one provisional id per class name; merge_clips maps them onto the human split's ids by name
    ids = {n: i for i, n in enumerate(sorted({it["class_name"] for it in items}))}
    for it in items:
        it["label"] = ids[it["class_name"]]
    return preprocess_items(items, encoder, "robot demo", progress=False), sources


@torch.no_grad()
def view_features(
    encoder, clips: HumanClips, num_views: int, seed: int, batch_size: int = 64
) -> torch.Tensor:
    """f^b of ``num_views`` random augmentations of every clip (N, V, R), by the feature encoder itself
    (head="none": the L2-normalised backbone features the discriminator scores at retrieval)."""
    augment, gen = VideoAugmentation(), torch.Generator().manual_seed(seed)
    encoder.eval()
    out = []
    for s in range(0, len(clips), batch_size):
        x = clips.batch(np.arange(s, min(s + batch_size, len(clips))))
        out.append(torch.stack([encoder.embed(augment(x, gen)) for _ in range(num_views)], dim=1))
    return torch.cat(out)


def train_dvd_with_robot_demos(
    encoders: Path, human_videos: str, demos: list[tuple[Path, str]], output_dir: Path, setting: str,
    steps: int = 1500, num_views: int = 4, seed: int = 0, progress: bool = True,
) -> dict[str, Any]:  # fmt: skip
    """Train the Table I discriminator on ``human_videos``' train split plus ``demos`` over the frozen f^b of
    ``encoders/backbone_cosine`` and write ``output_dir`` (see the module docstring); returns its metrics."""
    from lerobot_vip.encoders.base import load_video_encoder

    output_dir = Path(output_dir)
    if output_dir.exists():
        raise FileExistsError(
            f"Output '{output_dir}' already exists; choose another --output-dir or remove it."
        )
    if not demos:
        raise ValueError(
            "Give at least one --robot-demos DATASET_ROOT:TASK (the setting's labelled robot demos)."
        )
    start = time.perf_counter()
    torch.manual_seed(seed)
    features_encoder = load_video_encoder(Path(encoders) / "backbone_cosine")  # f^b, head="none"
    human = load_human_split(human_videos, "train", features_encoder, progress)
    robot, sources = robot_demo_clips(demos, features_encoder)
    both = merge_clips(human, robot)  # robot labels -> the human split's class ids, by class name
    feats = view_features(features_encoder, both, num_views, seed=seed + 1)  # (N, V, R)
    dvd = DVDSimilarity(feats.shape[-1])
    summary = train_dvd(dvd, feats, both.labels, steps, seed=seed, progress=progress)
    partial = output_dir.with_name(output_dir.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)  # a killed run: redone
    dvd.save_pretrained(partial / "dvd")
    shutil.copytree(Path(encoders) / "backbone_cosine", partial / "backbone_cosine")
    metrics = {
        "setting": setting,
        "zero_shot": False,  # labelled robot demos train the similarity (the paper's Table I)
        "encoders": str(encoders),
        "human_videos": str(human_videos),
        "human_train_clips": len(human),
        "robot_demos": sources,
        "robot_demo_clips": len(robot),
        "dvd_steps": steps,
        "seed": seed,
        "dvd_final_pair_accuracy": summary["final_pair_accuracy"],
        "seconds": time.perf_counter() - start,
    }
    (partial / "metrics.json").write_text(json.dumps(metrics, indent=2))
    partial.rename(output_dir)
    return metrics


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--encoders", type=Path, required=True, help="train_encoder output (backbone_cosine/)"
    )
    parser.add_argument(
        "--human-videos", required=True, help="the human-video dataset the encoder trained on"
    )
    parser.add_argument("--robot-demos", nargs="+", required=True, metavar="DATASET_ROOT:TASK")
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument(
        "--setting", default="robot_demos", help="a name for the report, e.g. seen_robot_demos"
    )
    parser.add_argument("--steps", type=int, default=1500, help="DVD pair-training steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        demos = [parse_demo(s) for s in args.robot_demos]
    except ValueError as err:
        parser.error(str(err))
    metrics = train_dvd_with_robot_demos(
        args.encoders, args.human_videos, demos, args.output_dir, args.setting, args.steps, seed=args.seed,
        progress=not args.no_progress,
    )  # fmt: skip
    print(json.dumps(metrics, indent=2))
    return metrics


if __name__ == "__main__":
    main()
