"""Probe (docs/scale_and_speed.md, "Batched rollouts"): one ViP cell (9 episodes) with n_envs=1 and n_envs=9.

Run from the repo root once the full benchmark has built s0 v1:
    OMP_NUM_THREADS=1 MUJOCO_GL=egl PYTHONPATH=. python scripts/batched_rollout_probe.py
"""

import json
import types

import torch

from eval.rollouts import SavedPolicy

CHECKPOINT = "outputs/benchmark_full/s0/v1/train_vip/checkpoints/last/pretrained_model"
OUTCOMES = "outputs/benchmark_full/s0/v1/play/meta/vip_episode_outcomes.json"


def env_with(policy: SavedPolicy, task: str, variant: int, n_envs: int):
    """SavedPolicy._env with ``n_envs`` envs in LeRobot's vector env instead of one."""
    from lerobot.envs.factory import make_env, make_env_config, make_env_pre_post_processors

    cfg = make_env_config(
        "vip_tabletop", task=task, variant=variant, observation_height=96, observation_width=96
    )
    env = make_env(cfg, n_envs=n_envs)["vip_tabletop"][0]
    pre, post = make_env_pre_post_processors(env_cfg=cfg, policy_cfg=policy.config)
    return env, pre, post


def main() -> None:
    episodes = json.load(open(OUTCOMES))["episodes"]
    policy = SavedPolicy(CHECKPOINT)
    library_ids = policy.retrieval.library.episode_index
    for task in ("close_drawer", "push_cup_forward"):
        positives = [e["episode_index"] for e in episodes if e["success"][task]][:30]
        rows = torch.tensor([int((library_ids == i).nonzero()[0]) for i in positives])
        conditioning = policy.retrieval.conditioning_for_rows(rows)  # ViP (Oracle, 30)
        for n_envs in (1, 9, 1, 9):
            policy._envs.clear()
            policy._env = types.MethodType(lambda self, t, v, n=n_envs: env_with(self, t, v, n), policy)
            result = policy.rollout(task, 1, 9, 3_000_000, conditioning)
            wins = [int(s) for s in result["successes"]]
            print(
                f"{task} n_envs={n_envs}: successes {wins} {result['seconds'] / 9:.2f} s/episode", flush=True
            )


if __name__ == "__main__":
    main()
