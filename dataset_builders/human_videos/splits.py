"""Which clips a dataset holds: the deterministic job list of a build (issue 4, item 3).

- ``train`` / ``validation``: every class, wild styles from the training pools (``styles.py``).
- ``prompts_wild``: for every robot task (whose class the build includes), clips of its class in held-out styles, the object family
  fixed to the task's (drawers, cups, taps).
- ``prompts_workspace``: for every robot task, the hand doing it in the TableTop scene (no robot).

Each job has a stable key (``<split>/<ssv2 id>_<task>_<index>``) and a seed derived from the build seed,
the split, the class and the index, so a resumed or partial build reproduces exactly the same clips.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from dataset_builders.human_videos.classes import CLASS_NAMES, CLASS_SPECS
from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES, SPLITS


@dataclass(frozen=True)
class BuildConfig:
    """Size and content of a generated dataset (stored in it as ``build_config.json``)."""

    clips_per_class: int = 100  # train
    val_clips_per_class: int = 10
    prompts_per_task: int = 5  # in each prompt tier
    num_frames: int = 16
    size: int = 96
    seed: int = 0
    classes: tuple[str, ...] = CLASS_NAMES
    workspace_prompts: bool = True
    workspace_train_clips_per_class: int = 0  # > 0 adds a "train_workspace" split (off by default)
    # TableTop variant (1-4) whose scene and camera film every prompts_workspace clip; None: cycle 1-4
    workspace_variant: int | None = None
    # render every clip without the hand and forearm (the agent-agnostic variant, lerobot_vip/agent_agnostic.py):
    # the same simulations and outcome checks, other pixels; for encoders of that named variant only
    agent_agnostic: bool = False
    # the share of the wild train and validation clips whose person is turned up to 65 degrees from the camera
    # (ClipRequest.actor_offset, a named variant of the bridge; True = 1.0, every clip); prompts stay as recorded:
    # camera-aligned, SSv2's classes
    actor_offset: float = 0.0

    def __post_init__(self) -> None:
        unknown = [c for c in self.classes if c not in CLASS_SPECS]
        if unknown:
            raise ValueError(f"classes: unknown {unknown}; known: {list(CLASS_NAMES)}")
        if self.prompts_per_task < 0 or self.clips_per_class < 0 or self.val_clips_per_class < 0:
            raise ValueError("clip counts must be >= 0")
        if self.workspace_variant is not None and self.workspace_variant not in (1, 2, 3, 4):
            raise ValueError(
                f"workspace_variant={self.workspace_variant!r}: use a TableTop variant 1-4 or None"
            )
        if not 0.0 <= float(self.actor_offset) <= 1.0:
            raise ValueError(f"actor_offset={self.actor_offset!r}: a share of the training clips, 0..1")
        if self.num_frames < 2 or not 16 <= self.size <= 256:
            raise ValueError(f"num_frames={self.num_frames} (>= 2) / size={self.size} (16..256)")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["classes"] = list(self.classes)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> BuildConfig:
        return cls(**{**d, "classes": tuple(d["classes"])})


@dataclass(frozen=True)
class Job:
    key: str
    split: str
    class_name: str
    index: int
    seed: int
    robot_task: str | None = None
    tier: str = "wild"  # "wild" or "workspace"
    extra: dict = field(default_factory=dict)


def job_seed(build_seed: int, split: str, ssv2_id: int, task: str | None, index: int) -> int:
    task_idx = 0 if task is None else 1 + sorted(ROBOT_TASK_CLASSES).index(task)
    split_idx = SPLITS.index(split) if split in SPLITS else len(SPLITS)
    ss = np.random.SeedSequence([build_seed, split_idx, ssv2_id, task_idx, index])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def plan_jobs(config: BuildConfig) -> list[Job]:
    """Every clip of a build, in the order the dataset stores them."""
    jobs: list[Job] = []

    def add(split: str, name: str, n: int, task: str | None = None, tier: str = "wild", extra=None) -> None:
        sid = CLASS_SPECS[name].ssv2_id
        for i in range(n):
            key = f"{split}/{sid:03d}_{task or 'any'}_{i:06d}"
            seed = job_seed(config.seed, split, sid, task, i)
            jobs.append(Job(key, split, name, i, seed, task, tier, dict(extra or {})))

    for name in config.classes:
        add("train", name, config.clips_per_class)
    for name in config.classes:
        add("validation", name, config.val_clips_per_class)
    tasks = [(t, c) for t, c in ROBOT_TASK_CLASSES.items() if c in config.classes]
    for task, name in tasks:
        add("prompts_wild", name, config.prompts_per_task, task)
    if config.workspace_prompts:
        for task, name in tasks:
            variant = config.workspace_variant
            extra = None if variant is None else {"tabletop_variant": variant}
            add("prompts_workspace", name, config.prompts_per_task, task, tier="workspace", extra=extra)
    if config.workspace_train_clips_per_class:
        for task, name in tasks:
            add("train_workspace", name, config.workspace_train_clips_per_class, task, tier="workspace")
    return jobs
