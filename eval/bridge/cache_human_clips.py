"""Cache generated human clips of one split as .npz:

python -m eval.bridge.cache_human_clips SPLIT PER_CLASS SEED0 [--agent-agnostic]   # without the hand
    [--robot-scale]         # half the clips framed at the robot camera's scale (suffix _rs)
    [--family-distractors]  # still objects of the other task families on the table (suffix _fd)
"""

import sys
import time

import numpy as np

from dataset_builders.human_videos.classes import CLASS_SPECS
from dataset_builders.human_videos.generate import ClipRequest, generate_clip
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

split, per_class, seed0 = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
agent_agnostic = "--agent-agnostic" in sys.argv[4:]
framing = "robot_scale" if "--robot-scale" in sys.argv[4:] else "close"
family_distractors = "--family-distractors" in sys.argv[4:]
suffix = (
    ("_rs" if framing == "robot_scale" else "")
    + ("_fd" if family_distractors else "")
    + ("_aa" if agent_agnostic else "")
)
out = f"outputs/human_cache/{split}_n{per_class}_s{seed0}{suffix}.npz"
frames, labels, names, tasks = [], [], [], []
t = time.time()
classes = list(CLASS_SPECS)
if split.startswith("prompts"):
    jobs = [
        (ROBOT_TASK_CLASSES[task], task) for task in ("close_drawer", "push_cup_forward", "turn_faucet_right")
    ]
else:
    jobs = [(c, None) for c in classes]
for j, (name, task) in enumerate(jobs):
    for i in range(per_class):
        try:
            c = generate_clip(
                ClipRequest(
                    name,
                    seed=seed0 + 1000 * j + i,
                    split=split,
                    robot_task=task,
                    agent_agnostic=agent_agnostic,
                    framing=framing,
                    family_distractors=family_distractors,
                )
            )
        except Exception as e:  # noqa
            print("fail", name, i, e, flush=True)
            continue
        frames.append(c.frames)
        labels.append(classes.index(name))
        names.append(name)
        tasks.append(task or "")
    print(split, name, len(frames), round(time.time() - t), flush=True)
np.savez(out, frames=np.stack(frames), labels=np.array(labels), names=np.array(names), tasks=np.array(tasks))
print("saved", out, time.time() - t)
