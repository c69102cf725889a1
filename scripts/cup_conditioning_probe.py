"""Which conditioning sets make ViP push the cup, and what they hold (issue 9, research probe).

In the full benchmark's s0 v1 unit (its first training) wild cup prompts retrieved k = 30 play episodes of which
only 3-5 push the cup (translation precision 0.10-0.17), and the policy handed their aggregate pushed it in 9 of 9
episodes for two of the three prompts, while the aggregate of 30 of the library's 40 positives (ViP (Oracle, k))
pushed it in 1 of 27. This probe asks whether that holds for a checkpoint it can load, and what separates the sets
that work: it builds conditioning sets (each cup prompt's retrieved rows at several k, draws of k positives, draws
of k random episodes), rolls each out on the benchmark's evaluation seeds of the cup (``--episodes`` a set,
through ``eval.rollouts.SavedPolicy``), and describes each set by what its episodes did to the mug and how their
hand moved near it, read from the play dataset's own ``observation.environment_state`` and ``observation.state``:

    PYTHONPATH=. python -m scripts.cup_conditioning_probe \
        --checkpoint outputs/benchmark_full/s0/v1/train_vip/checkpoints/last/pretrained_model \
        --dataset outputs/benchmark_full/s0/v1/play --prompts outputs/benchmark_full/prompts \
        --variant 1 --json docs/results/cup_conditioning_probe_s0v1.json

Per library episode (the mug's start m0, its displacement d(t) = m(t) - m0 in the table plane, the hand h(t)):
``moved`` max |d| > 1 cm; ``forward`` max d_y > 1 cm; ``positive`` the task's test (d_y > 3 cm, |d_x| < 5 cm);
``near_forward_pass`` the hand's closest pass to m0 in the table plane is within 5 cm, heading within 45 degrees
of +y (the push direction) over the 5 steps before it. Per set: the shares of these, and the set's mean plan (the
mean of its episodes' hand paths) at its closest pass to the mean m0: distance, heading, step. Ends with each
statistic's rank correlation with the sets' success.

Follow-ups on the same checkpoint and seeds, reading the main run's ``--json`` (``--followup``, output ``--out``):

- ``interpolate``: success along the straight line between two sets' conditionings (``--pair A B``, set names as
  printed), e^r and the value alike: how sharp the border between a set that pushes the cup and one that does not;
- ``rescale``: each prompted k = 3% set and every oracle and random draw with its aggregated value rescaled to the
  mean norm of one library value (the mean of k standardised values is shorter than any one of them);
- ``coherent``: for ``--anchors`` positives, the k positives nearest it by key (cosine of f_theta) and by value (L2),
  against k random positives: is a coherent set of positives what the oracle lacks?
- ``code_mean``: each oracle, random and prompted k = 3% set with its values averaged after g_psi (the ``code_mean``
  aggregate) and that mean renormalised onto the LayerNorm's shell.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from eval.policy_ceiling import library_outcomes
from eval.provenance import provenance, write_result
from eval.replay_ceiling import load_episode_columns
from eval.rollouts import SavedPolicy

TASK = "push_cup_forward"


def load_paths(dataset: Path) -> dict[int, dict[str, np.ndarray]]:
    """episode_index -> {"hand" (T, 3), "mug" (T, 2)} from the play dataset's parquet files."""
    columns = ["observation.state", "observation.environment_state"]
    return {
        e: {"hand": c["observation.state"][:, :3], "mug": c["observation.environment_state"][:, :2]}
        for e, c in load_episode_columns(dataset, columns).items()
    }


def closest_pass(hand: np.ndarray, mug_xy: np.ndarray) -> tuple[float, float, int]:
    """(distance m, heading degrees from +y, step) of the hand's closest pass to ``mug_xy`` in the table plane;
    the heading is that of the hand's motion over the 5 steps before it (0 = straight forward, 90 = sideways)."""
    plane = np.linalg.norm(hand[:, :2] - mug_xy, axis=1)
    t = int(plane.argmin())
    motion = hand[t, :2] - hand[max(t - 5, 0), :2]
    heading = (
        float(np.degrees(np.arctan2(abs(motion[0]), motion[1]))) if np.linalg.norm(motion) > 1e-4 else 180.0
    )
    return float(plane[t]), heading, t


