"""Append a per-episode constant feature (here e^r_i, ``observation.video_embedding``) to a LeRobotDataset
without re-encoding its frames.

LeRobot's ``dataset_tools.add_features`` rebuilds every data file through ``datasets.Dataset.from_dict``
and ``embed_images``: each image frame is decoded to a Python object and encoded again (1.2 ms a frame on
this machine, most of the sharded embedder's merge; docs/scale_and_speed.md). A column that is one vector
per episode needs none of that: this module reads each data parquet file as an Arrow table, appends the
column (row r gets ``per_episode[episode_index[r]]``), casts to the schema LeRobot itself would write (the
HF ``features`` metadata included) and writes it back with LeRobot's parquet options. Every other file of
the dataset (videos, ``meta/episodes``, tasks, stats) is copied byte for byte, and ``meta/info.json`` gains
the feature. The result is what ``add_features`` gives (tested frame by frame), in a fraction of the time.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm


def _data_files(root: Path) -> list[Path]:
    files = sorted((root / "data").glob("*/*.parquet"))
    if not files:
        raise ValueError(f"No data parquet files under '{root / 'data'}': is '{root}' a LeRobotDataset (v3)?")
    return files


def append_episode_feature(
    dataset,
    name: str,
    per_episode: np.ndarray,
    output_dir: str | Path,
    info: dict | None = None,
    replace: bool = False,
) -> Path:
    """Write a copy of ``dataset`` (a LeRobotDataset) into the new folder ``output_dir`` with feature ``name``
    on every frame: frame r of episode i carries ``per_episode[i]`` ((E, D) float32). ``info`` is the feature's
    entry in ``meta/info.json`` (default: float32, shape [D]). Returns ``output_dir``.

    ``replace``: the dataset may already have ``name`` (e.g. embeddings of another encoder); the copy carries the
    new values in its place (D may differ) and, where ``meta/stats.json`` had statistics of the old values, the
    new values' (``episode_feature_stats``). The source dataset is never touched."""
    from lerobot.datasets.feature_utils import get_hf_features_from_features

    root, output_dir = Path(dataset.root), Path(output_dir)
    if output_dir.exists():
        raise FileExistsError(f"Output '{output_dir}' already exists; choose another folder or remove it.")
    if name in dataset.meta.features and not replace:
        raise ValueError(
            f"Dataset '{dataset.repo_id}' already has the feature '{name}'; pass replace=True "
            "(embed_dataset --replace-embedding) to write a copy with the new values in its place."
        )
    per_episode = np.ascontiguousarray(per_episode, dtype=np.float32)
    if per_episode.ndim != 2 or len(per_episode) != dataset.meta.total_episodes:
        raise ValueError(
            f"'{name}' needs one (D,) row per episode: got shape {per_episode.shape} for "
            f"{dataset.meta.total_episodes} episodes."
        )
    dim = per_episode.shape[1]
    info = info or {"dtype": "float32", "shape": [dim], "names": None}
    features = {**dataset.meta.features, name: info}
    schema = get_hf_features_from_features(features).arrow_schema  # what LeRobot's own writer produces

    data_files = _data_files(root)
    data_set = set(data_files)
    for src in sorted(p for p in root.rglob("*") if p.is_file() and p not in data_set):
        dst = output_dir / src.relative_to(root)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)  # a copy, not a link: LeRobot rewrites some of these files in place

    for src in tqdm(data_files, desc=f"appending {name}", unit="file"):
        table = pq.read_table(src)
        if name in table.column_names:  # replace=True: the old values are dropped, the new appended
            table = table.drop_columns([name])
        episode_index = table.column("episode_index").to_numpy()  # (rows,)
        values = per_episode[episode_index]  # (rows, D): constant within each episode
        column = pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1), pa.float32()), dim)
        table = table.append_column(name, column).select(schema.names).cast(schema)
        dst = output_dir / src.relative_to(root)
        dst.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, dst, compression="snappy", use_dictionary=True)

    info_path = output_dir / "meta" / "info.json"
    meta_info = json.loads(info_path.read_text())
    meta_info["features"][name] = info
    info_path.write_text(json.dumps(meta_info, indent=4))
    stats_path = output_dir / "meta" / "stats.json"
    if replace and stats_path.exists():
        stats = json.loads(stats_path.read_text())
        if name in stats:  # the old values' statistics would describe another feature: recomputed
            stats[name] = episode_feature_stats(per_episode, dataset.meta.episodes["length"])
            stats_path.write_text(json.dumps(stats, indent=4))
    return output_dir


def episode_feature_stats(per_episode: np.ndarray, lengths) -> dict[str, list]:
    """``meta/stats.json``'s entry for a feature that is constant within each episode (per_episode (E, D), lengths
    (E,) frames): LeRobot's own aggregation (``aggregate_feature_stats``) of per-episode statistics, each episode's
    min = max = mean = quantiles = its row, std 0, count its length, so the result is what LeRobot's writer
    computes for such a column."""
    from lerobot.datasets.compute_stats import aggregate_feature_stats

    per_episode_stats = []
    for row, length in zip(per_episode.astype(np.float64), lengths, strict=True):
        episode = {key: row for key in ("min", "max", "mean", "q01", "q10", "q50", "q90", "q99")}
        episode.update(std=np.zeros_like(row), count=np.array([int(length)]))
        per_episode_stats.append(episode)
    return {
        key: np.asarray(value).tolist() for key, value in aggregate_feature_stats(per_episode_stats).items()
    }
