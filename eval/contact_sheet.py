"""Contact sheet of the generated human videos beside the robot scene (issue 4, "Done when").

    python -m eval.contact_sheet [--out docs/images/human_contact_sheet.png] [--dataset DIR --split train]
    python -m eval.contact_sheet --workspace --out docs/images/human_workspace_contact_sheet.png
    python -m eval.contact_sheet --family-distractors --out docs/images/human_family_distractors_contact_sheet.png

One row per class: the first, middle and last frame of a clip (generated on the fly from seed ``--seed``,
or the first clip of that class in a built dataset), next to a frame of the TableTop robot scene when
``lerobot_vip.envs.tabletop`` is present, so a reader sees the human-to-robot gap at a glance.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from dataset_builders.human_videos.classes import CLASS_NAMES, CLASS_SPECS

LABEL_WIDTH = 360
GAP = 4


def class_clips(
    dataset: str | None, split: str, seed: int, size: int, num_frames: int, family_distractors: bool = False
) -> dict[str, np.ndarray]:
    """class name -> frames (T, H, W, 3) of one clip per class (``family_distractors``: generated with still
    objects of the other task families, ``ClipRequest.family_distractors``)."""
    if dataset is not None:
        from lerobot_vip.human_video_dataset import load_human_videos

        ds = load_human_videos(dataset, split=split)
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(ds.hf["class_name"]):
            if name not in out:
                out[name] = ds[i]["frames"]
        return out
    from dataset_builders.human_videos.generate import ClipRequest, generate_clip

    return {
        n: generate_clip(
            ClipRequest(
                n,
                1000 * seed + CLASS_SPECS[n].ssv2_id,
                "train",
                num_frames,
                size,
                family_distractors=family_distractors,
            )
        ).frames
        for n in CLASS_NAMES
    }


def robot_frame(size: int) -> np.ndarray | None:
    """A (size, size, 3) first observation of the TableTop env (variant 1, seed 0, the arm at its start
    pose), as the policy sees it, or None without the env."""
    try:
        from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
    except ImportError:
        return None
    env = TableTopEnv(variant=1, image_size=(size, size))
    try:
        return env.reset(seed=0)[0]["pixels"]
    finally:
        env.close()


def workspace_clips(seed0: int, size: int, num_frames: int) -> dict[str, np.ndarray]:
    """row label -> frames of one in-workspace prompt clip per paper task and TableTop variant, filmed by that
    variant's camera (seeds ``seed0 + 1000 * task + variant``, the held-out hands of the prompt tier)."""
    from dataset_builders.human_videos.splits import Job
    from dataset_builders.human_videos.workspace import generate_workspace_clip
    from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

    rows = {}
    for variant in (1, 2, 3, 4):
        for j, task in enumerate(("close_drawer", "push_cup_forward", "turn_faucet_right")):
            job = Job(
                key=f"sheet-{task}-{variant}",
                split="prompts_workspace",
                class_name=ROBOT_TASK_CLASSES[task],
                index=variant,
                seed=seed0 + 1000 * j + variant,
                robot_task=task,
                tier="workspace",
                extra={"tabletop_variant": variant},
            )
            rows[f"env{variant} {task} ({CLASS_SPECS[ROBOT_TASK_CLASSES[task]].ssv2_id})"] = (
                generate_workspace_clip(job, num_frames, size).frames
            )
    return rows


def class_rows(clips: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """class name -> frames  =>  "ssv2 id: class name" -> frames, in the class list's order."""
    return {f"{CLASS_SPECS[n].ssv2_id}: {n}": clips[n] for n in CLASS_NAMES if n in clips}


def contact_sheet(rows: dict[str, np.ndarray], robot: np.ndarray | None) -> Image.Image:
    """One row per label: its clip's first, middle and last frame; the robot's first frame beside them."""
    clips, names = rows, list(rows)
    h, w = next(iter(clips.values())).shape[1:3]
    robot_w = 2 * w + GAP if robot is not None else 0
    width = LABEL_WIDTH + 3 * (w + GAP) + (robot_w + 3 * GAP if robot is not None else 0)
    height = 20 + len(names) * (h + GAP)
    sheet = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for j, title in enumerate(("first", "middle", "last")):
        draw.text((LABEL_WIDTH + j * (w + GAP) + 4, 4), title, fill=(0, 0, 0))
    for i, name in enumerate(names):
        frames = clips[name]
        y = 20 + i * (h + GAP)
        draw.text((4, y + h // 2 - 6), name[:58], fill=(0, 0, 0))
        for j, t in enumerate((0, len(frames) // 2, len(frames) - 1)):
            sheet.paste(Image.fromarray(frames[t]), (LABEL_WIDTH + j * (w + GAP), y))
    if robot is not None:
        x = LABEL_WIDTH + 3 * (w + GAP) + 3 * GAP
        draw.text((x, 4), "robot scene (TableTop, variant 1)", fill=(0, 0, 0))
        sheet.paste(Image.fromarray(robot).resize((robot_w, robot_w), Image.NEAREST), (x, 20))
    return sheet


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/images/human_contact_sheet.png"))
    p.add_argument("--dataset", default=None, help="a built dataset folder or Hub id (default: generate)")
    p.add_argument("--split", default="train")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size", type=int, default=96)
    p.add_argument("--num-frames", type=int, default=16)
    p.add_argument(
        "--workspace",
        action="store_true",
        help="the in-workspace tier instead: one generated clip per paper task and TableTop variant, by its camera",
    )
    p.add_argument(
        "--family-distractors",
        action="store_true",
        help="generated clips with still objects of the other task families (eval.bridge.family_distractors)",
    )
    args = p.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.workspace:
        clips = workspace_clips(700_000 + args.seed, args.size, args.num_frames)
    else:
        clips = class_rows(
            class_clips(
                args.dataset, args.split, args.seed, args.size, args.num_frames, args.family_distractors
            )
        )
    sheet = contact_sheet(clips, robot_frame(args.size))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out)
    print(f"wrote {args.out} ({sheet.size[0]}x{sheet.size[1]}, {len(clips)} classes)")


if __name__ == "__main__":
    main()
