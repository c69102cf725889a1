"""Research probe (issue 9, docs/policy_ceiling.md "Value guidance"; not kept): the k retrieved values' mean
pushed away from the library mean by a guidance factor g, as classifier-free guidance does in conditioning space:

    value = mu + g (mean_k - mu),   mu = the mean value of the whole library (label-free), g = 1: the "mean" aggregate

The option ``--policy.value_guidance=g`` (``episode_values.guide_value``; ``python -m eval.policy_ceiling ...
--value-guidance g``) now computes the same for every aggregate but code_mean; this probe stays because recorded runs
name it. It patches ``episode_values.aggregate_values`` in this process and runs ``eval.policy_ceiling`` with the rest of the
arguments, so the conditions, seeds and rollouts are the policy ceiling's own:

    PYTHONPATH=. python scripts/value_guidance_probe.py 2 --checkpoint CKPT --dataset LIB --episodes 50 --draws 50 \
        --conditions oracle_k random --no-sweep --json out.json
"""

import sys

import lerobot_vip.episode_values as ev

g = float(sys.argv[1])
_orig = ev.aggregate_values


def guided(values, keys, rows, how, guidance=1.0):
    out = _orig(values, keys, rows, how, guidance)
    if how != "mean":
        return out
    mu = values.mean(0)
    return mu + g * (out - mu)


ev.aggregate_values = guided
from eval.policy_ceiling import main  # noqa: E402

main(sys.argv[2:])
