"""A LeRobotDataset written from whole episodes held in memory: the play builder's fast writer.

LeRobot's recording writer (``LeRobotDataset.add_frame`` / ``save_episode``) is made for a robot that delivers one
frame at a time: each camera frame goes to a PNG file (zlib level 6), ``save_episode`` reads the files back into
the parquet table row by row (``embed_images``, a ``datasets.map``) and decodes them once more for the episode's
image statistics, which it estimates with a 5000-bin histogram over every pixel. For the play builder, whose
episodes are finished arrays before they are written, that is ~0.4 s of one core per 60-frame episode, more than
simulating it (``python -m eval.bench_play_builder``).

``DirectEpisodeWriter`` writes the same dataset without the round trip: the frames are PNG-encoded in memory
(lossless, so the pixels are the ones LeRobot stores; zlib level 1, the level LeRobot uses for its video
frames), the parquet table is built once per episode with LeRobot's own schema
(``get_hf_features_from_features``), data files roll over at LeRobot's size limit, and the episode goes through
LeRobot's own metadata path (``LeRobotDatasetMetadata.save_episode``: meta/episodes, info.json, stats.json).
Only the image statistics are computed differently, and to the same numbers: a uint8 channel has 256 possible
values, so LeRobot's histogram over 553k pixels equals the histogram of 256 values weighted by their counts
(``uint8_image_stats``; tested against ``compute_episode_stats`` on the same frames).

The result is read by ``LeRobotDataset`` like any other and equals the recording writer's dataset frame for
frame (tests/test_direct_episode_writer.py)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from lerobot.datasets.compute_stats import (
    DEFAULT_QUANTILES,
    RunningQuantileStats,
    get_feature_stats,
    sample_indices,
)
from lerobot.datasets.feature_utils import get_hf_features_from_features
from lerobot.datasets.io_utils import get_file_size_in_mb
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.utils import update_chunk_file_indices
from lerobot.utils.constants import DEFAULT_FEATURES

PNG_LEVEL = 1  # zlib level of the in-memory PNGs (lossless at every level; 1 is the fastest)
# LeRobot's frame naming under images/<key>/episode-XXXXXX/, kept as the stored "path" of each embedded image
FRAME_NAME = "frame-{:06d}.png"


def png_bytes(frame: np.ndarray) -> bytes:
    """One (H, W, 3) uint8 RGB frame as PNG bytes (OpenCV writes BGR, hence the channel flip)."""
    ok, buffer = cv2.imencode(
        ".png", np.ascontiguousarray(frame[..., ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL]
    )
    if not ok:
        raise RuntimeError(f"OpenCV could not PNG-encode a frame of shape {frame.shape}")
    return buffer.tobytes()


def uint8_image_stats(frames: np.ndarray, quantile_list: list[float] | None = None) -> dict[str, np.ndarray]:
    """An image feature's episode statistics as ``compute_episode_stats`` gives them, from ``frames`` (T, H, W, C)
    uint8 in memory instead of PNG files: per channel min, max, mean, std, count and the quantiles of LeRobot's
    5000-bin histogram estimate, scaled to [0, 1], each of shape (C, 1, 1); count is (1,) (the frames sampled).

    LeRobot samples ``sample_indices(T)`` frames (all of them for T <= 100), feeds their pixels as float32 to a
    ``RunningQuantileStats`` and bins them with ``np.histogram``. Here each channel's 256 possible values are
    binned with the same edges, weighted by how often they occur, so the histograms (and so the quantiles) are
    LeRobot's exactly, and the moments are computed as LeRobot computes them."""
    quantile_list = DEFAULT_QUANTILES if quantile_list is None else quantile_list
    if frames.dtype != np.uint8 or frames.ndim != 4:
        raise ValueError(
            f"uint8_image_stats needs (T, H, W, C) uint8 frames, got {frames.dtype} {frames.shape}"
        )
    sampled = frames[sample_indices(len(frames))]
    channels = sampled.shape[-1]
    levels = np.arange(256, dtype=np.float64)
    counts = np.stack(
        [np.bincount(sampled[..., c].ravel(), minlength=256) for c in range(channels)]
    )  # (C, 256)
    present = counts > 0
    lo = np.array([levels[p].min() for p in present], dtype=np.float32)
    hi = np.array([levels[p].max() for p in present], dtype=np.float32)
    # the moments as RunningQuantileStats takes them: float32 means over the (pixels, C) batch (numpy sums such an
    # axis-0 reduction row by row in float32, so these carry LeRobot's rounding, ~1e-3 on the mean at 553k pixels)
    batch = sampled.reshape(-1, channels).astype(np.float32)
    running = RunningQuantileStats(quantile_list=quantile_list)
    running._count = len(batch)
    running._mean = np.mean(batch, axis=0)
    running._mean_of_squares = np.mean(batch**2, axis=0)
    running._min, running._max = lo, hi
    # the edges exactly as RunningQuantileStats.update makes them from the float32 min and max
    running._bin_edges = [
        np.linspace(lo[c] - 1e-10, hi[c] + 1e-10, running._num_quantile_bins + 1) for c in range(channels)
    ]
    running._histograms = [
        np.histogram(levels, bins=running._bin_edges[c], weights=counts[c])[0] for c in range(channels)
    ]
    stats = running.get_statistics()
    stats["count"] = np.array([len(sampled)])
    return {k: v if k == "count" else (v / 255.0).reshape(channels, 1, 1) for k, v in stats.items()}


