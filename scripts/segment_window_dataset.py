"""A play library of *segment windows*: each 40-step window [segment s-1, segment s] of a play episode as
its own episode (issue 9 probe; not the product's library).

    PYTHONPATH=. python -m scripts.segment_window_dataset --play outputs/bench_size/play1000_s0v4 \
        --out outputs/segments/win1000_v4 --encoder outputs/demo_traj/s0/encoders/vip

A play episode is three straight 20-step segments (home -> k0 -> k1 -> k2); the task a positive episode does
sits in segment 1 or 2 (rarely 0), so the mean of k positive episodes' plans blurs it
(``scripts.segment_plan_probe``). Here every window of an episode that ends a segment s >= 1 is an episode of
its own: 20 steps that reach the segment's start from where the previous one began (home for s = 1), then the
segment. A policy trained on them, conditioned on a window's value (its plan, the key/value design's v^r) and
clock, learns to reach a plan's start and then follow it; the mean of k positive windows is time-aligned on
the segment that did the task.

- key: the encoder's embedding of the window's segment s alone (20 frames: what a prompt of one task shows);
- label (evaluation only, ``meta/vip_episode_outcomes.json``): segment s did the task, judged from its own
  first state (``scripts.segment_plan_probe.segment_success``); the window's "seed" is its source episode's.

Zero-shot still holds: the windows are cut at fixed times (the play's segment length), never by a label.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
from tqdm import tqdm

from scripts.segment_plan_probe import segment_success

# the window's segment alone as a per-frame feature, for --policy.value_key: v^r = the segment, not the reach
PLAN_KEY = "observation.segment_state"
COLUMNS = ["observation.image", "observation.state", "observation.environment_state", "action"]


def read_play_episodes(root: Path):
    """Yield (episode_index, {column: (T, ...)}) in episode order, images decoded to (T, H, W, 3) uint8."""
    files = sorted(root.glob("data/*/*.parquet"))
    for f in files:
        table = pq.read_table(f, columns=["episode_index", "frame_index", *COLUMNS])
        episodes = table.column("episode_index").to_numpy()
        frames = table.column("frame_index").to_numpy()
        for e in np.unique(episodes):
            rows = np.flatnonzero(episodes == e)
            rows = rows[np.argsort(frames[rows])]
            ep = table.take(rows)
            out = {c: np.stack(ep.column(c).to_numpy(zero_copy_only=False)) for c in COLUMNS[1:]}
            images = ep.column("observation.image").to_pylist()
            out["observation.image"] = np.stack(
                [
                    cv2.cvtColor(
                        cv2.imdecode(np.frombuffer(im["bytes"], np.uint8), cv2.IMREAD_COLOR),
                        cv2.COLOR_BGR2RGB,
                    )
                    for im in images
                ]
            )
            yield int(e), out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--play", type=Path, required=True, help="a play dataset from build_play_dataset")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--encoder", required=True, help="the encoder the play dataset was embedded with")
    p.add_argument("--segment-length", type=int, default=20)
    args = p.parse_args(argv)
    if args.out.exists():
        sys.exit(f"'{args.out}' exists: remove it or choose another --out.")
    os.environ.setdefault("MUJOCO_GL", "egl")

    from dataset_builders.build_play_dataset import OUTCOMES_FILE, _features, _fps, load_episode_outcomes
    from dataset_builders.direct_episode_writer import DirectEpisodeWriter
    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
    from lerobot_vip.embedding_provenance import encoder_record, write_embedding_record
    from lerobot_vip.encoders import load_video_encoder
    from lerobot_vip.envs.tabletop.tasks import TASKS

    source = load_episode_outcomes(args.play)
    seeds = {o["episode_index"]: o["seed"] for o in source["episodes"]}
    encoder = load_video_encoder(args.encoder)
    image_size = int(
        json.loads((args.play / "meta/info.json").read_text())["features"]["observation.image"]["shape"][0]
    )
    partial = args.out.with_name(args.out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    features = _features(image_size, False, encoder.embedding_dim)
    features[PLAN_KEY] = dict(features["observation.state"])
    writer = DirectEpisodeWriter("local/vip_tabletop_windows", partial, _fps(), features, "vx300s")
    L = args.segment_length
    outcomes = []
    for e, ep in tqdm(read_play_episodes(args.play), total=len(seeds), desc="windows", unit="ep"):
        n_segments = len(ep["action"]) // L
        done = {task: segment_success(task, ep["observation.environment_state"], L) for task in TASKS}
        for s in range(1, n_segments):
            window = slice((s - 1) * L, (s + 1) * L)  # (2L,) frames: reach, then segment s
            columns = {c: ep[c][window] for c in COLUMNS}
            key = encoder.encode(
                ep["observation.image"][s * L : (s + 1) * L], source=f"episode {e} segment {s}"
            )
            columns[OBS_VIDEO_EMBEDDING] = np.repeat(np.asarray(key, np.float32)[None], 2 * L, axis=0)
            # PLAN_KEY: the segment's own states, its first state held over the reach (the value without the reach)
            follow = ep["observation.state"][s * L : (s + 1) * L]
            columns[PLAN_KEY] = np.concatenate([np.repeat(follow[:1], L, axis=0), follow])
            writer.add_episode(columns, "random play")
            outcomes.append(
                {
                    "episode_index": len(outcomes),
                    "seed": seeds[e],
                    "source_episode": e,
                    "segment": s,
                    "success": {task: bool(done[task][s]) for task in TASKS},
                }
            )
    writer.finalize()
    meta = {
        "note": "Evaluation-only labels (per segment, from its own first state); ViP training never reads this file.",
        "variant": source["variant"],
        "behaviour": source["behaviour"],
        "agent_agnostic": False,
        "seeds": source["seeds"],
        "windows_of": str(args.play),
        "base_rates": {t: float(np.mean([o["success"][t] for o in outcomes])) for t in TASKS},
        "episodes": outcomes,
    }
    (partial / OUTCOMES_FILE).write_text(json.dumps(meta, indent=1))
    write_embedding_record(partial, encoder_record(encoder, args.encoder, "observation.image"))
    os.replace(partial, args.out)
    print(f"{len(outcomes)} windows -> {args.out}; base rates {meta['base_rates']}")


if __name__ == "__main__":
    main()
