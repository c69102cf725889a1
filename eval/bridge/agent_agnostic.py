"""The bridge issue, item 3: agent-agnostic video, the manipulator removed from the frames in both domains.

    python -m eval.bridge.agent_agnostic --seeds 0 1 --variants 1 2 3 4
    python -m eval.bridge.agent_agnostic --merge   # -> docs/results/translation_precision_agent_agnostic.json
    python -m eval.bridge.agent_agnostic --framing robot_scale ...  # + training clips framed at the robot's scale

A named variant (``agent_agnostic``), reported beside the paper's setting, never in its place. Everything but
the pixels is the paper setting of docs/results/translation_precision.json: the e5 recipe (conv3d on
differences + the change frame, 14 epochs, wild human clips only, ``camera_before_after.train_e5_recipe``),
the same clip seeds, the same 10 held-out wild prompts and 10 workspace prompts per task, the same 1000
random-play episodes (seeds 0-999) per variant, k = 1%. The variant renders every one of them without its
manipulator (``lerobot_vip.agent_agnostic``): the human clips the encoder trains on and the prompts without
the hand and forearm (``ClipRequest(agent_agnostic=True)``; the same simulation), the robot library without
the arm (``TableTopEnv.render_agent_agnostic``). The caches (suffix ``_aa``) come from

    python -m eval.bridge.cache_human_clips train 100 0 --agent-agnostic      # and validation 12 300000,
    python -m eval.bridge.cache_human_clips prompts_wild 10 500000 --agent-agnostic
    python -m eval.bridge.cache_workspace_clips prompts_workspace 10 700000 --paper-tasks --variant V --agent-agnostic
    python -m eval.bridge.cache_play_library V 1000 0 --agent-agnostic

Each (seed, variant) run measures both settings in the same process, the paper's (the e5 encoder of
``camera_before_after`` on the usual frames) as the control and the variant's (its own encoder on agent-agnostic
frames), with the ViP (SupCon) and DVD-style similarities, and the library's self-kNN precision and mean
pairwise cosine under each ViP embedding. Runs are files under ``outputs/exp/agent_agnostic/``, skipped when
present, so a killed sweep resumes.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import torch

torch.set_num_threads(1)

from eval.bridge.camera_before_after import CACHE, train_e5_recipe
from eval.bridge.temporal_focus import encoder_dir, merge, paper_setting_prompts, print_table
from eval.translation_precision import (
    build_play_library,
    evaluate,
    library_separability,
    load_similarities,
)
from lerobot_vip.envs.tabletop.scene import SCENE_VERSION

SIMILARITIES = ("vip", "dvd")


@dataclass(frozen=True)
class Variant:
    """One named setting measured beside the paper's in the same runs: its training clips, its frames, and where
    its runs and results go (``eval.bridge.clip_count`` defines another)."""

    setting: str
    cache_suffix: str  # of the training and validation clip caches (cache_human_clips)
    runs: Path
    results: Path
    train_cache: str = "train_n100_s0"  # the training clips' cache stem (before the suffix)
    extra_train_caches: tuple[str, ...] = ()  # more training clips' cache stems (before the suffix)
    agent_agnostic: bool = True  # prompts and library without the manipulator
    encoder_name: str = "enc_e5_aa"  # runs/<encoder_name>_s<seed>
    extra_args: tuple[str, ...] = ()  # train_encoder flags beside the e5 recipe's
    description: str = ""  # the results file's description (default: the agent-agnostic one)
    module: str = "eval.bridge.agent_agnostic"  # the command recorded in the results file


VARIANTS = {
    "close": Variant(
        "agent_agnostic", "_aa", Path("outputs/exp/agent_agnostic"),
        Path("docs/results/translation_precision_agent_agnostic.json"),
    ),
    # + the bridge's item 1: half the training clips framed wide, objects at the robot camera's pixel sizes
    # (cache_human_clips --robot-scale; the prompts stay the held-out close-up wild clips)
    "robot_scale": Variant(
        "agent_agnostic+robot_scale", "_rs_aa", Path("outputs/exp/agent_agnostic_robot_scale"),
        Path("docs/results/translation_precision_agent_agnostic_robot_scale.json"),
    ),
    # + the named workspace_clips variant (camera_before_after's e7): 720 hand-free human clips filmed in the
    # robot's workspace by the training hands join the wild ones (cache_workspace_clips train_workspace 120 800000
    # --agent-agnostic); the two named variants together
    "workspace_clips": Variant(
        "agent_agnostic+workspace_clips", "_aa", Path("outputs/exp/agent_agnostic_workspace_clips"),
        Path("docs/results/translation_precision_agent_agnostic_workspace_clips.json"),
        extra_train_caches=(f"train_workspace_n120_s800000_scene{SCENE_VERSION}",), encoder_name="enc_e7_aa",
        extra_args=("--include-workspace-train",),
        description="Agent-agnostic video with workspace clips (issue 10, items 3 and 1; two named variants "
        "together, not the paper setting): translation precision at k = 1% (top-10 of 1000 random-play episodes, "
        "seeds 0-999) of the e7 recipe (e5 + 720 human clips filmed in the robot's workspace by the training "
        "hands) trained on frames without the hand, prompts and library without the manipulator, beside the "
        "paper setting measured in the same runs; mean over encoder training seeds. self_knn: per run, setting "
        "and task, the share of a positive's 10 nearest other library episodes that are positive, and the "
        "library's mean pairwise cosine.",
    ),
}  # fmt: skip
SETTING = VARIANTS["close"].setting
RUNS, RESULTS = VARIANTS["close"].runs, VARIANTS["close"].results


def agent_agnostic_encoder(seed: int, variant: Variant = VARIANTS["close"]) -> Path:
    """The e5 recipe trained on the agent-agnostic human clips (no hand in any frame)."""
    return train_e5_recipe(
        variant.runs / f"{variant.encoder_name}_s{seed}",
        [
            f"{CACHE}/{stem}{variant.cache_suffix}.npz"
            for stem in (variant.train_cache, *variant.extra_train_caches)
        ],
        f"{CACHE}/validation_n12_s300000{variant.cache_suffix}.npz",
        seed,
        list(variant.extra_args),
        tag=variant.setting,
    )


def run(seed: int, variant: int, episodes: int, named: Variant = VARIANTS["close"]) -> Path:
    path = named.runs / f"e5_s{seed}_v{variant}.json"
    if path.is_file():
        print(f"{path} exists: skipped", flush=True)
        return path
    start = time.time()
    results, self_knn = {}, {}
    hand_free = named.agent_agnostic
    for setting, enc, prompts, aa in (
        ("paper", encoder_dir(seed), paper_setting_prompts(variant), False),
        (named.setting, agent_agnostic_encoder(seed, named), paper_setting_prompts(variant, "_aa" * hand_free),
         hand_free),
    ):  # fmt: skip
        sims = load_similarities(enc, list(SIMILARITIES))
        library = build_play_library(variant, episodes, 0, (96, 96), agent_agnostic=aa)
        library.name = f"env{variant}"
        for sim, cells in evaluate(sims, [library], list(prompts), progress=False).items():
            results[f"{setting}/{sim}"] = cells
        self_knn[setting] = library_separability(sims[0].embed(library.videos), library.successes)
        print(f"[s{seed} v{variant}] {setting} done ({time.time() - start:.0f} s)", flush=True)
    named.runs.mkdir(parents=True, exist_ok=True)
    record = {
        "seed": seed,
        "variant": variant,
        "results": results,
        "self_knn": self_knn,
        "seconds": time.time() - start,
    }
    path.write_text(json.dumps(record, indent=1))
    return path


def merge_runs(argv: list[str] | None, named: Variant = VARIANTS["close"]) -> dict:
    """The runs -> cells in translation_precision.json's layout (``setting`` paper or agent_agnostic), with
    the self-kNN precision of each setting's library per run."""
    out = merge(
        argv,
        runs=named.runs,
        results=named.results,
        setting_of=lambda sim: sim.split("/")[0],
        description=named.description
        or "Agent-agnostic video (issue 10, item 3; a named variant): translation precision at k = 1% "
        "(top-10 of 1000 random-play episodes, seeds 0-999) with the manipulator removed from every frame in "
        "both domains (human clips for training, prompts, robot library), beside the paper setting measured in "
        "the same runs; e5 recipe, wild human clips only; mean over encoder training seeds. self_knn: per run, "
        "setting and task, the share of a positive's 10 nearest other library episodes that are positive, and "
        "the library's mean pairwise cosine, under that setting's ViP embedding."
        + (
            " Setting agent_agnostic+robot_scale: the same, with half the human training clips framed wide "
            "(objects at 12-40% of the frame height, the TableTop camera's pixel sizes; the prompts unchanged)."
            if named is VARIANTS["robot_scale"]
            else ""
        ),
        module=named.module,
    )
    for cell in out["cells"]:
        cell["similarity"] = cell["similarity"].split("/")[1]
    out["self_knn"] = {
        f"s{r['seed']}_v{r['variant']}": r["self_knn"]
        for r in (json.loads(p.read_text()) for p in sorted(named.runs.glob("e5_s*_v*.json")))
    }
    named.results.write_text(json.dumps(out, indent=1))
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--setting", "--framing", dest="framing", choices=sorted(VARIANTS), default="close",
        help="the variant's training clips: close (the wild clips' framing), robot_scale (half framed at the "
        "robot camera's scale), workspace_clips (+ workspace clips)",
    )  # fmt: skip
    args = sweep_arguments(parser).parse_args(argv)
    sweep(args, argv, VARIANTS[args.framing])


def sweep_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """--seeds (encoder training seeds), --variants, --episodes (library size), --merge."""
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--variants", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--merge", action="store_true", help="only merge the runs into the results file")
    return parser


def sweep(args: argparse.Namespace, argv: list[str] | None, named: Variant) -> None:
    """Every (seed, variant) run not yet on disk (unless ``args.merge``), merged, printed per setting."""
    if not args.merge:
        for seed in args.seeds:
            for variant in args.variants:
                run(seed, variant, args.episodes, named)
    out = merge_runs(argv, named)
    for setting in ("paper", named.setting):
        print(f"\n{setting}")
        print_table({"cells": [c for c in out["cells"] if c["setting"] == setting]})


if __name__ == "__main__":
    main()
