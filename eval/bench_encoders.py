"""Speed of the video encoders f_theta on this machine: clips embedded per second (issue 5, "Speed").

    python -m eval.bench_encoders [--encoder DIR] [--videomae-base] [--threads 1] [--output bench.json]

Measures ``encode_batch`` end to end (frame sampling, resizing, backbone, head) on random uint8 clips of
``--clip-frames`` frames at ``--clip-height`` x ``--clip-width`` (default: a 60-step TableTop episode at
120 x 180), for the default conv3d encoder (untrained weights time the same as trained ones, or ``--encoder``
to time a saved one) and, with ``--videomae-base``, a randomly initialised VideoMAE-base (the architecture of
``MCG-NJU/videomae-base-finetuned-ssv2``: 16 frames at 224 px, 12 layers of width 768; report only).
"Real time" for a 16-frame clip recorded at 10 fps is 0.625 clips/s.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lerobot_vip.encoders.base import VideoEncoder, load_video_encoder
from lerobot_vip.encoders.videomae import VideoMAEBackbone
from lerobot_vip.encoders.vip_encoder import ViPEncoderConfig, ViPVideoEncoder


def videomae_base_encoder() -> ViPVideoEncoder:
    from transformers import VideoMAEConfig

    hf = VideoMAEConfig(num_frames=16, image_size=224, num_labels=174, use_mean_pooling=True)
    return ViPVideoEncoder.from_backbone(
        VideoMAEBackbone.from_hf_config(hf), head="projection", embedding_dim=128
    )


def time_encoder(
    encoder: VideoEncoder, clips: list[np.ndarray], batch_size: int, repeats: int = 2
) -> dict[str, Any]:
    encoder.eval()
    encoder.encode_batch(clips[:1])  # warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        encoder.encode_batch(clips, batch_size=batch_size)
        best = min(best, time.perf_counter() - t0)
    return {
        "clips_per_second": len(clips) / best,
        "num_clips": len(clips),
        "batch_size": batch_size,
        "parameters": sum(p.numel() for p in encoder.parameters()),
        "num_frames": encoder.config.num_frames,
        "image_size": encoder.config.image_size,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--encoder", default=None, help="a saved encoder directory (default: untrained conv3d)"
    )
    parser.add_argument("--videomae-base", action="store_true", help="also time a random VideoMAE-base")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--num-clips", type=int, default=64)
    parser.add_argument("--videomae-clips", type=int, default=4)
    parser.add_argument("--clip-frames", type=int, default=60)
    parser.add_argument("--clip-height", type=int, default=120)
    parser.add_argument("--clip-width", type=int, default=180)
    parser.add_argument("--output", default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    shape = (args.clip_frames, args.clip_height, args.clip_width, 3)
    clips = [rng.integers(0, 256, shape, dtype=np.uint8) for _ in range(args.num_clips)]
    default = load_video_encoder(args.encoder) if args.encoder else ViPVideoEncoder(ViPEncoderConfig())
    result: dict[str, Any] = {"threads": args.threads, "clip_shape": list(shape)}
    result["default"] = time_encoder(default, clips, batch_size=32)
    if args.videomae_base:
        result["videomae_base_random"] = time_encoder(
            videomae_base_encoder(), clips[: args.videomae_clips], 2, 1
        )
    print(json.dumps(result, indent=2))
    if args.output:
        Path(args.output).write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