class DirectEpisodeWriter:
    """Write whole episodes into a new LeRobotDataset at ``root`` (image features only, no videos).

    ``add_episode(columns, task)`` takes one episode's features as arrays with the time axis first (image
    features (T, H, W, C) uint8, the others (T, *shape)); ``finalize()`` closes the data file and LeRobot's
    metadata writer. The dataset's layout, schema, data-file rollover and metadata are LeRobot's own."""

    def __init__(
        self, repo_id: str, root: str | Path, fps: int, features: dict, robot_type: str | None = None
    ):
        if any(ft["dtype"] == "video" for ft in features.values()):
            raise ValueError(
                "DirectEpisodeWriter writes image features only; use LeRobot's writer for videos"
            )
        self.dataset = LeRobotDataset.create(
            repo_id, fps=fps, features=features, root=root, robot_type=robot_type, use_videos=False
        )
        self.meta = self.dataset.meta
        self.root = Path(root)
        self.hf_features = get_hf_features_from_features(self.meta.features)
        self.image_keys = [k for k, ft in self.meta.features.items() if ft["dtype"] == "image"]
        self._pq_writer: pq.ParquetWriter | None = None
        self._path: Path | None = None
        self._chunk = self._file = 0
        self._file_start_frame = 0

    def add_episode(self, columns: dict[str, np.ndarray], task: str) -> None:
        episode_index = self.meta.total_episodes
        first_frame = self.meta.total_frames
        length = self._check(columns, episode_index)
        self.meta.save_episode_tasks([task])
        frame_index = np.arange(length)
        data = {  # as LeRobot's save_episode stacks its episode buffer (and so its statistics' dtypes)
            **{k: self._stacked(k, v, length) for k, v in columns.items() if k not in self.image_keys},
            "timestamp": frame_index / self.meta.fps,  # float64 here, float32 in the table
            "frame_index": frame_index,
            "episode_index": np.full(length, episode_index),
            "index": np.arange(first_frame, first_frame + length),
            "task_index": np.full(length, self.meta.get_task_index(task)),
        }
        stats = {
            k: get_feature_stats(v, axis=0, keepdims=v.ndim == 1, quantile_list=DEFAULT_QUANTILES)
            for k, v in data.items()
        }
        for key in self.image_keys:
            frames = np.asarray(columns[key])
            stats[key] = uint8_image_stats(frames)
            data[key] = [{"bytes": png_bytes(f), "path": FRAME_NAME.format(t)} for t, f in enumerate(frames)]
        # in the features' order, as LeRobot's writer has them (the order of the meta/episodes columns)
        stats = {k: stats[k] for k in self.meta.features if k in stats}
        # the table datasets.Dataset.from_dict would build, without its fingerprint (a dill hash of the frames)
        table = pa.Table.from_pydict(
            self.hf_features.encode_batch({k: data[k] for k in self.hf_features}),
            schema=self.hf_features.arrow_schema,
        )
        self._roll_over(length)
        if self._pq_writer is None:
            self._path = self.root / self.meta.data_path.format(
                chunk_index=self._chunk, file_index=self._file
            )
            self._path.parent.mkdir(parents=True, exist_ok=True)
            self._pq_writer = pq.ParquetWriter(
                self._path, schema=table.schema, compression="snappy", use_dictionary=True
            )
        self._pq_writer.write_table(table)
        metadata = {
            "data/chunk_index": self._chunk,
            "data/file_index": self._file,
            "dataset_from_index": first_frame,
            "dataset_to_index": first_frame + length,
        }
        self.meta.save_episode(episode_index, length, [task], stats, metadata)

    def _check(self, columns: dict[str, np.ndarray], episode_index: int) -> int:
        """The episode's length, once every feature is there with one frame per step of its shape (before
        anything is written, so a refused episode leaves the dataset as it was)."""
        user_features = {k: ft for k, ft in self.meta.features.items() if k not in DEFAULT_FEATURES}
        for key in columns:
            if key not in user_features:
                raise ValueError(f"'{key}' is not a feature of this dataset ({sorted(user_features)})")
        for key in user_features:
            if key not in columns:
                raise ValueError(
                    f"episode {episode_index} lacks '{key}' (every feature needs a value per frame)"
                )
        lengths = {k: len(v) for k, v in columns.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"episode {episode_index}: features of different lengths {lengths}")
        for key, values in columns.items():
            shape, expected = tuple(np.shape(values)[1:]), tuple(user_features[key]["shape"])
            if shape != expected and not (expected == (1,) and shape == ()):
                raise ValueError(
                    f"episode {episode_index}: '{key}' has frames of shape {shape}, the feature {expected}"
                )
        for key in self.image_keys:
            if np.asarray(columns[key]).dtype != np.uint8:
                raise ValueError(
                    f"episode {episode_index}: image feature '{key}' must be uint8 frames, got {np.asarray(columns[key]).dtype}"
                )
        return next(iter(lengths.values()))

    def _stacked(self, key: str, values: np.ndarray, length: int) -> np.ndarray:
        feature = self.meta.features[key]
        values = np.asarray(values, dtype=feature["dtype"])
        # shape-(1,) features are stored as scalars, as LeRobot's writer stores them
        return values.reshape(length) if tuple(feature["shape"]) == (1,) else values

    def _roll_over(self, length: int) -> None:
        """Start the next data file when this episode would take the open one past LeRobot's size limit (the
        recording writer's own rule: the file's size so far plus this episode at the file's bytes per frame)."""
        if self._pq_writer is None:
            return
        frames_in_file = self.meta.total_frames - self._file_start_frame
        size = get_file_size_in_mb(self._path)
        if size + size / frames_in_file * length >= self.meta.data_files_size_in_mb:
            self._pq_writer.close()
            self._pq_writer = None
            self._chunk, self._file = update_chunk_file_indices(
                self._chunk, self._file, self.meta.chunks_size
            )
            self._file_start_frame = self.meta.total_frames

    def finalize(self) -> None:
        if self._pq_writer is not None:
            self._pq_writer.close()
            self._pq_writer = None
        self.dataset.finalize()
