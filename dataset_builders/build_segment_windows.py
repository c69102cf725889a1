"""A play library of segment windows: each play segment s >= 1, with the segment before it, as an episode of its own.

    python -m dataset_builders.build_segment_windows --play outputs/play --out outputs/play_windows \
        --encoder outputs/encoders/vip
    lerobot-train --dataset.root=outputs/play_windows --policy.type=vip \
        --policy.value_key=observation.segment_state ...

Why (issue 9, docs/policy_ceiling.md "A library of segment windows"): a play episode is three straight segments of
``--segment-length`` steps (home -> k0 -> k1 -> k2, DVD's random keypoints) and a human prompt shows one task. The
push that does a task sits in segment 1 or 2 of a positive episode (rarely 0), so the mean of k positive *episodes'*
plans, what the key/value design hands the policy at precision 1, smears it over two places in time and space.
Here every segment s >= 1 of every play episode becomes a *window* of 2 L frames: segment s - 1, which reaches the
segment's start (from home for s = 1), then segment s itself. Per window:

- ``observation.video_embedding`` (the key f_theta(x^r)): the encoder's embedding of segment s alone, L frames, one
  motion, as a human prompt shows one task;
- ``observation.segment_state`` (``SEGMENT_STATE``), for ``--policy.value_key``: the robot state over segment s,
  with its first state held over the reach. The value v^r read from it is the segment's plan without the reach,
  so the mean of k windows is the mean of k segments aligned in time, and the policy (its clock t / 2L) learns to
  reach a plan's start from wherever it stands, then follow it;
- every other feature (camera, ``observation.state``, actions, ``observation.environment_state``) as recorded.

The evaluation-only labels (``meta/vip_episode_outcomes.json``, never read by training) say what segment s did,
judged from its own first state (``segment_outcomes``); each window also names its source episode and segment.
Zero-shot still holds: the windows are cut at fixed times (the play's segment length), never by a label, and the
encoder is the one that embedded the play data (checked against its ``meta/vip_embedding.json``).

A finished ``--out`` is never overwritten; a killed build leaves ``<out>.partial``, which the next run rebuilds
from the play data (the play dataset itself is only read).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

SEGMENT_STATE = "observation.segment_state"
# the recorded per-frame features a window copies (the camera is decoded from its stored PNG bytes)
STATE_COLUMNS = ["observation.state", "observation.environment_state", "action"]
CAMERA = "observation.image"


def segment_outcomes(env_states: np.ndarray, segment_length: int) -> list[dict[str, bool]]:
    """Per segment of one episode, ``{task: success}`` judged from the segment's own first state.

    Args:
        env_states: (T, 9) the episode's ``observation.environment_state``.
        segment_length: L; segment j covers frames [j L, (j + 1) L) and is judged on them and the frame after.
    close_drawer (an end-state test) counts for a segment only where the drawer was still open when it began.
    """
    from lerobot_vip.envs.tabletop.tasks import DRAWER_CLOSED, achieved_tasks

    out = []
    for start in range(0, len(env_states) - 1, segment_length):
        window = np.asarray(env_states[start : start + segment_length + 1])  # (L + 1, 9)
        done = achieved_tasks(window)
        done["close_drawer"] = done["close_drawer"] and abs(window[0, 7]) >= DRAWER_CLOSED
        out.append({task: bool(success) for task, success in done.items()})  # (numpy bools do not serialise)
    return out


def segment_state(states: np.ndarray, segment: int, segment_length: int) -> np.ndarray:
    """(2 L, S) the ``SEGMENT_STATE`` of window ``segment``: segment's first state held over the reach, then it."""
    L = segment_length
    follow = np.asarray(states[segment * L : (segment + 1) * L])
    return np.concatenate([np.repeat(follow[:1], L, axis=0), follow])


