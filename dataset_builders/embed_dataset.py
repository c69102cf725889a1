"""Add ``observation.video_embedding`` (e^r_i = f_theta(x^r_i), one per episode) to any LeRobotDataset.

x^r_i is the episode's camera stream; only the frames the encoder samples are decoded, and they are
the same frames the encoder would pick from the full video, so embedding a dataset and embedding a
prompt of the same frames agree exactly. The result is a new dataset, equal to what LeRobot's
``dataset_tools.add_features`` writes but without re-encoding the frames (``append_episode_feature``); an
existing output is never overwritten.

    python -m dataset_builders.embed_dataset --repo-id local/play --root data/play \
        --encoder artifacts/encoder --camera-key observation.image --output-dir data/play_embedded

Large datasets embed in shards (contiguous episode ranges), in parallel, and resume shard by shard:

    # all shards with a datatrove LocalPipelineExecutor on W processes, then the merge
    python -m dataset_builders.embed_dataset ... --num-shards 4 --workers 2
    # or one shard per job (a cluster array, e.g. datatrove's SlurmPipelineExecutor running EmbedShards),
    # then the merge once every shard is done
    python -m dataset_builders.embed_dataset ... --num-shards 64 --shard-index $i
    python -m dataset_builders.embed_dataset ... --num-shards 64 --merge-only

A shard writes only its episodes' embeddings (``<output>.shards/shard-00003-of-00064.npz``, atomically); the
merge checks that the shards cover every episode exactly once with one encoder, then writes the dataset
in one pass (the column appended to the parquet files, no frame re-encoded) to a temporary folder renamed on success, so a failed merge
leaves nothing that looks complete. Shards are not written as LeRobotDatasets merged by
``aggregate_datasets``: that copies every frame (images included) once more per shard and then again in
one process, which measured as most of the play builder's time on this machine.
"""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

import numpy as np

from dataset_builders.append_episode_feature import append_episode_feature
from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
from lerobot_vip.embedding_provenance import encoder_record, write_embedding_record
from lerobot_vip.encoders import VideoEncoder, load_video_encoder
from lerobot_vip.episode_video import compute_episode_embeddings, episode_frames  # noqa: F401 (re-exported)


# --- shards -----------------------------------------------------------------------------------------------
def shard_episodes(total_episodes: int, num_shards: int, shard_index: int) -> range:
    """The contiguous episode range of shard ``shard_index`` of ``num_shards`` (sizes differ by at most one)."""
    if num_shards < 1:
        raise ValueError(f"--num-shards must be >= 1, got {num_shards}.")
    if not 0 <= shard_index < num_shards:
        raise ValueError(
            f"--shard-index {shard_index} is out of range for --num-shards {num_shards}: use 0..{num_shards - 1}."
        )
    if num_shards > total_episodes:
        raise ValueError(f"--num-shards {num_shards} is more than the dataset's {total_episodes} episodes.")
    bounds = np.linspace(0, total_episodes, num_shards + 1).round().astype(int)
    return range(int(bounds[shard_index]), int(bounds[shard_index + 1]))


def shard_dir(output_dir: str | Path) -> Path:
    output_dir = Path(output_dir)
    return output_dir.with_name(output_dir.name + ".shards")


def shard_path(output_dir: str | Path, num_shards: int, shard_index: int) -> Path:
    return shard_dir(output_dir) / f"shard-{shard_index:05d}-of-{num_shards:05d}.npz"


def embed_shard(
    dataset, encoder: VideoEncoder, camera_key: str, output_dir: str | Path, num_shards: int, shard_index: int
) -> Path:
    """Embed one shard's episodes into its ``.npz`` (episode_index (E_i,), embeddings (E_i, D), encoder hash);
    a shard already written is kept (resume). Returns the shard file."""
    path = shard_path(output_dir, num_shards, shard_index)
    if path.exists():
        return path
    episodes = shard_episodes(dataset.meta.total_episodes, num_shards, shard_index)
    embeddings = compute_episode_embeddings(dataset, encoder, camera_key, episodes)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{os.getpid()}.partial.npz")
    np.savez(
        partial,
        episode_index=np.asarray(episodes, dtype=np.int64),
        embeddings=embeddings,
        encoder=np.asarray(encoder.fingerprint()),
        total_episodes=np.asarray(dataset.meta.total_episodes),
    )
    os.replace(partial, path)  # atomic: a killed shard leaves only a .partial file
    return path


