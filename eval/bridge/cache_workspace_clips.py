"""Cache in-workspace human clips (the hand doing robot tasks in the TableTop scene) as .npz.

    python -m eval.bridge.cache_workspace_clips prompts_workspace 10 700000 --paper-tasks --variant 1
    python -m eval.bridge.cache_workspace_clips train_workspace 40 800000      # e6's training clips
    ... --agent-agnostic   # without the hand and forearm (the agent-agnostic variant), file suffix _aa

Writes outputs/human_cache/<split>[_v<variant>]_n<per_task>_s<seed0>_scene<SCENE_VERSION>.npz (frames, labels,
names, tasks; the scene version tells the cameras apart, ``scene.SCENE_VERSION``); task j,
clip i uses seed ``seed0 + 1000 j + i``. Label ids index the generator's class list.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dataset_builders.human_videos.classes import CLASS_SPECS
from dataset_builders.human_videos.splits import Job
from dataset_builders.human_videos.workspace import generate_workspace_clip
from lerobot_vip.envs.tabletop import scene as tt
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

PAPER_TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("split", choices=["prompts_workspace", "train_workspace"])
    parser.add_argument("per_task", type=int)
    parser.add_argument("seed0", type=int)
    parser.add_argument(
        "--paper-tasks", action="store_true", help="only the paper's three tasks (default: all six)"
    )
    parser.add_argument("--variant", type=int, default=None, help="TableTop variant (default: cycle 1-4)")
    parser.add_argument(
        "--agent-agnostic", action="store_true", help="render without the hand and forearm (file suffix _aa)"
    )
    args = parser.parse_args()
    classes = list(CLASS_SPECS)
    frames, labels, names, tasks = [], [], [], []
    start = time.time()
    for j, task in enumerate(PAPER_TASKS if args.paper_tasks else ROBOT_TASK_CLASSES):
        name = ROBOT_TASK_CLASSES[task]
        for i in range(args.per_task):
            job = Job(
                key=f"{args.split}-{task}-{i}",
                split=args.split,
                class_name=name,
                index=i,
                seed=args.seed0 + 1000 * j + i,
                robot_task=task,
                tier="workspace",
                extra={} if args.variant is None else {"tabletop_variant": args.variant},
            )
            try:
                clip = generate_workspace_clip(job, 16, 96, agent_agnostic=args.agent_agnostic)
            except RuntimeError as err:  # no accepted attempt for this seed: counted, not fatal
                print("no clip", task, i, repr(err)[:200], flush=True)
                continue
            frames.append(clip.frames)
            labels.append(classes.index(name))
            names.append(name)
            tasks.append(task)
        print(task, len(frames), f"{time.time() - start:.0f} s", flush=True)
    variant = "" if args.variant is None else f"_v{args.variant}"
    out = f"outputs/human_cache/{args.split}{variant}_n{args.per_task}_s{args.seed0}_scene{tt.SCENE_VERSION}"
    out += "_aa.npz" if args.agent_agnostic else ".npz"
    np.savez(
        out, frames=np.stack(frames), labels=np.array(labels), names=np.array(names), tasks=np.array(tasks)
    )
    print(f"saved {len(frames)} clips to {out} in {time.time() - start:.0f} s")


if __name__ == "__main__":
    main()
