"""Guidance in action space instead of value space: does it keep the cup and mend the faucet? (issue 9, probe)

`--policy.value_guidance=g` moves the conditioning value itself, mu + g (v - mu), where mu is the library's mean
value. It mends the faucet's failures and costs the cup (docs/policy_ceiling.md, "Value guidance"): the cup's
mean plan lies nearest mu, so the push to g (v - mu) carries its value out of where training put values.

This probe keeps the value where it is and guides the action instead, as classifier-free guidance does with its
unconditional branch, with the library's mean value mu as the reference condition (label-free; no retraining):

    a(w) = a(s, mu) + w (a(s, v) - a(s, mu))          a(s, .) the policy's mean action (B, chunk, A)

w = 1 is the plain policy. The policy network is patched in this process only (``ViPModel.forward`` at inference,
``ViPPromptRetrievalStep.conditioning_for_rows`` adds mu under ``REFERENCE``); the conditions, draws and
evaluation seeds are eval.policy_ceiling's own (``evaluate_checkpoint``), so every row is comparable with it.

    PYTHONPATH=. python -m scripts.action_guidance_probe --checkpoint <pretrained_model> --dataset <play> \
        --k 100 --episodes 50 --guidance 1 2 3 --json outputs/action_guidance.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

from eval.policy_ceiling import EVAL_SEED, evaluate_checkpoint
from eval.provenance import provenance, write_result
from lerobot_vip.episode_values import OBS_EPISODE_VALUE
from lerobot_vip.modeling_vip import ViPModel
from lerobot_vip.processor_vip import ViPPromptRetrievalStep

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
REFERENCE = "observation.episode_value_reference"  # mu (V,), batched by the rollout's FixedConditioningStep
GUIDANCE = {"w": 1.0}


def _patch() -> None:
    forward, conditioning_for_rows = ViPModel.forward, ViPPromptRetrievalStep.conditioning_for_rows

    def guided_forward(self, batch):
        if self.training or GUIDANCE["w"] == 1.0:
            return forward(self, batch)
        if REFERENCE not in batch:
            raise KeyError(f"'{REFERENCE}' did not reach the policy: the preprocessor dropped it")
        mean, log_std, logits = forward(self, batch)  # (B, chunk, M, A): a(s, v)
        reference_mean, _, _ = forward(self, {**batch, OBS_EPISODE_VALUE: batch[REFERENCE]})  # a(s, mu)
        return reference_mean + GUIDANCE["w"] * (mean - reference_mean), log_std, logits

    def with_reference(self, rows, s=None):
        out = conditioning_for_rows(self, rows, s)
        values = self.library.values
        if values is None:
            raise ValueError("action guidance needs the key/value design's library values")
        return {**out, REFERENCE: values.mean(0)}

    ViPModel.forward = guided_forward
    ViPPromptRetrievalStep.conditioning_for_rows = with_reference


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--dataset", type=Path, required=True, help="the checkpoint's play dataset")
    p.add_argument("--variant", type=int, required=True)
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--conditions", nargs="+", default=["oracle_k", "random"])
    p.add_argument("--k", type=int, default=100)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--guidance", type=float, nargs="+", default=[1.0, 2.0, 3.0], help="w values")
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args(argv)
    if args.json.exists():
        raise SystemExit(f"{args.json} exists: pick another --json (results are never overwritten)")
    _patch()
    runs = []
    for w in args.guidance:
        GUIDANCE["w"] = w
        print(f"action guidance w = {w:g}", flush=True)
        run = evaluate_checkpoint(
            args.checkpoint, args.dataset, args.variant, tuple(args.tasks), args.conditions,
            args.episodes, args.episodes, seed=EVAL_SEED, k=args.k,
        )  # fmt: skip
        for cell in run["cells"]:
            cell["action_guidance"] = w
        runs.append(run)
        write_result(
            args.json.with_suffix(".partial.json"),
            {**provenance("action_guidance_probe", argv), "runs": runs},
        )
    print("\nw | task | condition | success | episodes")
    for run in runs:
        for c in run["cells"]:
            print(
                f"{c['action_guidance']:g} | {c['task']} | {c['condition']} | {100 * c['success']:.0f}% | {c['episodes']}"
            )
    write_result(args.json, {**provenance("action_guidance_probe", argv), "runs": runs})
    args.json.with_suffix(".partial.json").unlink()


if __name__ == "__main__":
    main()
