"""Does the value aggregate decide success on the agent-agnostic retrieval's rows? (issue 9 x issue 10, item 3)

    PYTHONPATH=. python -m eval.bridge.value_aggregate 0 1   # training seeds of outputs/benchmark_demo_aa_s<seed>

For each benchmark demo folder's re-keyed checkpoint (``vip_agent_agnostic``) and each hand-free prompt (both
tiers, variant 1), the same retrieved rows handed to the policy as the mean of their values (the default) and as
the medoid (one real episode), 10 episodes each on the benchmark's evaluation seeds. Writes
``outputs/exp/aggregate/agg_<seeds>.json``.
"""

import json
import sys
from pathlib import Path

import numpy as np

from eval.benchmark.runner import eval_seed
from eval.rollouts import SavedPolicy
from lerobot_vip.prompts import PromptSet

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")


def main(seeds: list[int]) -> dict:
    out = {}
    for s in seeds:
        root = f"outputs/benchmark_demo_aa_s{s}"
        policy = SavedPolicy(f"{root}/s{s}/v1/vip_agent_agnostic")
        r = policy.retrieval
        for tier in ("workspace", "wild"):
            ps = PromptSet.from_json(f"{root}/prompts_agent_agnostic/{tier}_v1.json")
            for t, task in enumerate(TASKS):
                for i in range(2):
                    rows = r.retrieve_rows(ps.video_for(task, i))
                    for agg in ("mean", "medoid"):
                        cond = r.conditioning_for_rows(rows, {**r.settings(), "value_aggregate": agg})
                        res = policy.rollout(task, 1, 10, eval_seed(1, t), cond)
                        key = f"s{s}/{tier}/{task}/p{i}/{agg}"
                        out[key] = float(np.mean(res["successes"]))
                        print(key, out[key], rows.tolist(), flush=True)
        policy.close()
    Path("outputs/exp/aggregate").mkdir(parents=True, exist_ok=True)
    json.dump(out, open(f"outputs/exp/aggregate/agg_{'_'.join(map(str, seeds))}.json", "w"), indent=1)
    return out


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]])