def load_shards(
    output_dir: str | Path, num_shards: int, total_episodes: int, fingerprint: str | None = None
) -> np.ndarray:
    """(total_episodes, D) embeddings from the ``num_shards`` shard files, checked: every shard present, from
    one encoder (the one of ``fingerprint`` when given) and one sharding, covering each episode exactly once."""
    missing = [i for i in range(num_shards) if not shard_path(output_dir, num_shards, i).exists()]
    if missing:
        raise FileNotFoundError(
            f"Cannot merge: {len(missing)} of {num_shards} shards are missing in '{shard_dir(output_dir)}' "
            f"(shard indices {missing[:10]}{' ...' if len(missing) > 10 else ''}); run them with --shard-index first."
        )
    others = sorted(
        p.name
        for p in shard_dir(output_dir).glob("shard-*-of-*.npz")
        if not p.name.endswith(f"-of-{num_shards:05d}.npz")
    )
    if others:
        raise ValueError(
            f"'{shard_dir(output_dir)}' also holds shards of another --num-shards ({others[:3]}); remove them or "
            "merge with the --num-shards they were made with."
        )
    per_episode: np.ndarray | None = None
    seen = np.zeros(total_episodes, dtype=np.int64)
    fingerprints = set()
    for i in range(num_shards):
        with np.load(shard_path(output_dir, num_shards, i)) as shard:
            episodes, embeddings = shard["episode_index"], shard["embeddings"]
            fingerprints.add(str(shard["encoder"]))
            if int(shard["total_episodes"]) != total_episodes:
                raise ValueError(
                    f"Shard {i} was embedded from a dataset of {int(shard['total_episodes'])} episodes, not this one's "
                    f"{total_episodes}; remove '{shard_dir(output_dir)}' and embed again."
                )
        if per_episode is None:
            per_episode = np.zeros((total_episodes, embeddings.shape[1]), np.float32)
        per_episode[episodes] = embeddings
        np.add.at(seen, episodes, 1)
    if len(fingerprints) > 1:
        raise ValueError(
            f"The shards in '{shard_dir(output_dir)}' come from {len(fingerprints)} different encoders."
        )
    if fingerprint is not None and fingerprints != {fingerprint}:
        raise ValueError(
            f"The shards in '{shard_dir(output_dir)}' were embedded by another encoder (fingerprint "
            f"{fingerprints.pop()}) than --encoder ({fingerprint}): merge with the encoder that made them."
        )
    if (seen != 1).any():
        bad = np.flatnonzero(seen != 1)
        raise ValueError(
            f"The shards do not cover each episode exactly once (episodes {bad[:10].tolist()} seen "
            f"{seen[bad[:10]].tolist()} times); remove '{shard_dir(output_dir)}' and embed again."
        )
    return per_episode


def _check_output(dataset, output_dir: Path, replace: bool = False) -> None:
    if output_dir.exists():
        raise FileExistsError(
            f"Output '{output_dir}' already exists; choose another --output-dir or remove it."
        )
    if OBS_VIDEO_EMBEDDING in dataset.meta.features and not replace:
        raise ValueError(
            f"Dataset '{dataset.repo_id}' already has '{OBS_VIDEO_EMBEDDING}'; pass --replace-embedding "
            "(replace=True) to write a copy embedded by this encoder in its place."
        )


def write_embedded_dataset(
    dataset,
    per_episode: np.ndarray,
    output_dir: str | Path,
    repo_id: str | None = None,
    record: dict | None = None,
    replace: bool = False,
):
    """A copy of ``dataset`` with ``per_episode`` (E, D) on every frame of each episode, written to a temporary
    folder and renamed to ``output_dir`` once complete; returns the new dataset. ``record`` (which encoder made
    the embeddings, ``lerobot_vip.embedding_provenance``) is written into its ``meta/``. ``replace``: a dataset
    that already has embeddings (another encoder's) gets the new ones in their place, in the copy."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    output_dir = Path(output_dir)
    _check_output(dataset, output_dir, replace)
    partial = output_dir.with_name(output_dir.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)  # a merge that was killed: it is redone from the shards
    # the column appended to the parquet files as they are (equal to LeRobot's add_features, without
    # decoding and re-encoding every image frame: dataset_builders/append_episode_feature.py)
    append_episode_feature(dataset, OBS_VIDEO_EMBEDDING, per_episode, partial, replace=replace)
    repo_id = repo_id or dataset.repo_id
    if record is not None:
        write_embedding_record(partial, record)
    os.replace(partial, output_dir)
    return LeRobotDataset(repo_id, root=output_dir)


def embed_dataset(
    dataset, encoder: VideoEncoder, camera_key: str, output_dir: str | Path, repo_id: str | None = None,
    encoder_source: str = "in-memory encoder", replace: bool = False,
):  # fmt: skip
    """A copy of ``dataset`` with ``observation.video_embedding`` on every frame and the encoder's record
    (``encoder_source``: the path or Hub id it was loaded from); returns the new dataset. ``replace``: the
    dataset may already carry embeddings (another encoder's, e.g. a play library re-embedded by a better
    encoder); the copy has this encoder's in their place and its record."""
    _check_output(dataset, Path(output_dir), replace)
    per_episode = compute_episode_embeddings(dataset, encoder, camera_key)  # (E, D)
    record = encoder_record(encoder, encoder_source, camera_key)
    return write_embedded_dataset(dataset, per_episode, output_dir, repo_id, record, replace)


