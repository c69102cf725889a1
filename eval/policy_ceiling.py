"""The policy ceiling (issue 9): how well ViP acts when it is handed embeddings of episodes that do the task.

    python -m eval.policy_ceiling --checkpoint outputs/demo/train/checkpoints/last/pretrained_model \
        --dataset outputs/demo/play --episodes 20 --json outputs/policy_ceiling.json

Several checkpoints (training seeds, or variants: each is evaluated in its play dataset's variant) give one
table with the spread over checkpoints.

Success multiplies two factors: the translation precision of retrieval (``eval/translation_precision.py``)
and what the policy does with what retrieval hands it. This measures the second, through LeRobot's own
rollout (``lerobot.scripts.lerobot_eval.eval_policy``, the checkpoint's saved pre/post-processors), with
the retrieved library episodes fixed per condition instead of found from a prompt. The checkpoint's own
preprocessor turns those episodes into the conditioning, exactly as after retrieval: the mean of their
embeddings (the paper's design), or for the key/value design also their aggregated value
(``lerobot_vip/episode_values.py``):

- ``oracle_k``: k library episodes that do the task (retrieval at translation precision 1; k is the
  checkpoint's ``knn_k`` on its library);
- ``oracle_1``: one such episode (the paper: "select a robot demonstration that solves the target task");
- ``oracle_scene_<m>``: per evaluation episode, the m episodes that do the task and started from the scene
  nearest (pixel L2 of the first camera frame) the one the episode starts from: a plan made where the
  objects stood where they stand now;
- ``random``: k random library episodes (the paper's ViP (Random) row);
- ``library_mean``: the whole library (what retrieval at chance tends to);
- ``sweep_p<p>``: k episodes of which round(p k) do the task and the rest do not, for p in ``--sweep`` (default
  0, 0.25, 0.5, 0.75, 1; ``--no-sweep`` for none): success(p), the precision retrieval must reach.

Which episodes do a task comes from the play dataset's ``meta/vip_episode_outcomes.json`` (evaluation-only
labels, read here and nowhere in training). Each condition draws ``--draws`` conditioning vectors (rng
``--draw-seed``), and the episodes are spread evenly over them; evaluation seeds are ``--seed`` +
0..episodes-1 for every condition, so conditions differ only by the episodes handed over. The robot side's
separability (mean pairwise cosine, self-kNN precision per task) is printed with the results.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eval.provenance import provenance, write_result
from eval.rollouts import SavedPolicy
from eval.translation_precision import library_separability
from lerobot_vip.episode_values import BY_DIMS_AGGREGATES, RUN_UP_PROGRESS, VALUE_AGGREGATES

PAPER_TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
BASE_CONDITIONS = ("oracle_k", "oracle_1", "random", "library_mean")
DEFAULT_SWEEP = (0.0, 0.25, 0.5, 0.75, 1.0)
EVAL_SEED = 3_000_000
# oracle_scene_<m>: per evaluation episode, the m library episodes that do the task and started from the
# scene nearest the episode's own first frame (the question: does the policy follow a plan made where the
# objects stood where they stand now?)
SCENE_PREFIX = "oracle_scene_"


class ConditionError(ValueError):
    """A condition the library cannot serve (too few positives or negatives)."""


def condition_rows(
    condition: str,
    task: str,
    positives: np.ndarray,
    k: int,
    draws: int,
    rng: np.random.Generator,
    library_name: str = "library",
) -> list[np.ndarray]:
    """The library rows each draw of ``condition`` hands the policy for ``task``, as retrieval would: the
    preprocessor turns them into its conditioning (the mean embedding; for the key/value design also the
    aggregated value; ``ViPPromptRetrievalStep.conditioning_for_rows``).

    Args:
        positives: (N,) bool over the library's rows, the episodes that do ``task``.
        k: neighbours retrieved (the checkpoint's rule on N).
    """
    n = len(positives)
    pos, neg = np.flatnonzero(positives), np.flatnonzero(~positives)

    def need(count: int, have: np.ndarray, what: str) -> None:
        if count > len(have):
            raise ConditionError(
                f"Condition '{condition}' for task '{task}' needs {count} {what} episodes of library "
                f"'{library_name}', which has {len(pos)} positives and {len(neg)} negatives out of {n}. "
                "Use a larger play library, a smaller k (--k) or drop this condition."
            )

    if condition == "library_mean":
        return [np.arange(n)]
    if condition == "random":
        return [rng.choice(n, size=k, replace=False) for _ in range(draws)]
    if condition == "oracle_1":
        need(1, pos, "positive")
        return [rng.choice(pos, size=1) for _ in range(draws)]
    if condition == "oracle_k":
        need(k, pos, "positive")
        return [rng.choice(pos, size=k, replace=False) for _ in range(draws)]
    if condition.startswith("sweep_p"):
        p = float(condition.removeprefix("sweep_p"))
        n_pos = int(round(p * k))
        need(n_pos, pos, "positive")
        need(k - n_pos, neg, "negative")
        return [
            np.concatenate(
                [rng.choice(pos, size=n_pos, replace=False), rng.choice(neg, size=k - n_pos, replace=False)]
            )
            for _ in range(draws)
        ]
    raise ValueError(
        f"Unknown condition {condition!r}: use {BASE_CONDITIONS}, sweep_p<fraction> or {SCENE_PREFIX}<m>."
    )


def library_outcomes(dataset: Path, episode_index: torch.Tensor) -> dict[str, np.ndarray]:
    """task -> (N,) bool aligned with the library's rows, from the play dataset's outcomes file."""
    from dataset_builders.build_play_dataset import load_episode_outcomes

    outcomes = load_episode_outcomes(dataset)
    by_episode = {int(o["episode_index"]): o["success"] for o in outcomes["episodes"]}
    library_episodes = [int(e) for e in episode_index]
    if sorted(library_episodes) != sorted(by_episode):
        raise ValueError(
            f"The checkpoint's embedding library holds {len(library_episodes)} episodes "
            f"({min(library_episodes)}..{max(library_episodes)}), but the dataset '{dataset}' labels "
            f"{len(by_episode)} ({min(by_episode)}..{max(by_episode)}): pass the play dataset the checkpoint "
            "was trained on (--dataset)."
        )
    tasks = next(iter(by_episode.values())).keys()
    return {t: np.array([bool(by_episode[e][t]) for e in library_episodes]) for t in tasks}


def library_first_frames(dataset: Path, episode_index: torch.Tensor, camera_key: str) -> np.ndarray:
    """(N, H, W, 3) uint8: the first camera frame of each library episode (its scene before the robot moves),
    in the library's row order, read from the play dataset's parquet files."""
    import io

    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    from PIL import Image

    frames: dict[int, np.ndarray] = {}
    for path in sorted(Path(dataset).glob("data/*/*.parquet")):
        table = pq.read_table(path, columns=[camera_key, "episode_index", "frame_index"])
        table = table.filter(pc.equal(table["frame_index"], 0))
        for episode, image in zip(
            table["episode_index"].to_pylist(), table[camera_key].to_pylist(), strict=True
        ):
            frames[int(episode)] = np.asarray(Image.open(io.BytesIO(image["bytes"])).convert("RGB"))
    missing = [int(e) for e in episode_index if int(e) not in frames]
    if missing:
        raise ValueError(f"The dataset '{dataset}' has no first frame for library episodes {missing[:5]}.")
    return np.stack([frames[int(e)] for e in episode_index])


def evaluation_first_frame(task: str, variant: int, seed: int, image_size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8: the camera frame evaluation episode ``seed`` starts from (the env's seeded reset,
    as LeRobot's rollout does it)."""
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

    env = TableTopEnv(task=task, variant=variant, image_size=image_size)
    try:
        observation, _ = env.reset(seed=seed)
        return np.asarray(observation["pixels"])
    finally:
        env.close()


def scene_nearest_rows(first_frame: np.ndarray, candidate_frames: np.ndarray, candidates: np.ndarray, m: int):
    """The ``m`` candidate rows whose first frame is nearest (L2 over pixels) to ``first_frame``: the library
    episodes that started from the most similar scene (object placement), ties by row."""
    diff = candidate_frames.astype(np.float32) - first_frame.astype(np.float32)[None]
    distance = np.sqrt((diff.reshape(len(candidates), -1) ** 2).sum(axis=1))  # (len(candidates),)
    return candidates[np.argsort(distance, kind="stable")[:m]]


def attach_value_statistics(library, config, dataset: Path) -> None:
    """A checkpoint saved before its library kept the values' standardisation: recompute it from the training
    dataset (the values ``config`` reads), refused by the library unless they are the values it holds."""
    from lerobot_vip.episode_values import episode_values_from_dataset_root

    episodes, raw = episode_values_from_dataset_root(
        dataset,
        config.value_representation,
        config.value_points,
        config.value_key,
        tuple(config.occupancy_grid),
    )
    if not torch.equal(episodes.long(), library.episode_index):
        raise ValueError(
            f"The dataset '{dataset}' holds other episodes than the checkpoint's library: pass its training dataset."
        )
    library.attach_value_statistics(raw, where=f"'{dataset}'")


def ensure_runup_statistics(library, config, dataset: Path) -> None:
    """What ``--value-runup`` needs: the library's value statistics, recomputed from ``dataset`` for a checkpoint
    saved before they were kept (``attach_value_statistics``); nothing to do without a run-up or with them."""
    if config.value_runup and library.value_mean is None:
        attach_value_statistics(library, config, dataset)


def evaluate_checkpoint(
    checkpoint: Path,
    dataset: Path,
    variant: int,
    tasks: tuple[str, ...],
    conditions: list[str],
    episodes: int,
    draws: int,
    seed: int = EVAL_SEED,
    draw_seed: int = 0,
    k: int | None = None,
    value_aggregate: str | None = None,
    value_guidance: float | None = None,
    action_repeat: int | None = None,
    hold_after_plan: bool | None = None,
    value_median_dims: tuple[int, ...] | None = None,
    value_runup: float | None = None,
    value_runup_progress: str | None = None,
) -> dict[str, Any]:
    """Success per task and condition for one checkpoint (see the module docstring)."""
    from lerobot_vip.embedding_library import KnnK
    from lerobot_vip.episode_values import check_value_guidance

    if value_guidance is not None:
        check_value_guidance(value_guidance, "eval.policy_ceiling --value-guidance: ViPConfig")
    if action_repeat is not None and action_repeat < 1:
        raise ValueError(
            f"eval.policy_ceiling --action-repeat must be >= 1 (1 = every step), got {action_repeat}."
        )
    overrides = {
        name: v
        for name, v in (
            ("value_aggregate", value_aggregate),
            ("value_guidance", value_guidance),
            ("action_repeat", action_repeat),
            ("hold_after_plan", hold_after_plan),
            ("value_median_dims", None if value_median_dims is None else tuple(value_median_dims)),
            ("value_runup", value_runup),
            ("value_runup_progress", value_runup_progress),
        )
        if v is not None
    }
    if value_runup is not None and not value_runup >= 0:
        raise ValueError(
            f"eval.policy_ceiling --value-runup must be >= 0 (metres; 0 = off), got {value_runup}."
        )
    saved = SavedPolicy(checkpoint, overrides)
    config, retrieval = saved.config, saved.retrieval
    if retrieval is None:
        raise ValueError(
            f"'{checkpoint}' is a {config.type} policy: the policy ceiling needs a ViP checkpoint."
        )
    library = retrieval.library
    successes = library_outcomes(dataset, library.episode_index)
    ensure_runup_statistics(library, config, dataset)
    k = int(k) if k else KnnK.parse(config.knn_k).resolve(len(library))
    rng = np.random.default_rng(draw_seed)

    first_frames = None  # loaded once, by the first scene-aware condition
    cells = []
    for task in tasks:
        for condition in conditions:
            results = []
            start = time.time()
            if condition.startswith(SCENE_PREFIX):
                # per episode: the m positives whose first frame is nearest this episode's own first frame
                m = int(condition.removeprefix(SCENE_PREFIX))
                positives = np.flatnonzero(successes[task])
                if not 1 <= m <= len(positives):
                    raise ConditionError(
                        f"Condition '{condition}' for task '{task}' needs {m} positive episodes of library "
                        f"'{dataset}', which has {len(positives)} out of {len(successes[task])}. Use a larger "
                        "play library or a smaller m."
                    )
                if first_frames is None:
                    first_frames = library_first_frames(dataset, library.episode_index, "observation.image")
                for i in range(episodes):
                    frame = evaluation_first_frame(task, variant, seed + i, saved.image_size())
                    rows = scene_nearest_rows(frame, first_frames[positives], positives, m)
                    conditioning = retrieval.conditioning_for_rows(torch.as_tensor(rows))
                    results += saved.rollout(task, variant, 1, seed + i, conditioning)["successes"]
                draws_rows = [None] * episodes
            else:
                draws_rows = condition_rows(
                    condition, task, successes[task], k, draws, rng, library_name=str(dataset)
                )
                per_draw = np.array_split(np.arange(episodes), len(draws_rows))
                for rows, episode_ids in zip(draws_rows, per_draw, strict=True):
                    if len(episode_ids) == 0:
                        continue
                    conditioning = retrieval.conditioning_for_rows(torch.as_tensor(rows))
                    results += saved.rollout(
                        task, variant, len(episode_ids), seed + int(episode_ids[0]), conditioning
                    )["successes"]
            cells.append(
                {
                    "variant": variant,
                    "task": task,
                    "condition": condition,
                    "design": config.design,
                    "value_aggregate": config.value_aggregate if config.design == "key_value" else None,
                    "value_guidance": config.value_guidance if config.design == "key_value" else None,
                    "value_median_dims": list(config.value_median_dims)
                    if config.design == "key_value" and config.value_aggregate in BY_DIMS_AGGREGATES
                    else None,
                    "time_input": config.time_input,
                    "action_repeat": config.action_repeat,
                    "hold_after_plan": config.hold_after_plan,
                    "value_runup": config.value_runup if config.design == "key_value" else None,
                    "value_runup_progress": config.value_runup_progress if config.value_runup else None,
                    "success": float(np.mean(results)),
                    "episodes": len(results),
                    "eval_seeds": f"{seed}..{seed + episodes - 1}",
                    "draws": len(draws_rows),
                    "k": k,
                    "library_size": len(library),
                    "library_positives": int(successes[task].sum()),
                    "library_base_rate": float(successes[task].mean()),
                    "seconds": time.time() - start,
                }
            )
            print(
                f"  env{variant} {task:<18} {condition:<13} {100 * cells[-1]['success']:5.1f}% "
                f"({len(results)} episodes, {len(draws_rows)} draws, {cells[-1]['seconds']:.0f} s)",
                flush=True,
            )
    saved.close()
    return {
        "checkpoint": str(checkpoint),
        "dataset": str(dataset),
        "cells": cells,
        "separability": library_separability(
            library.embeddings.numpy(), successes, k=min(10, len(library) - 1), tasks=tasks
        ),
    }


def aggregate(runs: list[dict]) -> list[dict]:
    """Cells of several checkpoints (training seeds) -> mean and spread per (variant, task, condition)."""
    groups: dict[tuple, list[dict]] = {}
    for run in runs:
        for c in run["cells"]:
            groups.setdefault((c["variant"], c["task"], c["condition"], c["design"]), []).append(c)
    out = []
    for (variant, task, condition, design), cells in groups.items():
        values = [c["success"] for c in cells]
        n = int(sum(c["episodes"] for c in cells))
        pooled = float(np.average(values, weights=[c["episodes"] for c in cells]))
        out.append(
            {
                "variant": variant,
                "task": task,
                "condition": condition,
                "design": design,
                "success": float(np.mean(values)),
                "success_std_over_checkpoints": float(np.std(values)),
                "success_per_checkpoint": values,
                # binomial standard error of the pooled rate: the spread a rerun on other seeds would show
                "success_binomial_se": float(np.sqrt(pooled * (1 - pooled) / n)) if n else float("nan"),
                "episodes": n,
                "checkpoints": len(cells),
                "seeds": cells[0]["eval_seeds"],
                "base_rate": cells[0]["library_base_rate"],
                "k": cells[0]["k"],
            }
        )
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, nargs="+", required=True, help="one per training seed")
    p.add_argument("--dataset", type=Path, nargs="+", required=True, help="each checkpoint's play dataset")
    p.add_argument(
        "--variant",
        type=int,
        default=None,
        help="check: default = each dataset's own variant (its outcomes file)",
    )
    p.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS))
    p.add_argument("--conditions", nargs="+", default=list(BASE_CONDITIONS))
    sweep = p.add_mutually_exclusive_group()
    sweep.add_argument(
        "--sweep", type=float, nargs="+", default=list(DEFAULT_SWEEP), help="precisions p (default: 0 .. 1)"
    )
    sweep.add_argument("--no-sweep", action="store_true", help="no precision sweep, only --conditions")
    p.add_argument("--episodes", type=int, default=20, help="per cell and checkpoint")
    p.add_argument("--draws", type=int, default=4, help="conditioning vectors per condition")
    p.add_argument("--seed", type=int, default=EVAL_SEED, help="first evaluation seed")
    p.add_argument("--k", type=int, default=None, help="override the checkpoint's knn_k")
    p.add_argument(
        "--value-aggregate", choices=VALUE_AGGREGATES, default=None, help="override (key/value design)"
    )
    p.add_argument(
        "--value-guidance",
        type=float,
        default=None,
        help="override: g of mu + g (value - mu) (key/value design)",
    )
    p.add_argument(
        "--action-repeat",
        type=int,
        default=None,
        help="override: hold each action for this many steps (ViPConfig.action_repeat; inference only)",
    )
    p.add_argument(
        "--hold-after-plan",
        action="store_true",
        default=None,
        help="override: zero motion once the clock passes the training horizon (ViPConfig.hold_after_plan; "
        "inference only)",
    )
    p.add_argument(
        "--value-median-dims",
        type=int,
        nargs="+",
        default=None,
        help="override: the state dimensions that take the median under --value-aggregate median, the rest the "
        "mean (ViPConfig.value_median_dims; default 0 1 2; 0 1 2 3 = every number)",
    )
    p.add_argument(
        "--value-runup",
        type=float,
        default=None,
        help="override: the aggregated plan's start moved this far back along its direction (metres; "
        "ViPConfig.value_runup; inference only)",
    )
    p.add_argument(
        "--value-runup-progress",
        choices=RUN_UP_PROGRESS,
        default=None,
        help="override: how far each plan point moves back under --value-runup, by its progress in time after "
        "the held start or by its projection on the plan's direction (ViPConfig.value_runup_progress)",
    )
    p.add_argument("--json", type=Path, default=None)
    return p


