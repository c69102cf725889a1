"""How long and how much memory encoding a prompt video costs, as phones record them (issue 12, item 4).

Makes (once, cached under ``--cache``) H.264 clips like a phone's: 1920x1080, 30 fps, 10 s, a keyframe every
second, and optionally a 60 s 4K one (``--with-4k``; a few minutes to make). For each clip, in a fresh process
each (so peak memory is the clip's own): the whole-video path (every frame decoded to RGB at full size, then
the encoder samples T of them: what `lerobot-eval --policy.prompt_video=...` did before) and the sampled path
(``video_io.read_prompt_clip``: every frame decoded, the T sampled ones converted and downscaled as they
come). Prints seconds and extra peak memory (max RSS minus the RSS once the encoder is loaded) and the ratio.

    python -m eval.bench_prompt_video --json docs/results/prompt_video_decode.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from eval.provenance import provenance, write_result

CLIPS = {"phone_1080p_30fps_10s": (1920, 1080, 30, 10), "phone_4k_30fps_60s": (3840, 2160, 30, 60)}


def make_phone_clip(path: Path, width: int, height: int, fps: int, seconds: int) -> Path:
    """A synthetic phone clip: a gradient-and-checkerboard picture scrolling a few pixels per frame (every frame
    differs), H.264 yuv420p, one keyframe a second (as phones record), written to ``path`` unless it exists."""
    import av
    from tqdm import tqdm

    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial.mp4")
    yy, xx = np.mgrid[0:height, 0:width]
    base = np.empty((height, width, 3), np.uint8)
    base[..., 0], base[..., 1] = xx % 256, yy % 256
    base[..., 2] = ((xx // 80 + yy // 80) % 2) * 200
    with av.open(str(partial), mode="w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        stream.options = {"g": str(fps), "preset": "ultrafast", "crf": "23"}
        for t in tqdm(range(fps * seconds), desc=f"making {path.name}", unit="frame"):
            img = np.roll(base, (3 * t, 7 * t), axis=(0, 1))
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    partial.rename(path)  # a killed run leaves only the .partial file, remade next time
    return path


def measure_one(clip: str, encoder_dir: str | None, mode: str) -> dict:
    """Run in a child process: encode ``clip`` the ``mode`` way ("whole" or "sampled"); seconds and memory."""
    import resource

    import torch

    torch.set_num_threads(1)
    encoder = _encoder(encoder_dir)
    from lerobot_vip.video_io import read_prompt_clip, read_video

    c = encoder.config
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # MB (Linux reports KiB)
    start = time.perf_counter()
    if mode == "whole":
        frames = read_video(clip)
    else:
        frames = read_prompt_clip(clip, c.num_frames, c.image_size, c.min_frames)
    read_s = time.perf_counter() - start
    embedding = encoder.encode(frames)
    total_s = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {
        "mode": mode,
        "read_s": read_s,
        "encode_total_s": total_s,
        "extra_peak_mb": peak - rss_before,
        "frames_kept": int(len(frames)),
        "kept_shape": list(frames.shape),
        "embedding_norm": float(np.linalg.norm(embedding)),
    }


def _encoder(encoder_dir: str | None):
    from lerobot_vip.encoders import ViPEncoderConfig, ViPVideoEncoder, load_video_encoder

    if encoder_dir:
        return load_video_encoder(encoder_dir)
    return ViPVideoEncoder(ViPEncoderConfig())  # untrained weights: the same cost as a trained one


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cache", type=Path, default=Path("outputs/bench_prompt_video"))
    parser.add_argument(
        "--encoder", default=None, help="encoder directory (default: an untrained ViP encoder)"
    )
    parser.add_argument(
        "--with-4k", action="store_true", help="also a 60 s 4K clip (whole-video path skipped)"
    )
    parser.add_argument("--repeats", type=int, default=2, help="runs per path; the fastest is reported")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--child", nargs=2, metavar=("CLIP", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(measure_one(args.child[0], args.encoder, args.child[1])))
        return

    names = ["phone_1080p_30fps_10s"] + (["phone_4k_30fps_60s"] if args.with_4k else [])
    rows = []
    for name in names:
        path = make_phone_clip(args.cache / f"{name}.mp4", *CLIPS[name])
        # The whole 60 s 4K clip decoded to RGB would need ~45 GB; only the sampled path is run on it.
        modes = ["whole", "sampled"] if name != "phone_4k_30fps_60s" else ["sampled"]
        for mode in modes:
            runs = [_child(path, mode, args.encoder) for _ in range(args.repeats)]
            best = min(runs, key=lambda r: r["encode_total_s"])
            best.update(clip=name, runs_s=[r["encode_total_s"] for r in runs])
            rows.append(best)
            print(
                f"{name:24s} {mode:8s} {best['encode_total_s']:6.2f} s (read {best['read_s']:.2f} s)  "
                f"+{best['extra_peak_mb']:7.0f} MB peak  kept {best['kept_shape']}"
            )
    whole = {r["clip"]: r for r in rows if r["mode"] == "whole"}
    for r in rows:
        if r["mode"] == "sampled" and r["clip"] in whole:
            w = whole[r["clip"]]
            r["speedup_vs_whole"] = w["encode_total_s"] / r["encode_total_s"]
            r["memory_ratio_vs_whole"] = w["extra_peak_mb"] / max(r["extra_peak_mb"], 1.0)
            print(
                f"{r['clip']}: sampled path {r['speedup_vs_whole']:.1f}x faster, "
                f"{r['memory_ratio_vs_whole']:.0f}x less extra memory"
            )
    if args.json:
        write_result(args.json, {"rows": rows, **provenance("eval.bench_prompt_video", argv)})
        print(f"wrote {args.json}")


def _child(path: Path, mode: str, encoder: str | None) -> dict:
    cmd = [sys.executable, "-m", "eval.bench_prompt_video", "--child", str(path), mode]
    if encoder:
        cmd += ["--encoder", encoder]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


if __name__ == "__main__":
    main()
