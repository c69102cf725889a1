"""Clips per second of the human-video generator (issue 4, "Speed and size"), printed per worker count.

    python -m eval.bench_human_videos [--clips 60] [--workers 1 2] [--size 96] [--num-frames 16]

Each worker generates clips of every class in turn (seeds 0, 1, ...), rejected attempts included, exactly
as the builder does (without writing them), and the report also gives each class's rejection rate.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter

from dataset_builders.build_human_videos import worker_context
from dataset_builders.human_videos.classes import CLASS_NAMES


def _one(args: tuple[str, int, int, int]) -> tuple[str, int, float]:
    from dataset_builders.human_videos.generate import ClipRequest, generate_clip

    name, seed, num_frames, size = args
    t = time.perf_counter()
    clip = generate_clip(ClipRequest(name, seed, "train", num_frames, size))
    return name, clip.attempt + 1, time.perf_counter() - t


def bench(clips: int, workers: int, num_frames: int, size: int) -> dict:
    jobs = [(CLASS_NAMES[i % len(CLASS_NAMES)], 1000 + i, num_frames, size) for i in range(clips)]
    ctx = worker_context()
    with ctx.Pool(workers) as pool:
        pool.map(_one, [(CLASS_NAMES[0], 0, num_frames, size)] * workers)  # warm up: GL context, imports
        t = time.perf_counter()
        results = pool.map(_one, jobs, chunksize=1)
        seconds = time.perf_counter() - t
    attempts, accepted = Counter(), Counter()
    for name, n, _ in results:
        attempts[name] += n
        accepted[name] += 1
    return {"clips_per_s": clips / seconds, "seconds": seconds, "attempts": attempts, "accepted": accepted}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clips", type=int, default=65)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--size", type=int, default=96)
    p.add_argument("--num-frames", type=int, default=16)
    args = p.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    print(
        f"{args.clips} clips of {args.num_frames} x {args.size} x {args.size}, classes in turn, on {os.cpu_count()} CPUs"
    )
    last = None
    for w in args.workers:
        last = bench(args.clips, w, args.num_frames, args.size)
        print(f"workers={w}: {last['clips_per_s']:.2f} clips/s ({last['seconds']:.1f} s)")
    print("rejection rate per class (rejected attempts / attempts), last run:")
    for c in CLASS_NAMES:
        a, k = last["attempts"][c], last["accepted"][c]
        if a:
            print(f"  {1 - k / a:6.1%}  ({a - k}/{a})  {c}")


if __name__ == "__main__":
    main()