def episode_features(path: dict[str, np.ndarray]) -> dict[str, float]:
    d = path["mug"] - path["mug"][0]  # (T, 2)
    distance, heading, step = closest_pass(path["hand"], path["mug"][0])
    return {
        "moved": float(np.linalg.norm(d, axis=1).max() > 0.01),
        "forward": float(d[:, 1].max() > 0.01),
        "max_dy_cm": float(100 * d[:, 1].max()),
        "pass_cm": 100 * distance,
        "pass_heading": heading,
        "pass_step": step,
        "near_forward_pass": float(distance < 0.05 and heading < 45),
    }


def set_stats(rows: np.ndarray, features: list[dict], positives: np.ndarray, paths: list[dict]) -> dict:
    mean_hand = np.mean([paths[r]["hand"] for r in rows], axis=0)
    mean_mug = np.mean([paths[r]["mug"][0] for r in rows], axis=0)
    distance, heading, step = closest_pass(mean_hand, mean_mug)
    return {
        "k": len(rows),
        "precision": float(positives[rows].mean()),
        **{
            f"share_{key}": float(np.mean([features[r][key] for r in rows]))
            for key in ("moved", "forward", "near_forward_pass")
        },  # fmt: skip
        "mean_max_dy_cm": float(np.mean([features[r]["max_dy_cm"] for r in rows])),
        "mean_plan_pass_cm": 100 * distance,
        "mean_plan_heading": heading,
        "mean_plan_pass_step": step,
    }


def followup(args: argparse.Namespace) -> None:
    """The ``--followup`` modes (module docstring), on the sets of the main run's ``--json``."""
    import json

    from eval.benchmark.runner import eval_seed
    from eval.policy_ceiling import PAPER_TASKS
    from lerobot_vip.episode_values import OBS_EPISODE_VALUE

    sets = {s["set"]: s for s in json.loads(args.json.read_text())["sets"]}
    saved = SavedPolicy(args.checkpoint)
    retrieval = saved.retrieval
    seed0 = eval_seed(args.variant, list(PAPER_TASKS).index(TASK))

    def success(conditioning: dict) -> float:
        return float(
            np.mean(saved.rollout(TASK, args.variant, args.episodes, seed0, conditioning)["successes"])
        )

    out: list[dict] = []
    if args.followup == "interpolate":
        a, b = (retrieval.conditioning_for_rows(torch.as_tensor(sets[name]["rows"])) for name in args.pair)
        print(
            f"{args.pair[0]} -> {args.pair[1]}: value distance {float((a[OBS_EPISODE_VALUE] - b[OBS_EPISODE_VALUE]).norm()):.2f}"
        )
        for alpha in (0.0, 0.2, 0.4, 0.5, 0.6, 0.8, 1.0):
            mixed = {key: (1 - alpha) * a[key] + alpha * b[key] for key in a}
            out.append({"alpha": alpha, "success": success(mixed)})
            print(f"  alpha {alpha:.1f}: {100 * out[-1]['success']:5.1f}%", flush=True)
    elif args.followup == "rescale":
        target = float(retrieval.library.values.norm(dim=1).mean())
        for name, s in sets.items():
            if not (name.startswith(("oracle", "random")) or "k=3%" in name):
                continue
            c = retrieval.conditioning_for_rows(torch.as_tensor(s["rows"]))
            norm = float(c[OBS_EPISODE_VALUE].norm())
            rescaled = success({**c, OBS_EPISODE_VALUE: c[OBS_EPISODE_VALUE] * (target / norm)})
            out.append(
                {"set": name, "norm": norm, "success_mean": s["success"], "success_rescaled": rescaled}
            )
            print(f"  {name:<24} |value| {norm:4.2f} (one value: {target:4.2f})  mean {100 * s['success']:5.1f}  "
                  f"rescaled {100 * rescaled:5.1f}", flush=True)  # fmt: skip
    elif args.followup == "code_mean":
        out = code_mean_followup(saved, sets, success)
    else:
        library = retrieval.library
        keys, values = library._search_keys(), library.values
        pos = np.flatnonzero(library_outcomes(args.dataset, library.episode_index)[TASK])
        rng = np.random.default_rng(0)
        for anchor in rng.choice(pos, args.anchors, replace=False):
            by_key = pos[np.argsort(-(keys[pos] @ keys[anchor]).numpy(), kind="stable")[: args.k]]
            by_value = pos[
                np.argsort((values[pos] - values[anchor]).norm(dim=1).numpy(), kind="stable")[: args.k]
            ]
            row = {"anchor_row": int(anchor)}
            for name, rows in (
                ("key_nn", by_key),
                ("value_nn", by_value),
                ("random_positives", rng.choice(pos, args.k, replace=False)),
            ):
                row[name] = success(retrieval.conditioning_for_rows(torch.as_tensor(rows)))
            out.append(row)
            print(f"  anchor {anchor}: " + "  ".join(f"{n} {100 * row[n]:5.1f}" for n in ("key_nn", "value_nn", "random_positives")), flush=True)  # fmt: skip
        for name in ("key_nn", "value_nn", "random_positives"):
            print(f"  {name:<17} mean {100 * np.mean([r[name] for r in out]):5.1f}% over {len(out)} sets")
    saved.close()
    if args.out:
        write_result(args.out, {**provenance("scripts.cup_conditioning_probe"), "followup": args.followup,
                                "checkpoint": str(args.checkpoint), "episodes_per_set": args.episodes,
                                "eval_seeds": f"{seed0}..{seed0 + args.episodes - 1}", "results": out})  # fmt: skip


