"""Merge policy-ceiling results of checkpoints evaluated separately (training seeds, variants) into one table.

    python -m eval.merge_policy_ceiling outputs/ceiling/seed0.json outputs/ceiling/seed1.json \
        --json docs/results/policy_ceiling.json

Each input is a ``python -m eval.policy_ceiling --json`` file. The cells are aggregated exactly as one
``eval.policy_ceiling`` call over all the checkpoints would (mean, spread over checkpoints, pooled binomial
s.e.); the output keeps every input's command and per-checkpoint results.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from eval.policy_ceiling import aggregate


def merge(results: list[dict], allow_different_conditions: bool = False) -> dict:
    """One result from several; with ``allow_different_conditions`` the runs may evaluate different conditions
    or variants (each merged cell then counts the checkpoints that evaluated it), never different designs or
    libraries of one variant with different k."""
    runs = [run for result in results for run in result["runs"]]
    conditions = [{(c["task"], c["condition"], c["design"]) for c in run["cells"]} for run in runs]
    if not allow_different_conditions and any(c != conditions[0] for c in conditions[1:]):
        raise ValueError(
            "The results to merge evaluate different tasks, conditions or designs; merge like with like "
            "(or pass --allow-different-conditions to merge what each evaluated)."
        )
    designs = {c["design"] for run in runs for c in run["cells"]}
    if len(designs) > 1:
        raise ValueError(
            f"The results to merge use different designs {sorted(designs)}; merge like with like."
        )
    ks = {}
    for run in runs:
        for c in run["cells"]:
            ks.setdefault(c["variant"], set()).add((c.get("k"), c.get("library_size")))
    mixed = {v: sorted(x) for v, x in ks.items() if len(x) > 1}
    if mixed:
        raise ValueError(
            f"Runs of one variant use different (k, library size): {mixed}; merge like with like."
        )
    for r in results[1:]:  # the same packages where both name them ("2.11.0+cu130" is torch 2.11.0)
        shared = set(r["versions"]) & set(results[0]["versions"])
        if any(r["versions"][k].split("+")[0] != results[0]["versions"][k].split("+")[0] for k in shared):
            raise ValueError(
                f"The results to merge come from different package versions: {results[0]['versions']} and "
                f"{r['versions']}."
            )
    return {
        "command": [r["command"] for r in results],
        "versions": results[0]["versions"],
        "cells": aggregate(runs),
        "runs": runs,
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", type=Path, nargs="+")
    p.add_argument("--json", type=Path, required=True)
    p.add_argument(
        "--note", default=None, help="a sentence stored with the result (what it is, what it is not)"
    )
    p.add_argument(
        "--allow-different-conditions",
        action="store_true",
        help="merge runs that evaluated different conditions or variants (cells count their own checkpoints)",
    )
    args = p.parse_args(argv)
    merged = merge([json.loads(path.read_text()) for path in args.inputs], args.allow_different_conditions)
    merged["merge_command"] = "python -m eval.merge_policy_ceiling " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    if args.note:
        merged["note"] = args.note
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(merged, indent=1))
    for c in merged["cells"]:
        print(
            f"{c['variant']} | {c['task']} | {c['condition']} | {c['design']} | {100 * c['success']:.1f}% "
            f"(+-{100 * c['success_std_over_checkpoints']:.1f} over {c['checkpoints']}; se {100 * c['success_binomial_se']:.1f}) "
            f"| {c['episodes']} episodes"
        )


if __name__ == "__main__":
    main()
