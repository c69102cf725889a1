"""Cache a TableTop random-play library for the bridge experiments:

python -m eval.bridge.cache_play_library VARIANT N SEED [--agent-agnostic]   # the robot left out of the frames
"""

# ruff: noqa: E402, E741, B905  (a research script: torch threads are set before the heavy imports)

import sys
import time

import torch

torch.set_num_threads(1)
from eval.translation_precision import build_play_library

t = time.time()
lib = build_play_library(
    int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), agent_agnostic="--agent-agnostic" in sys.argv[4:]
)
print(
    "seconds",
    time.time() - t,
    {k: round(float(v.mean()), 3) for k, v in lib.successes.items()},
    {k: int(v.sum()) for k, v in lib.successes.items()},
)
