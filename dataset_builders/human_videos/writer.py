"""Storage of a generated dataset: per-clip staging (resumable) and the final Hugging Face layout.

While building, every accepted clip is written atomically to ``<out>/.staging/<split>/<name>.npz``
(frames plus its metadata), so a killed build loses at most the clips in progress. Finalising turns the
staged clips into the Hub's parquet layout, which ``datasets.load_dataset`` reads from the folder or
from a Hub repo::

    <out>/README.md                      dataset card; its YAML header maps split names to files
    <out>/data/<split>-00000-of-0000N.parquet
    <out>/human_videos.json              build config, classes, counts, outcome-check statistics
    <out>/build_config.json              the build's configuration (what --resume must match)

Each row: ``frames`` (the raw uint8 bytes of a (T, H, W, 3) C-order array; parquet's zstd compresses
these renders ~13x, to ~33 kB a clip at 16 x 96 x 96, losslessly), ``shape`` (T, H, W, 3), ``label`` (index into ``classes``), ``class_name``, ``ssv2_id``,
``split``, ``video_id``, ``robot_task``, ``tier``, ``seed``, ``attempt`` and JSON strings ``style``,
``params`` (every generation parameter) and ``outcome`` (the check's measurements).
"""

from __future__ import annotations

import json
import os
import shutil
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from dataset_builders.human_videos.generate import Clip
from dataset_builders.human_videos.splits import BuildConfig, Job

STAGING = ".staging"
INFO_FILE = "human_videos.json"
CONFIG_FILE = "build_config.json"
ROWS_PER_SHARD = 1000
FORMAT_VERSION = 1


def staged_path(out: Path, job: Job) -> Path:
    return Path(out) / STAGING / f"{job.key}.npz"


def is_staged(out: Path, job: Job) -> bool:
    return staged_path(out, job).exists()