def merge_shards(
    dataset,
    output_dir: str | Path,
    num_shards: int,
    repo_id: str | None = None,
    record: dict | None = None,
    replace: bool = False,
):
    """The embedded dataset from ``num_shards`` finished shards (``load_shards`` checks them, against the
    encoder of ``record`` when given)."""
    _check_output(dataset, Path(output_dir), replace)
    fingerprint = record["encoder"]["fingerprint"] if record else None
    per_episode = load_shards(output_dir, num_shards, dataset.meta.total_episodes, fingerprint)
    return write_embedded_dataset(dataset, per_episode, output_dir, repo_id, record, replace)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repo-id", required=True)
    parser.add_argument("--root", default=None, help="local dataset root (default: the LeRobot cache / Hub)")
    parser.add_argument("--encoder", required=True, help="encoder directory or Hub id")
    parser.add_argument(
        "--camera-key", default=None, help="camera feature to embed (default: the first camera)"
    )
    parser.add_argument("--output-dir", required=True)
    parser.add_argument("--output-repo-id", default=None)
    parser.add_argument("--num-shards", type=int, default=1, help="split the episodes into this many shards")
    parser.add_argument("--shard-index", type=int, default=None, help="embed only this shard (no merge)")
    parser.add_argument("--workers", type=int, default=1, help="local processes embedding shards (datatrove)")
    parser.add_argument("--merge-only", action="store_true", help="merge finished shards into the dataset")
    parser.add_argument(
        "--replace-embedding",
        action="store_true",
        help="the dataset already has observation.video_embedding (another encoder's): the copy gets this "
        "encoder's in its place",
    )
    parser.add_argument("--push-to-hub", action="store_true")
    args = parser.parse_args(argv)
    replace = args.replace_embedding

    import time

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(args.repo_id, root=args.root)
    camera_key = args.camera_key or dataset.meta.camera_keys[0]
    start = time.perf_counter()
    if args.num_shards == 1 and args.shard_index is None and not args.merge_only:
        encoder = load_video_encoder(args.encoder)
        new = embed_dataset(
            dataset, encoder, camera_key, args.output_dir, args.output_repo_id, args.encoder, replace
        )
    elif args.shard_index is not None:
        encoder = load_video_encoder(args.encoder)
        _check_output(dataset, Path(args.output_dir), replace)
        path = embed_shard(dataset, encoder, camera_key, args.output_dir, args.num_shards, args.shard_index)
        print(
            f"shard {args.shard_index} of {args.num_shards} -> {path} ({time.perf_counter() - start:.1f} s)"
        )
        return
    else:
        _check_output(dataset, Path(args.output_dir), replace)
        if not args.merge_only:
            from dataset_builders.embed_shards_pipeline import run_local

            for i in range(args.num_shards):
                shard_episodes(
                    dataset.meta.total_episodes, args.num_shards, i
                )  # bad sharding fails before any work
            run_local(
                args.repo_id,
                args.root,
                args.encoder,
                camera_key,
                args.output_dir,
                args.num_shards,
                args.workers,
            )
            print(
                f"embedded {args.num_shards} shards with {args.workers} workers in {time.perf_counter() - start:.1f} s"
            )
        record = encoder_record(load_video_encoder(args.encoder), args.encoder, camera_key)
        new = merge_shards(dataset, args.output_dir, args.num_shards, args.output_repo_id, record, replace)
    print(
        f"embedded {new.meta.total_episodes} episodes ({new.meta.total_frames} frames) with "
        f"D={new.meta.features[OBS_VIDEO_EMBEDDING]['shape'][0]} from '{camera_key}' -> {args.output_dir} "
        f"in {time.perf_counter() - start:.1f} s"
    )
    if args.push_to_hub:
        from lerobot_vip.publish import push_dataset

        push_dataset(new.root, new.repo_id)


if __name__ == "__main__":
    main()
