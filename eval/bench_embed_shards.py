"""The sharded embedder's speed (issue 12, items 3 and 5): one piece against S shards on W datatrove workers.

On a LeRobotDataset without embeddings (e.g. ``build_play_dataset`` without ``--encoder``), in one run:
the one-piece path (``embed_dataset``), then S shards on 1 worker and on W workers (``--num-shards S
--workers W``), each into a fresh folder under ``--out``. Reports the embedding phase and the merge
(one process: the column appended to the parquet files, ``dataset_builders/append_episode_feature.py``) separately, the speed-up of W workers over 1, and checks that every sharded
result equals the one-piece one.

    python -m eval.bench_embed_shards --dataset outputs/bench_embed/play300 --encoder ENC --json out.json

``--encoder videomae_random`` embeds with a VideoMAE of ViT-S width (384, 6 layers, 16 frames at 112 px) with
random weights, saved under the run folder: what a real video backbone costs per episode, no download.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import numpy as np

from eval.provenance import provenance, write_result


def save_random_videomae(directory: Path) -> Path:
    """A ViP encoder over a randomly initialised VideoMAE (ViT-S width, 6 layers, 16 x 112 px), saved."""
    from transformers import VideoMAEConfig

    from lerobot_vip.encoders import VideoMAEBackbone, ViPVideoEncoder

    torch_config = VideoMAEConfig(
        image_size=112, patch_size=16, num_frames=16, tubelet_size=2, hidden_size=384, num_hidden_layers=6,
        num_attention_heads=6, intermediate_size=1536, num_labels=10, use_mean_pooling=True,
    )  # fmt: skip
    encoder = ViPVideoEncoder.from_backbone(VideoMAEBackbone.from_hf_config(torch_config), embedding_dim=128)
    return encoder.save_pretrained(directory)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dataset", required=True, type=Path, help="LeRobotDataset root without embeddings")
    parser.add_argument("--repo-id", default="local/vip_tabletop_play")
    parser.add_argument("--encoder", required=True)
    parser.add_argument("--num-shards", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("outputs/bench_embed/runs"))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dataset_builders.embed_dataset import embed_dataset, merge_shards
    from dataset_builders.embed_shards_pipeline import run_local
    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
    from lerobot_vip.encoders import load_video_encoder

    torch.set_num_threads(1)
    if args.out.exists():
        shutil.rmtree(args.out)  # this benchmark's own scratch folder
    if args.encoder == "videomae_random":
        args.encoder = str(save_random_videomae(args.out / "videomae_random"))
    dataset = LeRobotDataset(args.repo_id, root=args.dataset)
    camera = dataset.meta.camera_keys[0]
    encoder = load_video_encoder(args.encoder)
    rows = []

    start = time.perf_counter()
    whole = embed_dataset(dataset, encoder, camera, args.out / "one_piece")
    rows.append({"path": "one piece", "workers": 1, "shards": 1, "total_s": time.perf_counter() - start})
    reference = np.asarray(whole.hf_dataset[OBS_VIDEO_EMBEDDING])

    for workers in (1, args.workers):
        out = args.out / f"shards{args.num_shards}_workers{workers}"
        start = time.perf_counter()
        run_local(args.repo_id, str(args.dataset), args.encoder, camera, out, args.num_shards, workers)
        embed_s = time.perf_counter() - start
        merged = merge_shards(dataset, out, args.num_shards)
        total_s = time.perf_counter() - start
        equal = bool(np.array_equal(np.asarray(merged.hf_dataset[OBS_VIDEO_EMBEDDING]), reference))
        rows.append(
            {
                "path": "datatrove shards",
                "workers": workers,
                "shards": args.num_shards,
                "embed_s": embed_s,
                "merge_s": total_s - embed_s,
                "total_s": total_s,
                "equals_one_piece": equal,
            }
        )
    # the same merge through LeRobot's add_features (every frame rebuilt, images re-encoded), for the ratio
    from lerobot.datasets.dataset_tools import add_features

    per_frame = reference.astype(np.float32)  # (frames, D) in the dataset's row order
    info = {"dtype": "float32", "shape": [per_frame.shape[1]], "names": None}
    start = time.perf_counter()
    add_features(
        dataset,
        {OBS_VIDEO_EMBEDDING: (per_frame, info)},
        output_dir=args.out / "add_features",
        repo_id=args.repo_id,
    )
    add_features_s = time.perf_counter() - start
    one, many = rows[1], rows[2]
    summary = {
        "merge_s": many["merge_s"],
        "merge_add_features_s": add_features_s,
        "merge_speedup_vs_add_features": add_features_s / many["merge_s"],
        "episodes": dataset.meta.total_episodes,
        "frames": dataset.meta.total_frames,
        "embed_speedup": one["embed_s"] / many["embed_s"],
        "end_to_end_speedup": one["total_s"] / many["total_s"],
    }
    for r in rows:
        print(
            f"{r['path']:17s} shards {r['shards']} workers {r['workers']}: total {r['total_s']:6.1f} s"
            + (
                f" (embed {r['embed_s']:.1f} s, merge {r['merge_s']:.1f} s, equal to one piece: {r['equals_one_piece']})"
                if "embed_s" in r
                else ""
            )
        )
    print(
        f"{summary['episodes']} episodes: {args.workers} workers embed {summary['embed_speedup']:.2f}x faster than 1; "
        f"end to end (with the one-process merge) {summary['end_to_end_speedup']:.2f}x; the merge "
        f"{summary['merge_s']:.1f} s against {add_features_s:.1f} s through LeRobot's add_features "
        f"({summary['merge_speedup_vs_add_features']:.1f}x)"
    )
    if args.json:
        write_result(
            args.json, {"rows": rows, "summary": summary, **provenance("eval.bench_embed_shards", argv)}
        )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