def stage_clip(out: Path, job: Job, clip: Clip) -> Path:
    """Write one clip atomically (a temporary file renamed into place)."""
    path = staged_path(out, job)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "video_id": job.key,
        "class_name": clip.class_name,
        "ssv2_id": clip.ssv2_id,
        "split": job.split,
        "robot_task": job.robot_task or "",
        "tier": job.tier,
        "seed": clip.seed,
        "attempt": clip.attempt,
        "style": clip.style,
        "params": clip.params,
        "outcome": clip.outcome,
        "rejections": clip.rejections,
    }
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        np.savez(f, frames=clip.frames, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    os.replace(tmp, path)
    return path


def load_staged(path: Path) -> tuple[np.ndarray, dict]:
    with np.load(path) as z:
        return z["frames"], json.loads(z["meta"].tobytes().decode())


def clean_partial(out: Path) -> int:
    """Remove temporary files of clips that were in progress when a build was killed."""
    n = 0
    for p in (Path(out) / STAGING).rglob("*.tmp*"):
        p.unlink()
        n += 1
    return n


def features():
    from datasets import Features, List, Value

    return Features(
        {
            "frames": Value("binary"),
            "shape": List(Value("int64")),
            "label": Value("int64"),
            "class_name": Value("string"),
            "ssv2_id": Value("int64"),
            "split": Value("string"),
            "video_id": Value("string"),
            "robot_task": Value("string"),
            "tier": Value("string"),
            "seed": Value("int64"),
            "attempt": Value("int64"),
            "style": Value("string"),
            "params": Value("string"),
            "outcome": Value("string"),
        }
    )


def finalize(out: Path, config: BuildConfig, jobs: list[Job], keep_staging: bool = False) -> dict:
    """Write the parquet shards, the dataset card and the info file from the staged clips -> info.

    Shards are written into ``data.tmp`` and renamed to ``data`` at the end, so an interrupted finalise
    leaves no half-written dataset (rerun with ``--resume``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    tmp_dir, data_dir = out / "data.tmp", out / "data"
    shutil.rmtree(tmp_dir, ignore_errors=True)
    tmp_dir.mkdir(parents=True)
    classes = tuple(config.classes)
    schema = features().arrow_schema
    by_split: dict[str, list[Job]] = defaultdict(list)
    for j in jobs:
        by_split[j.split].append(j)
    counts, missing, attempts, rejections = {}, {}, Counter(), defaultdict(Counter)
    accepted = Counter()
    for split, sjobs in by_split.items():
        present = [j for j in sjobs if is_staged(out, j)]
        missing[split] = len(sjobs) - len(present)
        counts[split] = len(present)
        n_shards = -(-len(present) // ROWS_PER_SHARD)
        for s in range(n_shards):
            chunk = present[s * ROWS_PER_SHARD : (s + 1) * ROWS_PER_SHARD]
            with pq.ParquetWriter(
                tmp_dir / f"{split}-{s:05d}-of-{n_shards:05d}.parquet", schema, compression="zstd"
            ) as w:
                for b in range(0, len(chunk), 64):
                    rows = [_row(out, j, classes) for j in chunk[b : b + 64]]
                    for meta in rows:
                        accepted[meta["class_name"]] += 1
                        attempts[meta["class_name"]] += meta["attempt"] + 1
                        rejections[meta["class_name"]].update(meta.pop("rejections"))
                    w.write_table(pa.Table.from_pylist(rows, schema=schema))
    shutil.rmtree(data_dir, ignore_errors=True)
    os.replace(tmp_dir, data_dir)
    info = {
        "format_version": FORMAT_VERSION,
        "classes": list(classes),
        "ssv2_ids": {c: int(_ssv2(c)) for c in classes},
        "splits": counts,
        "missing": {k: v for k, v in missing.items() if v},
        # the train split holds wild scenes only; TableTop-scene training clips, if asked for, are a split apart
        "workspace_in_training": False,
        "train_workspace_split": config.workspace_train_clips_per_class > 0,
        # the hand and forearm are left out of every frame (a named variant of the bridge)
        "agent_agnostic": config.agent_agnostic,
        # the wild training clips' person acts turned from the camera (a named variant of the bridge)
        "actor_offset": config.actor_offset,
        "config": config.to_dict(),
        "outcome_checks": {
            c: {
                "accepted": accepted[c],
                "attempts": attempts[c],
                "rejection_rate": round(1 - accepted[c] / attempts[c], 4) if attempts[c] else None,
                "rejections": dict(rejections[c]),
            }
            for c in classes
            if attempts[c]
        },
    }
    (out / "README.md").write_text(dataset_card(info, [s for s in by_split if counts.get(s)]))
    (out / INFO_FILE).write_text(json.dumps(info, indent=2))
    if not keep_staging:
        shutil.rmtree(out / STAGING, ignore_errors=True)
    return info


def _ssv2(name: str) -> int:
    from lerobot_vip.human_video_dataset import SSV2_CLASS_IDS

    return SSV2_CLASS_IDS[name]


def _row(out: Path, job: Job, classes: tuple[str, ...]) -> dict:
    frames, meta = load_staged(staged_path(out, job))
    return {
        "frames": np.ascontiguousarray(frames, dtype=np.uint8).tobytes(),
        "shape": list(frames.shape),
        "label": classes.index(meta["class_name"]),
        "class_name": meta["class_name"],
        "ssv2_id": meta["ssv2_id"],
        "split": meta["split"],
        "video_id": meta["video_id"],
        "robot_task": meta["robot_task"],
        "tier": meta["tier"],
        "seed": meta["seed"],
        "attempt": meta["attempt"],
        "style": json.dumps(meta["style"]),
        "params": json.dumps(meta["params"]),
        "outcome": json.dumps(meta["outcome"]),
        "rejections": meta["rejections"],  # statistics only; popped before writing
    }


_AGENT_AGNOSTIC_NOTE = """
**Agent-agnostic variant**: every clip is rendered without the hand and forearm (the same simulations and
outcome checks; only the objects are drawn, moving as the hand moved them), for encoders of the bridge's named
agent-agnostic variant, whose robot library is rendered without the robot (lerobot_vip/agent_agnostic.py).
"""


def dataset_card(info: dict, splits: list[str]) -> str:
    """README.md with the YAML header that maps split names to parquet files."""
    yaml = "\n".join(f"  - split: {s}\n    path: data/{s}-*.parquet" for s in splits)
    rows = "\n".join(f"| {s} | {info['splits'][s]} |" for s in splits)
    classes = "\n".join(f"- {info['ssv2_ids'][c]}: {c}" for c in info["classes"])
    cfg = info["config"]
    return f"""---
configs:
- config_name: default
  data_files:
{yaml}
tags:
- something-something
- robotics
- synthetic
---
# Generated human manipulation videos (a Something-Something-v2 stand-in)

Procedural clips of a human forearm and hand (MuJoCo primitives) acting on everyday objects through
physics, labelled with Something-Something-v2 class names. A clip is kept only if the simulated outcome
matches its label. Made by `python -m dataset_builders.build_human_videos` (lerobot-vip); read with
`lerobot_vip.human_video_dataset.load_human_videos`.

Clips: {cfg["num_frames"]} frames of {cfg["size"]}x{cfg["size"]} RGB; column `frames` holds the raw uint8
bytes of the (T, H, W, 3) array (`numpy.frombuffer(row["frames"], numpy.uint8).reshape(row["shape"])`).

| split | clips |
|---|---|
{rows}

- `train` / `validation`: encoder training, in-the-wild styles (they never share a style);
- `prompts_wild`: prompts per robot task in held-out styles (textures, colours, hands, viewpoints, object
  variants never used in training);
- `prompts_workspace`: the same hand in the TableTop scene itself (no robot): only the embodiment differs.
{_AGENT_AGNOSTIC_NOTE if info.get("agent_agnostic") else ""}
Classes (SSv2 id: template):
{classes}
"""
