"""Cache 10 in-workspace human prompts per paper task (variant 1, seeds 700000+): python -m eval.bridge.cache_workspace_prompts."""

import time

import numpy as np

from dataset_builders.human_videos.classes import CLASS_SPECS
from dataset_builders.human_videos.splits import Job
from dataset_builders.human_videos.workspace import generate_workspace_clip
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

classes = list(CLASS_SPECS)
frames, labels, names, tasks = [], [], [], []
t = time.time()
for j, task in enumerate(("close_drawer", "push_cup_forward", "turn_faucet_right")):
    name = ROBOT_TASK_CLASSES[task]
    for i in range(10):
        job = Job(
            key=f"ws-{task}-{i}",
            split="prompts_workspace",
            class_name=name,
            index=i,
            seed=700000 + 1000 * j + i,
            robot_task=task,
            tier="workspace",
            extra={"tabletop_variant": 1},
        )
        try:
            c = generate_workspace_clip(job, 16, 96)
        except Exception as e:
            print("fail", task, i, repr(e)[:200], flush=True)
            continue
        frames.append(c.frames)
        labels.append(classes.index(name))
        names.append(name)
        tasks.append(task)
    print(task, len(frames), round(time.time() - t), flush=True)
np.savez(
    "outputs/human_cache/prompts_workspace_n10_s700000.npz",
    frames=np.stack(frames),
    labels=np.array(labels),
    names=np.array(names),
    tasks=np.array(tasks),
)