def read_play_episodes(root: Path):
    """Yield (episode_index, {feature: (T, ...)}) in episode order; the camera decoded to (T, H, W, 3) uint8."""
    import cv2
    import pyarrow.parquet as pq

    files = sorted(root.glob("data/*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"No data parquet files under '{root}/data': not a LeRobotDataset root.")
    for file in files:
        table = pq.read_table(file, columns=["episode_index", "frame_index", CAMERA, *STATE_COLUMNS])
        episodes = table.column("episode_index").to_numpy()
        frames = table.column("frame_index").to_numpy()
        for e in np.unique(episodes):
            rows = np.flatnonzero(episodes == e)
            episode = table.take(rows[np.argsort(frames[rows])])
            out = {c: np.stack(episode.column(c).to_numpy(zero_copy_only=False)) for c in STATE_COLUMNS}
            out[CAMERA] = np.stack(
                [
                    cv2.imdecode(np.frombuffer(image["bytes"], np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
                    for image in episode.column(CAMERA).to_pylist()
                ]
            )
            yield int(e), out


def check_play_dataset(play: Path, encoder_path: str | None) -> tuple[dict, dict, str, str | None]:
    """(info.json, outcomes, encoder source, the embedding encoder's fingerprint or None) of a play dataset this
    builder can cut, or a SystemExit naming the fix."""
    from dataset_builders.build_play_dataset import load_episode_outcomes
    from lerobot_vip.embedding_provenance import read_embedding_record

    info_path = play / "meta/info.json"
    if not info_path.is_file():
        sys.exit(
            f"'{play}' is not a LeRobotDataset root (no meta/info.json): pass a play dataset from build_play_dataset."
        )
    info = json.loads(info_path.read_text())
    if info["features"].get(CAMERA, {}).get("dtype") != "image":
        sys.exit(
            f"'{play}' stores '{CAMERA}' as {info['features'].get(CAMERA, {}).get('dtype')!r}; this builder reads image "
            "features (build the play data without --videos)."
        )
    try:
        outcomes = load_episode_outcomes(play)
    except FileNotFoundError as err:
        sys.exit(str(err))
    record = read_embedding_record(play)
    source = encoder_path or (record or {}).get("encoder", {}).get("source")
    if not source:
        sys.exit(
            f"'{play}' records no encoder (meta/vip_embedding.json): pass --encoder, the one that embedded it."
        )
    return info, outcomes, str(source), (record or {}).get("encoder", {}).get("fingerprint")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "--play", type=Path, required=True, help="a play dataset from build_play_dataset (image features)"
    )
    p.add_argument("--out", type=Path, required=True, help="the windows dataset to write (must not exist)")
    p.add_argument(
        "--encoder",
        default=None,
        help="the encoder that embedded --play (default: the one its meta/vip_embedding.json names)",
    )
    p.add_argument(
        "--segment-length", type=int, default=20, help="steps per play segment (DVD and the paper: 20)"
    )
    p.add_argument("--repo-id", default="local/vip_tabletop_windows")
    args = p.parse_args(argv)
    if args.out.exists():
        sys.exit(
            f"'{args.out}' exists: remove it or choose another --out (a finished dataset is never overwritten)."
        )
    if args.segment_length < 1:
        sys.exit(f"--segment-length {args.segment_length}: use a positive number of steps.")
    info, source, encoder_path, fingerprint = check_play_dataset(args.play, args.encoder)
    os.environ.setdefault("MUJOCO_GL", "egl")

    from dataset_builders.build_play_dataset import OUTCOMES_FILE, _features, _fps, _task
    from dataset_builders.direct_episode_writer import DirectEpisodeWriter
    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
    from lerobot_vip.embedding_provenance import check_encoder, encoder_record, write_embedding_record
    from lerobot_vip.encoders import load_video_encoder

    encoder = load_video_encoder(encoder_path)
    check_encoder(fingerprint, encoder, encoder_path, f"'{args.play}'")
    L = args.segment_length
    features = _features(int(info["features"][CAMERA]["shape"][0]), False, encoder.embedding_dim)
    features[SEGMENT_STATE] = dict(features["observation.state"])  # the same (4,) ee x, y, z and gripper
    partial = args.out.with_name(args.out.name + ".partial")
    if partial.exists():  # a killed build: its windows are rebuilt from the play data, which it never changed
        print(f"Rebuilding '{partial}' left by an interrupted build.")
        shutil.rmtree(partial)
    seeds = {o["episode_index"]: o["seed"] for o in source["episodes"]}
    started = time.perf_counter()
    writer = DirectEpisodeWriter(args.repo_id, partial, _fps(), features, robot_type="vx300s")
    outcomes = []
    for e, episode in tqdm(
        read_play_episodes(args.play), total=len(seeds), desc="segment windows", unit="ep"
    ):
        T = len(episode["action"])
        if T % L or T < 2 * L:
            writer.finalize()
            sys.exit(
                f"Episode {e} of '{args.play}' has {T} frames, not a multiple of --segment-length {L} with two "
                "segments or more: pass the play's segment length."
            )
        done = segment_outcomes(episode["observation.environment_state"], L)
        for s in range(1, T // L):
            window = slice((s - 1) * L, (s + 1) * L)  # (2 L,) frames: the reach, then segment s
            columns = {c: episode[c][window] for c in (CAMERA, *STATE_COLUMNS)}
            key = encoder.encode(episode[CAMERA][s * L : (s + 1) * L], source=f"episode {e} segment {s}")
            columns[OBS_VIDEO_EMBEDDING] = np.repeat(np.asarray(key, np.float32)[None], 2 * L, axis=0)
            columns[SEGMENT_STATE] = segment_state(episode["observation.state"], s, L)
            writer.add_episode(columns, _task(source.get("behaviour", "random")))
            outcomes.append(
                {
                    "episode_index": len(outcomes),
                    "seed": seeds.get(e),
                    "source_episode": e,
                    "segment": s,
                    "success": done[s],
                }
            )
    writer.finalize()
    tasks = list(outcomes[0]["success"])
    meta = {
        "note": "Evaluation-only labels (what each window's segment did, from its own first state); ViP training "
        "never reads this file.",
        "variant": source["variant"],
        "behaviour": source.get("behaviour", "random"),
        "agent_agnostic": bool(source.get("agent_agnostic", False)),
        "seeds": source["seeds"],
        "windows_of": str(args.play),
        "segment_length": L,
        "base_rates": {t: float(np.mean([o["success"][t] for o in outcomes])) for t in tasks},
        "episodes": outcomes,
    }
    (partial / OUTCOMES_FILE).write_text(json.dumps(meta, indent=1))
    write_embedding_record(partial, encoder_record(encoder, encoder_path, CAMERA))
    os.replace(partial, args.out)
    rates = ", ".join(f"{t} {100 * r:.1f}%" for t, r in meta["base_rates"].items())
    print(
        f"{len(outcomes)} windows of {2 * L} frames from {len(seeds)} play episodes -> {args.out} in "
        f"{time.perf_counter() - started:.0f} s; segment base rates: {rates}"
    )


if __name__ == "__main__":
    main()
