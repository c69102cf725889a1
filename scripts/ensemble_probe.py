"""Several training runs acting together: does an ensemble of checkpoints remove the run-to-run spread? (issue 9)

Four trainings of r13's recipe in variant 4 (the same command, seeds 0 and 1, two machines) put the cup at
16 / 88 / 70 / 68% and the faucet at 98 / 28 / 96 / 58% (docs/policy_ceiling.md, "The plan's next points"):
the spread between runs is larger than any recipe change measured. A deep ensemble is the standard remedy for
it. Here the first checkpoint's pre/post-processors, library and conditioning are used unchanged and its
network is replaced, in this process only, by the members acting together:

    mu_ens(s, v) = (1 / N) sum_n mu_n(s, v)        mu_n the n-th checkpoint's Gaussian mean (B, chunk, 1, A)

(one Gaussian per step, ``action_components`` 1, so the ensemble's action is the mean of the members'). Every
member must have been trained on the same play dataset (the same normalisation statistics and library values;
checked by the dataset root in each ``train_config.json``). Checkpoints of one run at other steps make a snapshot
ensemble. Conditions, draws and evaluation seeds are eval.policy_ceiling's own (``evaluate_checkpoint``), so
every row is comparable with its single-checkpoint rows.

    PYTHONPATH=. python -m scripts.ensemble_probe --checkpoints A/pretrained_model B/pretrained_model ... \
        --dataset <play> --variant 4 --k 100 --episodes 50 --json outputs/ensemble.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from torch import nn

from eval.policy_ceiling import EVAL_SEED, evaluate_checkpoint
from eval.provenance import provenance, write_result
from eval.rollouts import SavedPolicy

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")


class MeanOfMembers(nn.Module):
    """Stands in for ViPModel: the members' Gaussian means averaged, the first member's std and logits."""

    def __init__(self, members: list[nn.Module]):
        super().__init__()
        self.members = nn.ModuleList(members)

    def forward(self, batch: dict[str, torch.Tensor]):
        outputs = [member(batch) for member in self.members]  # each (B, chunk, M, A) x 2, (B, chunk, M)
        if outputs[0][0].shape[-2] != 1:
            raise ValueError("the ensemble probe averages one Gaussian per step: action_components must be 1")
        mean = torch.stack([o[0] for o in outputs]).mean(0)
        return mean, outputs[0][1], outputs[0][2]


def _dataset_root(checkpoint: Path) -> str:
    """The play dataset a checkpoint was trained on (its ``train_config.json``, saved by ``lerobot-train``)."""
    train_config = checkpoint / "train_config.json"
    if not train_config.is_file():
        raise SystemExit(
            f"'{train_config}' is missing: pass the pretrained_model folders that lerobot-train saved, so the probe "
            "can check that every member trained on the same play dataset."
        )
    return json.loads(train_config.read_text())["dataset"]["root"]


def _patch(checkpoints: list[Path]) -> None:
    """SavedPolicy(checkpoints[0]) gets a policy whose acting network is the mean of every checkpoint's."""
    roots = {str(c): _dataset_root(c) for c in checkpoints}
    if len(set(roots.values())) != 1:
        raise SystemExit(f"the members were trained on different play datasets: {roots}")
    init = SavedPolicy.__init__

    def with_members(self, checkpoint, config_overrides=None):
        init(self, checkpoint, config_overrides)
        from lerobot.policies.factory import get_policy_class

        members = [self.policy.acting_model]
        for other in checkpoints[1:]:
            member = get_policy_class(self.config.type).from_pretrained(other, config=self.config)
            members.append(member.acting_model.eval())
        self.policy.model = MeanOfMembers(members).eval()
        self.policy.ema_model = None
        print(f"ensemble of {len(members)} checkpoints acting together", flush=True)

    SavedPolicy.__init__ = with_members


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoints", type=Path, nargs="+", required=True, help="pretrained_model folders")
    p.add_argument("--dataset", type=Path, required=True, help="the play dataset every member trained on")
    p.add_argument("--variant", type=int, required=True)
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--conditions", nargs="+", default=["oracle_k", "random"])
    p.add_argument("--k", type=int, default=100)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args(argv)
    if args.json.exists():
        raise SystemExit(f"{args.json} exists: pick another --json (results are never overwritten)")
    _patch(args.checkpoints)
    run = evaluate_checkpoint(
        args.checkpoints[0], args.dataset, args.variant, tuple(args.tasks), args.conditions,
        args.episodes, args.episodes, seed=EVAL_SEED, k=args.k,
    )  # fmt: skip
    run["members"] = [str(c) for c in args.checkpoints]
    print("\ntask | condition | success | episodes")
    for c in run["cells"]:
        print(f"{c['task']} | {c['condition']} | {100 * c['success']:.0f}% | {c['episodes']}")
    write_result(args.json, {**provenance("scripts.ensemble_probe", argv), **run})


if __name__ == "__main__":
    main()
