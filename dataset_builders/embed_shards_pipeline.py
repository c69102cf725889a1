"""Embedding a dataset's shards in parallel with datatrove, the engine LeRobot ports DROID and Open-X with.

``EmbedShards`` is one datatrove ``PipelineStep``: task ``rank`` of ``world_size`` embeds shard ``rank``
(``embed_dataset.embed_shard``). Here it runs on a ``LocalPipelineExecutor`` (W processes on this machine);
the same step runs on a cluster as ``SlurmPipelineExecutor(pipeline=[EmbedShards(...)], tasks=S, ...)``.
datatrove records each finished task under ``logging_dir`` and skips it when the pipeline is run again, and
a shard file already written is kept, so a killed run resumes where it stopped.
"""

from __future__ import annotations

from pathlib import Path

from datatrove.executor import LocalPipelineExecutor
from datatrove.pipeline.base import PipelineStep


class EmbedShards(PipelineStep):
    """Task ``rank`` embeds shard ``rank`` of ``world_size`` of a LeRobotDataset into its shard file."""

    name = "ViP embed shards"
    type = "embedding"

    def __init__(
        self,
        repo_id: str,
        root: str | None,
        encoder: str,
        camera_key: str | None,
        output_dir: str,
        threads: int = 1,
    ):
        super().__init__()
        self.repo_id, self.root, self.encoder, self.camera_key = repo_id, root, encoder, camera_key
        self.output_dir, self.threads = output_dir, threads

    def run(self, data=None, rank: int = 0, world_size: int = 1):
        import torch
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        from dataset_builders.embed_dataset import embed_shard
        from lerobot_vip.encoders import load_video_encoder

        torch.set_num_threads(self.threads)  # one core per worker: W workers use W cores
        dataset = LeRobotDataset(self.repo_id, root=self.root)
        camera_key = self.camera_key or dataset.meta.camera_keys[0]
        embed_shard(dataset, load_video_encoder(self.encoder), camera_key, self.output_dir, world_size, rank)
        yield from ()  # datatrove steps are generators; this one only writes files


def run_local(
    repo_id: str,
    root: str | None,
    encoder: str,
    camera_key: str | None,
    output_dir: str | Path,
    num_shards: int,
    workers: int,
) -> None:
    """Embed all ``num_shards`` shards with ``workers`` local processes (datatrove logs under the shard folder)."""
    from dataset_builders.embed_dataset import shard_dir

    logging_dir = shard_dir(output_dir) / "datatrove"
    LocalPipelineExecutor(
        pipeline=[EmbedShards(repo_id, root, encoder, camera_key, str(output_dir))],
        tasks=num_shards,
        workers=workers,
        logging_dir=str(logging_dir),
        start_method="spawn",  # torch and MuJoCo/EGL state must not be forked
    ).run()
