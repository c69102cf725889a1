"""How ViP (Oracle, k) fails push_cup_forward: near misses or no contact? (issue 9, research probe)

Runs a ViP checkpoint through the policy ceiling's own rollout (``eval.rollouts.SavedPolicy``), handed the
aggregate of k library episodes that push the cup (``oracle_k``; one draw per episode), and records per
episode what the success test reads: the mug's largest forward displacement ``max dy`` and sideways
``max |dx|`` (success: dy > 3 cm and |dx| < 5 cm, ``lerobot_vip/envs/tabletop/tasks.py``), and how close
the hand came to the mug (``min |ee - mug|`` in the table plane, and the hand's height there).

    PYTHONPATH=. python -m scripts.cup_failure_probe --checkpoint <pretrained_model> --dataset <play> \
        --episodes 50 --json outputs/cup_probe.json

Prints the split of the failures (no contact / pushed too little / pushed sideways) and the same numbers
for the successes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from eval.policy_ceiling import EVAL_SEED, condition_rows, library_outcomes
from eval.provenance import provenance, write_result
from eval.rollouts import SavedPolicy
from lerobot_vip.embedding_library import KnnK
from lerobot_vip.envs.tabletop import tabletop_env
from lerobot_vip.episode_values import VALUE_AGGREGATES

TASK = "push_cup_forward"
RECORDS: list[dict] = []
# per-episode fields that have no group mean (booleans, step lists, steps that may be None)
NOT_AVERAGED = ("success", "success_by_step", "step_dy_over_3cm", "step_abs_dx_over_5cm")


def _first_step(crossed: np.ndarray) -> int | None:
    """The first step index where ``crossed`` (T + 1,) is true, None if never."""
    return int(crossed.argmax()) if crossed.any() else None


def _record_steps(hold_after: int | None = None) -> None:
    """Wrap TableTopEnv.step so every finished episode leaves its mug and hand numbers in RECORDS; with
    ``hold_after`` the hand is held still from that step on (xyz motion 0, the gripper as commanded)."""
    original = tabletop_env.TableTopEnv.step

    def step(self, action):
        if self._step_count == 0:
            self._probe_ee = [self.ee_pos()]
            self._probe_ok = []
        if hold_after is not None and self._step_count >= hold_after:
            action = np.concatenate([np.zeros(3), np.asarray(action, dtype=np.float64)[3:]])
        out = original(self, action)
        self._probe_ee.append(self.ee_pos())
        self._probe_ok.append(bool(out[4]["task_success"][TASK]))  # the test on the episode so far
        if out[3] or out[2]:  # truncated or terminated: the episode is over
            states = np.asarray(self._states)  # (T + 1, 9)
            ee = np.asarray(self._probe_ee)  # (T + 1, 3)
            d = states[:, :2] - states[0, :2]
            plane = np.linalg.norm(ee[:, :2] - states[:, :2], axis=1)
            closest = int(plane.argmin())
            RECORDS.append(
                {
                    "max_dy": float(d[:, 1].max()),
                    "max_abs_dx": float(np.abs(d[:, 0]).max()),
                    "min_plane_distance": float(plane[closest]),
                    "ee_height_at_closest": float(ee[closest, 2]),
                    "step_of_closest": closest,
                    "mug_start_xy": states[0, :2].tolist(),
                    "ee_start": ee[0].tolist(),
                    "ee_path": ee[::5].round(4).tolist(),
                    "dx_at_max_dy": float(d[d[:, 1].argmax(), 0]),
                    # when the test's two thresholds were first crossed (None: never): late sideways pushes
                    # after a window's 40-step clock, or one diagonal push?
                    "step_dy_over_3cm": _first_step(d[:, 1] > 0.03),
                    "step_abs_dx_over_5cm": _first_step(np.abs(d[:, 0]) >= 0.05),
                    # the test after each step (T,): would the episode have passed had it ended there?
                    "success_by_step": self._probe_ok,
                    "success": bool(out[4]["task_success"][TASK]),
                }
            )
        return out

    tabletop_env.TableTopEnv.step = step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--dataset", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--variant", type=int, default=1)
    parser.add_argument("--k", type=int, default=None)
    parser.add_argument("--condition", default="oracle_k")
    parser.add_argument(
        "--hold-after", type=int, default=None,
        help="probe only: hold the hand still from this step on (a window-trained policy's plan ends at 40)",
    )  # fmt: skip
    parser.add_argument(
        "--value-aggregate", choices=VALUE_AGGREGATES, default=None,
        help="override the checkpoint's value_aggregate (key/value design; ViPConfig.value_median_dims as saved)",
    )  # fmt: skip
    parser.add_argument(
        "--hold-after-plan", action=argparse.BooleanOptionalAction, default=None,
        help="override the checkpoint's hold_after_plan (ViPConfig.hold_after_plan)",
    )  # fmt: skip
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    _record_steps(args.hold_after)
    overrides = {"value_aggregate": args.value_aggregate, "hold_after_plan": args.hold_after_plan}
    saved = SavedPolicy(args.checkpoint, {name: v for name, v in overrides.items() if v is not None})
    retrieval = saved.retrieval
    if retrieval is None:
        raise SystemExit(f"'{args.checkpoint}' is a {saved.config.type} policy: the probe hands ViP checkpoints "
                         "library rows; pass a ViP checkpoint's pretrained_model folder.")  # fmt: skip
    positives = library_outcomes(args.dataset, retrieval.library.episode_index)[TASK]
    k = args.k or KnnK.parse(saved.config.knn_k).resolve(len(retrieval.library))
    rng = np.random.default_rng(0)
    draws = condition_rows(args.condition, TASK, positives, k, args.episodes, rng)
    for i, rows in enumerate(draws):
        conditioning = retrieval.conditioning_for_rows(torch.as_tensor(rows))
        saved.rollout(TASK, args.variant, 1, EVAL_SEED + i, conditioning)
    saved.close()

    records = RECORDS[: args.episodes]
    fail = [r for r in records if not r["success"]]

    def no_contact(r: dict) -> bool:  # farther than mug radius + finger half-width (~4.5 cm), mug unmoved
        return r["min_plane_distance"] > 0.045 and r["max_dy"] < 0.005

    groups = {
        "success": [r for r in records if r["success"]],
        "fail: no contact": [r for r in fail if no_contact(r)],
        "fail: pushed < 3 cm forward": [r for r in fail if r["max_dy"] <= 0.03 and not no_contact(r)],
        "fail: pushed sideways (|dx| >= 5 cm)": [r for r in fail if r["max_dy"] > 0.03],
    }
    print(
        f"{args.condition}, k = {k}, {len(records)} episodes, seeds {EVAL_SEED}..{EVAL_SEED + len(records) - 1}"
    )
    for name, rows in groups.items():
        if not rows:
            print(f"  {name:<38} 0")
            continue
        mean = {key: np.mean([r[key] for r in rows], axis=0) for key in rows[0] if key not in NOT_AVERAGED}
        offset = np.array([r["mug_start_xy"] for r in rows]) - np.mean(
            [r["mug_start_xy"] for r in records], 0
        )
        print(
            f"  {name:<38} {len(rows):3d}  max dy {100 * mean['max_dy']:5.1f} cm  max |dx| "
            f"{100 * mean['max_abs_dx']:4.1f} cm  closest {100 * mean['min_plane_distance']:4.1f} cm at z "
            f"{100 * mean['ee_height_at_closest']:4.1f} cm, step {mean['step_of_closest']:4.1f}; mug start offset "
            f"(mean, |.|) ({100 * offset[:, 0].mean():+4.1f}, {100 * offset[:, 1].mean():+4.1f}) "
            f"{100 * np.linalg.norm(offset, axis=1).mean():3.1f} cm"
        )
        for key in ("step_dy_over_3cm", "step_abs_dx_over_5cm"):
            steps = [r[key] for r in rows if r[key] is not None]
            if steps:
                print(f"      {key}: {len(steps)} crossed, steps {sorted(steps)}")
    by_step = np.array([r["success_by_step"] for r in records])  # (episodes, T)
    print(
        "  success had the episode ended at step "
        + ", ".join(f"{t}: {100 * by_step[:, t - 1].mean():.0f}%" for t in (20, 30, 40, 50, by_step.shape[1]))
    )
    if args.json:
        summary = {name: len(rows) for name, rows in groups.items()}
        payload = {
            "k": k,
            "condition": args.condition,
            "checkpoint": str(args.checkpoint),
            "value_aggregate": saved.config.value_aggregate,
            "hold_after_plan": saved.config.hold_after_plan,
            "summary": summary,
        }
        write_result(args.json, {**payload, "episodes": records, **provenance("scripts.cup_failure_probe")})


if __name__ == "__main__":
    main()
