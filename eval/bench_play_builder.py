"""Speed of the play-data builder (issue 9, item 6): simulation, each LeRobotDataset writer, and the build end to end.

    python -m eval.bench_play_builder --episodes 300 --workers 2 --encoder outputs/ceiling/demo_encoders/vip \
        --json docs/results/play_builder.json

Stages ``--episodes`` random-play episodes once (``--workers`` simulation processes), then writes the same
staged episodes as a LeRobotDataset with LeRobot's recording writer (one process, and ``--workers`` shards merged
by LeRobot's ``aggregate_datasets``) and with the direct writer (``dataset_builders/direct_episode_writer.py``),
then builds the same episodes once more as ``build_play_dataset`` does by default (the direct writer writing while
the workers simulate). Prints episodes/s of each, the ratios measured in this one run, and the time a
10,000-episode build takes at these rates. Run it on an idle machine.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from dataset_builders.build_play_dataset import assemble_dataset, stage_episodes
from dataset_builders.build_play_dataset import main as build_play_dataset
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
        workers=args.workers, repo_id="local/bench_play", encoder=args.encoder, videos=False, writer="lerobot",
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
        build.writer = "direct"
        start = time.perf_counter()
        assemble_dataset(build, root / "play.staging", root / "play_direct")
        direct_s = time.perf_counter() - start
        start = (
            time.perf_counter()
        )  # the default build from nothing: the direct writer while the workers simulate
        build_play_dataset(["--out", str(root / "play_default"), "--episodes", str(args.episodes), "--workers",
                            str(args.workers), "--image-size", str(args.image_size),
                            *(["--encoder", args.encoder] if args.encoder else [])])  # fmt: skip
        default_s = time.perf_counter() - start
    n = args.episodes
    rates = {"simulate_episodes_per_s": n / simulate_s}
    rates.update({f"write_lerobot_{w}_writers_episodes_per_s": n / s for w, s in write_s.items()})
    rates["write_direct_episodes_per_s"] = n / direct_s
    lerobot_end_to_end = n / (simulate_s + write_s[args.workers])  # simulate, then write (LeRobot's writer)
    default_end_to_end = n / default_s
    print(f"\n{n} episodes, {args.image_size} px, encoder {args.encoder or 'none'}")
    print(f"  simulate ({args.workers} processes): {rates['simulate_episodes_per_s']:.2f} episodes/s")
    for w, s in write_s.items():
        print(f"  write, LeRobot's writer ({w} process{'es' if w > 1 else ''}): {n / s:.2f} episodes/s")
    print(f"  write, direct writer (1 process): {n / direct_s:.2f} episodes/s")
    if args.workers > 1:
        print(f"  LeRobot's sharded writers' speed-up: {write_s[1] / write_s[args.workers]:.2f}x (same run)")
    print(f"  direct writer against LeRobot's (1 process each): {write_s[1] / direct_s:.2f}x (same run)")
    for name, rate in (("simulate, then LeRobot's writer", lerobot_end_to_end),
                       ("the default build (direct writer while simulating)", default_end_to_end)):  # fmt: skip
        print(
            f"  end to end, {name}: {rate:.2f} episodes/s -> 10,000 episodes in {10_000 / rate / 60:.0f} min"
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
                "lerobot_sharded_writers_speedup": write_s[1] / write_s[args.workers],
                "direct_writer_speedup": write_s[1] / direct_s,
                "end_to_end_lerobot_writer_episodes_per_s": lerobot_end_to_end,
                "end_to_end_default_build_episodes_per_s": default_end_to_end,
                "minutes_for_10k_lerobot_writer": 10_000 / lerobot_end_to_end / 60,
                "minutes_for_10k_default_build": 10_000 / default_end_to_end / 60,
            },
        )


if __name__ == "__main__":
    main()