def requested_conditions(args: argparse.Namespace) -> list[str]:
    """``--conditions`` plus one ``sweep_p<p>`` per ``--sweep`` precision (none with ``--no-sweep``)."""
    return args.conditions + ([] if args.no_sweep else [f"sweep_p{p:g}" for p in args.sweep])


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if len(args.dataset) not in (1, len(args.checkpoint)):
        sys.exit("--dataset: give one dataset, or one per checkpoint")
    datasets = args.dataset * len(args.checkpoint) if len(args.dataset) == 1 else args.dataset
    conditions = requested_conditions(args)
    runs = []
    from dataset_builders.build_play_dataset import load_episode_outcomes

    for ckpt, ds in zip(args.checkpoint, datasets, strict=True):
        variant = int(load_episode_outcomes(ds)["variant"])
        if args.variant is not None and args.variant != variant:
            sys.exit(
                f"--variant {args.variant}, but the play dataset '{ds}' was recorded in variant {variant}: the policy "
                "is evaluated in its library's variant (drop --variant, or pass that variant's dataset)."
            )
        print(f"{ckpt} (variant {variant}, {args.episodes} episodes per cell)", flush=True)
        runs.append(
            evaluate_checkpoint(ckpt, ds, variant, tuple(args.tasks), conditions, args.episodes, args.draws,
                                seed=args.seed, k=args.k, value_aggregate=args.value_aggregate,
                                value_guidance=args.value_guidance, action_repeat=args.action_repeat,
                                hold_after_plan=args.hold_after_plan, value_runup=args.value_runup,
                                value_runup_progress=args.value_runup_progress,
                                value_median_dims=args.value_median_dims)
        )  # fmt: skip
        sep = runs[-1]["separability"]
        print(
            f"  library: mean pairwise cosine {sep['mean_pairwise_cosine']:.3f}; self-kNN precision (k={sep['k']}) "
            + ", ".join(f"{t} {sep[t]['precision']:.2f} (base {sep[t]['base_rate']:.2f})" for t in args.tasks)
        )
    cells = aggregate(runs)
    print(
        "\nvariant | task | condition | success (binomial s.e.; spread over checkpoints) | episodes | library base rate"
    )
    for c in cells:
        spread = (
            f"; +-{100 * c['success_std_over_checkpoints']:.1f} over {c['checkpoints']}"
            if c["checkpoints"] > 1
            else ""
        )
        print(
            f"{c['variant']} | {c['task']} | {c['condition']} | {100 * c['success']:.1f}% "
            f"(se {100 * c['success_binomial_se']:.1f}{spread}) | {c['episodes']} | {100 * c['base_rate']:.1f}%"
        )
    if args.json:
        write_result(args.json, {**provenance("eval.policy_ceiling", argv), "cells": cells, "runs": runs})


if __name__ == "__main__":
    main()
