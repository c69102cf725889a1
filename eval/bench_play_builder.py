"""Speed of the play-data builder (issue 9, item 6): simulation and LeRobotDataset writing, 1 vs W writers.

    python -m eval.bench_play_builder --episodes 200 --workers 2 --encoder outputs/ceiling/demo_encoders/vip \
        --json docs/results/play_builder.json

Stages ``--episodes`` random-play episodes once (``--workers`` simulation processes), then writes the same
staged episodes as a LeRobotDataset with one writer and with ``--workers`` writers (contiguous shards merged by
LeRobot's ``aggregate_datasets``), and prints episodes/s of each stage, the writers' speed-up measured in this
one run, and the time a 10,000-episode build would take at these rates. Run it on an idle machine.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from dataset_builders.build_play_dataset import assemble_dataset, stage_episodes
from eval.provenance import provenance, write_result


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--image-size", type=int, default=96)
    p.add_argument("--encoder", default=None, help="embed the episodes with this encoder, as the demo does")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    build = argparse.Namespace(
        variant=1, episodes=args.episodes, seed=0, image_size=args.image_size, behaviour="random",
        workers=args.workers, repo_id="local/bench_play", encoder=args.encoder, videos=False,
    )  # fmt: skip
    load_at_start = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench_play_") as tmp:
        root = Path(tmp)
        start = time.perf_counter()
        stage_episodes(build, root / "play.staging")
        simulate_s = time.perf_counter() - start
        write_s = {}
        for writers in sorted({1, args.workers}):
            build.workers = writers
            start = time.perf_counter()
            assemble_dataset(build, root / "play.staging", root / f"play_w{writers}")
            write_s[writers] = time.perf_counter() - start
    n = args.episodes
    rates = {"simulate_episodes_per_s": n / simulate_s}
    rates.update({f"write_{w}_writers_episodes_per_s": n / s for w, s in write_s.items()})
    end_to_end = n / (simulate_s + write_s[args.workers])
    print(f"\n{n} episodes, {args.image_size} px, encoder {args.encoder or 'none'}")
    print(f"  simulate ({args.workers} processes): {rates['simulate_episodes_per_s']:.2f} episodes/s")
    for w, s in write_s.items():
        print(f"  write ({w} writer{'s' if w > 1 else ''}): {n / s:.2f} episodes/s")
    if args.workers > 1:
        print(f"  writers' speed-up: {write_s[1] / write_s[args.workers]:.2f}x (same run)")
    print(
        f"  end to end: {end_to_end:.2f} episodes/s -> 10,000 episodes in {10_000 / end_to_end / 60:.0f} min"
    )
    if args.json:
        write_result(
            args.json,
            {
                **provenance("eval.bench_play_builder", argv),
                "load_average_at_start": load_at_start,
                "episodes": n,
                "image_size": args.image_size,
                "encoder": args.encoder,
                **rates,
                "writers_speedup": write_s[1] / write_s[args.workers],
                "end_to_end_episodes_per_s": end_to_end,
                "minutes_for_10k": 10_000 / end_to_end / 60,
            },
        )


if __name__ == "__main__":
    main()
