"""Cache human clips in the robot's workspace for encoder training (the named e6 variant): python -m eval.bridge.cache_workspace_train PER_TASK."""

import sys
import time

import numpy as np

from dataset_builders.human_videos.classes import CLASS_SPECS
from dataset_builders.human_videos.splits import Job
from dataset_builders.human_videos.workspace import generate_workspace_clip
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

classes = list(CLASS_SPECS)
per_task = int(sys.argv[1])
frames, labels, names, tasks = [], [], [], []
t = time.time()
for j, task in enumerate(ROBOT_TASK_CLASSES):
    name = ROBOT_TASK_CLASSES[task]
    for i in range(per_task):
        job = Job(
            key=f"wstrain-{task}-{i}",
            split="train_workspace",
            class_name=name,
            index=i,
            seed=800000 + 1000 * j + i,
            robot_task=task,
            tier="workspace",
            extra={},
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
    f"outputs/human_cache/train_workspace_n{per_task}_s800000.npz",
    frames=np.stack(frames),
    labels=np.array(labels),
    names=np.array(names),
    tasks=np.array(tasks),
)
print("saved", time.time() - t)
