"""Self-kNN precision of a segment-window library's keys under another encoder, without rebuilding the library.

A windows library (``dataset_builders.build_segment_windows``) keys each window by the embedding of its segment s
alone, f_theta(x^r_{e,s}) over L frames, made by the encoder that embedded the play data. The policy ceiling
(``eval.policy_ceiling``) prints the separability of the keys the library holds; this probe asks the same of
another encoder (e.g. the default one, trained on human videos only) by embedding the same L frames of every
window's segment with it, in the library's row order, and computing ``eval.translation_precision
.library_separability`` (mean pairwise cosine, self-kNN precision per task against the base rate) with the
windows' evaluation-only labels. Nothing is written but the JSON.

    PYTHONPATH=. python -m scripts.window_key_separability --play outputs/play3000_v1 --windows outputs/win3000_v1 \
        --encoder outputs/encoders/vip --json outputs/window_keys_v1.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from dataset_builders.build_play_dataset import load_episode_outcomes
from dataset_builders.build_segment_windows import CAMERA, read_play_episodes
from eval.translation_precision import TASKS, library_separability


def window_keys(play: Path, windows_outcomes: list[dict], encoder, segment_length: int) -> np.ndarray:
    """(W, D) f_theta of each window's segment, in the windows library's row order (checked against each
    window's ``source_episode`` and ``segment``)."""
    if windows_outcomes and "source_episode" not in windows_outcomes[0]:
        sys.exit(
            "The --windows labels name no source episode: pass a library built by "
            "dataset_builders.build_segment_windows, not a play dataset."
        )
    order = {(o["source_episode"], o["segment"]): i for i, o in enumerate(windows_outcomes)}
    keys: list[np.ndarray | None] = [None] * len(order)
    L = segment_length
    episodes = len({o["source_episode"] for o in windows_outcomes})
    for e, episode in tqdm(read_play_episodes(play), total=episodes, desc="window keys", unit="ep"):
        for s in range(1, len(episode["action"]) // L):
            row = order.get((e, s))
            if row is None:
                sys.exit(
                    f"Episode {e} segment {s} of '{play}' is not a window of the library: pass its play data."
                )
            keys[row] = np.asarray(encoder.encode(episode[CAMERA][s * L : (s + 1) * L]), np.float64)
    missing = [i for i, k in enumerate(keys) if k is None]
    if missing:
        sys.exit(
            f"{len(missing)} windows have no segment in '{play}' (first: row {missing[0]}): pass its play data."
        )
    return np.stack(keys)


def window_library_parser(description: str, encoder_help: str) -> argparse.ArgumentParser:
    """The arguments every window-key probe takes: the play data, the windows library, the encoder, --json."""
    p = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--play", type=Path, required=True, help="the play dataset the windows were cut from")
    p.add_argument(
        "--windows", type=Path, required=True, help="the windows library (its labels and row order)"
    )
    p.add_argument("--encoder", required=True, help=encoder_help)
    p.add_argument("--segment-length", type=int, default=20)
    p.add_argument("--json", type=Path, default=None, help="the result as JSON (refused if it exists)")
    return p


def load_window_library(args: argparse.Namespace):
    """(encoder, the windows' labels file, keys (W, D), task -> (W,) bool) for parsed probe arguments; an existing
    --json is refused before any work."""
    if args.json is not None and args.json.exists():
        sys.exit(f"'{args.json}' exists: choose another --json or move it away.")
    from lerobot_vip.encoders import load_video_encoder

    encoder = load_video_encoder(args.encoder)
    labels = load_episode_outcomes(args.windows)
    outcomes = labels["episodes"]
    keys = window_keys(args.play, outcomes, encoder, args.segment_length)
    successes = {t: np.array([bool(o["success"][t]) for o in outcomes]) for t in TASKS}
    return encoder, labels, keys, successes


def write_result(module: str, argv: list[str] | None, path: Path | None, result: dict) -> None:
    """``result`` with the command that made it, as JSON at ``path`` (nothing when None)."""
    if path is None:
        return
    command = f"python -m {module} " + " ".join(argv if argv is not None else sys.argv[1:])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"command": command, **result}, indent=1))


def main(argv: list[str] | None = None) -> None:
    p = window_library_parser(__doc__, "the encoder whose keys are measured")
    p.add_argument("--k", type=int, default=10, help="neighbours of the self-kNN precision")
    args = p.parse_args(argv)
    _, _, keys, successes = load_window_library(args)
    result = library_separability(keys, successes, k=args.k, tasks=TASKS)
    print(f"mean pairwise cosine {result['mean_pairwise_cosine']:.3f} ({len(keys)} windows)")
    for t in TASKS:
        r = result[t]
        print(
            f"  {t:<18} self-kNN {r['precision']:.3f} (base {r['base_rate']:.3f}, {r['positives']} positives)"
        )
    write_result("scripts.window_key_separability", argv, args.json, {"encoder": args.encoder, **result})


if __name__ == "__main__":
    main()
