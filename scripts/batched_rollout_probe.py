"""Probe (docs/scale_and_speed.md, "Batched rollouts"): one ViP cell (9 episodes) with n_envs=1 and n_envs=9.

Run from the repo root after the full benchmark built s0 v1: PYTHONPATH=. python scripts/batched_rollout_probe.py"""
import json, time, types
import numpy as np, torch
from eval.rollouts import SavedPolicy

ck = "outputs/benchmark_full/s0/v1/train_vip/checkpoints/last/pretrained_model"
outcomes = json.load(open("outputs/benchmark_full/s0/v1/play/meta/vip_episode_outcomes.json"))["episodes"]
pos = torch.tensor([e["episode_index"] for e in outcomes if e["success"]["push_cup_forward"]][:30])
p = SavedPolicy(ck)
rows = torch.tensor([int((p.retrieval.library.episode_index == i).nonzero()[0]) for i in pos])
cond = p.retrieval.conditioning_for_rows(rows)

def env_n(self, task, variant, n):
    from lerobot.envs.factory import make_env, make_env_config, make_env_pre_post_processors
    cfg = make_env_config("vip_tabletop", task=task, variant=variant, observation_height=96, observation_width=96)
    env = make_env(cfg, n_envs=n)["vip_tabletop"][0]
    pre, post = make_env_pre_post_processors(env_cfg=cfg, policy_cfg=self.config)
    return env, pre, post

for n in (1, 9, 1, 9):
    p._envs.clear()
    p._env = types.MethodType(lambda self, t, v, n=n: env_n(self, t, v, n), p)
    r = p.rollout("push_cup_forward", 1, 9, 3_000_000, cond)
    print(f"n_envs={n}: successes {r['successes']} {r['seconds']:.1f} s ({r['seconds']/9:.2f} s/episode)", flush=True)