def renormalised(code: torch.Tensor, layer_norm: torch.nn.LayerNorm) -> torch.Tensor:
    """A mean of LayerNorm outputs (value_dim,) put back on the LayerNorm's own shell: undo its affine map,
    standardise over the dimensions, redo it (one episode's code has exactly this form; the mean of k is shorter)."""
    u = (code - layer_norm.bias) / layer_norm.weight
    u = (u - u.mean()) / u.std(unbiased=False).clamp_min(1e-6)
    return u * layer_norm.weight + layer_norm.bias


def code_mean_followup(saved: SavedPolicy, sets: dict, success) -> list[dict]:
    """Each oracle, random and prompted k = 3% set aggregated after g_psi instead of before: the policy handed
    mean_i g_psi(v_i) (the ``code_mean`` aggregate) in place of g_psi(mean_i v_i), and that mean renormalised
    (the trunk handed the code directly)."""
    model = saved.policy.acting_model
    values = saved.retrieval.library.values
    by_codes = {**saved.retrieval.settings(), "value_aggregate": "code_mean"}
    original = model._value_code
    out = []
    for name, s in sets.items():
        if not (name.startswith(("oracle", "random")) or "k=3%" in name):
            continue
        rows = torch.as_tensor(s["rows"])
        row = {"set": name, "success_value_mean": s["success"]}
        row["code_mean"] = success(saved.retrieval.conditioning_for_rows(rows, by_codes))
        with torch.no_grad():
            code = renormalised(
                model.value_encoder(values[rows].float()).mean(0), model.value_encoder.net[-1]
            )
        model._value_code = lambda batch, code=code: code.expand(batch["observation.state"].shape[0], -1)
        row["code_mean_renormalised"] = success(saved.retrieval.conditioning_for_rows(rows))
        model._value_code = original
        out.append(row)
        print(f"  {name:<24} value mean {100 * s['success']:5.1f}  code mean {100 * row['code_mean']:5.1f}  "
              f"renormalised {100 * row['code_mean_renormalised']:5.1f}", flush=True)  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--dataset", type=Path, required=True)
    parser.add_argument("--prompts", type=Path, required=True, help="folder with <tier>_v<variant>.json")
    parser.add_argument("--variant", type=int, default=1)
    parser.add_argument(
        "--episodes", type=int, default=9, help="rollouts a set (the benchmark's seeds of the cup)"
    )
    parser.add_argument("--prompt-k", nargs="+", default=["1%", "3%", "5%"], help="k of the prompted sets")
    parser.add_argument("--oracle-k", nargs="+", type=int, default=[10, 30], help="k of the positives' draws")
    parser.add_argument("--draws", type=int, default=4, help="draws per oracle k and of random sets")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--followup", choices=("interpolate", "rescale", "coherent", "code_mean"), default=None
    )
    parser.add_argument(
        "--pair", nargs=2, default=("wild p1 k=3%", "wild p1 k=5%"), help="interpolate: sets A B"
    )
    parser.add_argument("--anchors", type=int, default=8, help="coherent: positives to build sets around")
    parser.add_argument("--k", type=int, default=10, help="coherent: set size")
    parser.add_argument("--out", type=Path, default=None, help="the follow-up's JSON")
    args = parser.parse_args()
    if args.followup:
        return followup(args)

    from lerobot_vip.prompts import PromptSet

    saved = SavedPolicy(args.checkpoint)
    retrieval = saved.retrieval
    library_episodes = [int(e) for e in retrieval.library.episode_index]
    positives = library_outcomes(args.dataset, retrieval.library.episode_index)[TASK]
    by_episode = load_paths(args.dataset)
    paths = [by_episode[e] for e in library_episodes]  # in library row order
    features = [episode_features(p) for p in paths]
    agree = np.mean([(f["max_dy_cm"] > 3) >= positives[i] for i, f in enumerate(features)])
    print(f"library {len(paths)} episodes, {int(positives.sum())} positives; recorded states agree with the "
          f"labels' forward push on {100 * agree:.1f}% of episodes")  # fmt: skip
    for name, key in (("positives", positives), ("others", ~positives)):
        fs = [features[i] for i in np.flatnonzero(key)]
        print(f"  {name:<10} moved {np.mean([f['moved'] for f in fs]):.2f}  forward {np.mean([f['forward'] for f in fs]):.2f}"
              f"  near forward pass {np.mean([f['near_forward_pass'] for f in fs]):.2f}")  # fmt: skip

    from eval.benchmark.runner import eval_seed
    from eval.policy_ceiling import PAPER_TASKS

    seed0 = eval_seed(args.variant, list(PAPER_TASKS).index(TASK))
    rng = np.random.default_rng(0)
    named_rows = []
    for tier in ("wild", "workspace"):
        prompt_set = PromptSet.from_json(args.prompts / f"{tier}_v{args.variant}.json")
        for knn_k in args.prompt_k:
            for i in range(3):
                s = {**retrieval.settings(), "knn_k": knn_k}
                rows = retrieval.retrieve_rows(prompt_set.video_for(TASK, i), s).numpy()
                named_rows.append((f"{tier} p{i} k={knn_k}", rows))
    pos, everyone = np.flatnonzero(positives), np.arange(len(paths))
    for k in args.oracle_k:
        named_rows += [
            (f"oracle k={k} draw {j}", rng.choice(pos, k, replace=False)) for j in range(args.draws)
        ]
    named_rows += [
        (f"random k=30 draw {j}", rng.choice(everyone, 30, replace=False)) for j in range(args.draws)
    ]
    sets = []
    for name, rows in tqdm(named_rows, desc="sets", unit="set"):
        conditioning = retrieval.conditioning_for_rows(torch.as_tensor(rows))
        result = saved.rollout(TASK, args.variant, args.episodes, seed0, conditioning)
        sets.append({"set": name, "success": float(np.mean(result["successes"])), "rows": rows.tolist(),
                     **set_stats(rows, features, positives, paths)})  # fmt: skip
    saved.close()

    keys = ("precision", "share_moved", "share_forward", "share_near_forward_pass", "mean_max_dy_cm",
            "mean_plan_pass_cm", "mean_plan_heading", "mean_plan_pass_step")  # fmt: skip
    print(
        f"\n{'set':<34} success  k  " + "  ".join(k.replace("share_", "").replace("mean_", "") for k in keys)
    )
    for s in sets:
        print(
            f"{s['set']:<34} {100 * s['success']:5.1f} {s['k']:4.0f}  "
            + "  ".join(f"{s[k]:6.2f}" for k in keys)
        )
    measured = sets
    success = np.array([s["success"] for s in measured])
    print(f"\nrank correlation with success over the {len(measured)} sets:")
    correlations = {}
    for key in keys:
        x = np.array([s[key] for s in measured])
        rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(success))
        correlations[key] = float(np.corrcoef(rx, ry)[0, 1]) if x.std() > 0 else float("nan")
        print(f"  {key:<26} {correlations[key]:+.2f}")
    if args.json:
        write_result(args.json, {**provenance("scripts.cup_conditioning_probe"), "checkpoint": str(args.checkpoint),
                                 "variant": args.variant, "sets": sets, "rank_correlation": correlations})  # fmt: skip


if __name__ == "__main__":
    main()
