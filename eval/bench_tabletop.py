"""Speed and base rates of the TableTop env (issue 3): the numbers behind the env's README section.

    MUJOCO_GL=egl .venv/bin/python -m eval.bench_tabletop [--steps 600] [--episodes 60] \
        [--base-rate-episodes 500] [--expert-seeds 20] [--json out.json]

Prints:
- rendered env steps/s in one process pinned to one core, at the default 96x96 (target >= 100);
- random-play episodes/s with 2 worker processes, rendering every frame (target: DVD's 10k episodes in
  under an hour, i.e. >= 2.8 episodes/s);
- random-play base rates per task and variant (the paper's "Random" row), seeds 0..N-1;
- scripted-expert success rates per task and variant, seeds 0..K-1 (target >= 95%);
- the mean play behaviour per variant: the per-step mean action of random play (seeds 0..N-1),
  replayed open loop from reset (seeds 3,000,000+), beside the base rates (issue 8: a prompt-blind
  policy must not do a task by itself);
- what each camera shows at the start pose (``eval/camera_visibility.py``).
No assertions: a benchmark; the tests check the targets that do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from multiprocessing import get_context

import mujoco
import numpy as np

from eval.camera_visibility import camera_report
from eval.provenance import machine
from lerobot_vip.envs.tabletop.behaviours import RandomKeypointPlay, rollout, scripted_expert
from lerobot_vip.envs.tabletop.scene import SCENE_VERSION
from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
from lerobot_vip.envs.tabletop.tasks import PAPER_TASKS, TASKS, achieved_tasks

VARIANTS = (1, 2, 3, 4)


def rendered_steps_per_second(n_steps: int, image_size: tuple[int, int], variant: int = 1) -> float:
    """Env steps/s with a rendered observation each step, uniform random actions, resets included."""
    env = TableTopEnv(variant=variant, image_size=image_size)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(n_steps):
        *_, truncated, _ = env.step(rng.uniform(-1, 1, 4))
        if truncated:
            env.reset()
    rate = n_steps / (time.perf_counter() - start)
    env.close()
    return rate


def _play_worker(args: tuple[int, list[int], tuple[int, int]]) -> int:
    variant, seeds, image_size = args
    env = TableTopEnv(variant=variant, image_size=image_size)
    frames = 0
    for seed in seeds:
        frames += len(rollout(env, RandomKeypointPlay(), seed)["frames"])
    env.close()
    return frames


def play_episodes_per_second(n_episodes: int, workers: int, image_size: tuple[int, int]) -> float:
    """Rendered random-play episodes/s with ``workers`` processes (each builds its own env)."""
    chunks = [(1, list(range(w, n_episodes, workers)), image_size) for w in range(workers)]
    with get_context("forkserver").Pool(workers) as pool:
        pool.map(_play_worker, [(1, [0], image_size)] * workers)  # warm-up: imports, EGL contexts
        start = time.perf_counter()
        pool.map(_play_worker, chunks)
        elapsed = time.perf_counter() - start
    return n_episodes / elapsed


def base_rates(n_episodes: int) -> dict[int, dict[str, float]]:
    """Random-play success rate of every task per variant over seeds 0..n_episodes-1 (no rendering)."""
    rates = {}
    for variant in VARIANTS:
        env = TableTopEnv(variant=variant, obs_type="state")
        hits = [rollout(env, RandomKeypointPlay(), seed)["success"] for seed in range(n_episodes)]
        rates[variant] = {task: float(np.mean([h[task] for h in hits])) for task in TASKS}
    return rates


def expert_rates(n_seeds: int) -> dict[int, dict[str, float]]:
    """Scripted-expert success rate per task and variant over seeds 0..n_seeds-1 (no rendering)."""
    rates: dict[int, dict[str, float]] = {}
    for variant in VARIANTS:
        rates[variant] = {}
        for task in TASKS:
            env = TableTopEnv(task=task, variant=variant, obs_type="state")
            ok = [rollout(env, scripted_expert(task), seed)["is_success"] for seed in range(n_seeds)]
            rates[variant][task] = float(np.mean(ok))
    return rates


def mean_play_behaviour(variant: int, n_play: int = 500, n_replay: int = 20) -> dict:
    """The average of random play as a behaviour: ``{"base_rate", "mean_replay"}`` per task.

    ``base_rate``: the share of play episodes (seeds 0..n_play-1) that do each task. ``mean_replay``: the
    per-step mean of their actions (60, 4), replayed open loop from ``reset(seed)`` for seeds
    3,000,000..+n_replay-1 (unseen by the play episodes), the share that does each task. What a
    prompt-blind policy that outputs the average action would score.
    """
    env = TableTopEnv(variant=variant, obs_type="state")
    episodes = [rollout(env, RandomKeypointPlay(), seed) for seed in range(n_play)]
    mean_actions = np.mean([ep["actions"] for ep in episodes], axis=0)  # (60, 4)
    replays = []
    for seed in range(3_000_000, 3_000_000 + n_replay):
        obs, _ = env.reset(seed=seed)
        states = [obs["environment_state"]]
        for action in mean_actions:
            obs, *_ = env.step(action)
            states.append(obs["environment_state"])
        replays.append(achieved_tasks(np.stack(states)))
    env.close()
    return {
        "play_episodes": n_play,
        "replay_episodes": n_replay,
        "base_rate": {t: float(np.mean([ep["success"][t] for ep in episodes])) for t in TASKS},
        "mean_replay": {t: float(np.mean([r[t] for r in replays])) for t in TASKS},
    }


def _table(title: str, rates: dict[int, dict[str, float]], tasks) -> str:
    lines = [title, "variant | " + " | ".join(tasks)]
    lines += [f"{v:7d} | " + " | ".join(f"{100 * rates[v][t]:5.1f}%" for t in tasks) for v in rates]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600, help="steps for the rendered steps/s measure")
    parser.add_argument("--episodes", type=int, default=60, help="episodes for the 2-worker measure")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--base-rate-episodes", type=int, default=500)
    parser.add_argument("--expert-seeds", type=int, default=20)
    parser.add_argument("--mean-play-episodes", type=int, default=500)
    parser.add_argument("--image-size", type=int, nargs=2, default=[96, 96], metavar=("H", "W"))
    parser.add_argument("--json", type=str, default=None, help="also write the numbers to this file")
    args = parser.parse_args()
    size = tuple(args.image_size)
    results: dict = {
        "command": "python -m eval.bench_tabletop " + " ".join(sys.argv[1:]),
        "scene_version": SCENE_VERSION,
        "versions": {
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
        },
        "machine": machine(),
        "load_average_at_start": os.getloadavg(),
        "image_size": size,
    }

    affinity = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(affinity)})  # one core: rendering (llvmpipe) threads included
    results["rendered_steps_per_s_one_core"] = rendered_steps_per_second(args.steps, size)
    os.sched_setaffinity(0, affinity)
    print(f"rendered steps/s, one core, {size[0]}x{size[1]}: {results['rendered_steps_per_s_one_core']:.1f}")
    if size != (120, 180):
        os.sched_setaffinity(0, {min(affinity)})
        results["rendered_steps_per_s_one_core_dvd_size"] = rendered_steps_per_second(args.steps, (120, 180))
        os.sched_setaffinity(0, affinity)
        print(
            f"rendered steps/s, one core, 120x180 (DVD's size): {results['rendered_steps_per_s_one_core_dvd_size']:.1f}"
        )

    eps = play_episodes_per_second(args.episodes, args.workers, size)
    results["play_episodes_per_s"] = {"workers": args.workers, "episodes": args.episodes, "rate": eps}
    print(
        f"random-play episodes/s, {args.workers} workers, rendered: {eps:.2f} "
        f"(10k episodes in {10_000 / eps / 60:.0f} min)"
    )

    if args.mean_play_episodes:
        mean_play = {v: mean_play_behaviour(v, args.mean_play_episodes) for v in VARIANTS}
        results["mean_play_behaviour"] = mean_play
        print(
            f"mean play behaviour ({args.mean_play_episodes} play episodes, replayed on 20 seeds 3,000,000+)"
        )
        for v, r in mean_play.items():
            print(
                f"  env{v}: "
                + ", ".join(
                    f"{t} {100 * r['mean_replay'][t]:.0f}% (base {100 * r['base_rate'][t]:.1f}%)"
                    for t in TASKS
                )
            )
    if args.base_rate_episodes:
        if args.base_rate_episodes == args.mean_play_episodes:  # the same seeds 0..N-1: reuse those episodes
            rates = {v: r["base_rate"] for v, r in mean_play.items()}
        else:
            rates = base_rates(args.base_rate_episodes)
        results["random_play_base_rates"] = {
            "episodes": args.base_rate_episodes,
            "seeds": "0..N-1",
            "rates": rates,
        }
        print(
            _table(f"random-play base rates, {args.base_rate_episodes} episodes, seeds 0..N-1", rates, TASKS)
        )
        paper = {v: float(np.mean([rates[v][t] for t in PAPER_TASKS])) for v in rates}
        print(
            "mean over the paper's three tasks: "
            + ", ".join(f"env{v} {100 * r:.1f}%" for v, r in paper.items())
        )
    if args.expert_seeds:
        experts = expert_rates(args.expert_seeds)
        results["expert_success"] = {"seeds": f"0..{args.expert_seeds - 1}", "rates": experts}
        print(_table(f"scripted-expert success, seeds 0..{args.expert_seeds - 1}", experts, TASKS))
    view = camera_report(size)
    results["camera"] = view
    print("start-pose view (worst of seeds 0-2): object pixels / visible share with the arm / border pixels")
    for v, r in view.items():
        print(
            f"  env{v} {r['camera_pos']}, {r['degrees_below_horizontal']:.0f} deg down, fovy {r['camera_fovy']:g}: "
            + "; ".join(
                f"{n} {o['pixels_min']}/{o['visible_min']:.2f}/{o['border_max']}"
                for n, o in r["objects"].items()
            )
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
