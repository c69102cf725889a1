"""Which play distribution raises which task's share of positives? (issue 9, research probe; no rendering)

ViP (Oracle, k) on push_cup_forward is capped at the benchmark's size by how few play episodes push the cup
(about 4% of 1000, docs/policy_ceiling.md): averaging more positives is the one lever measured to raise it.
This probe asks whether a task-agnostic play that aims at objects (it reads where the objects are, never a
task) would raise that share, before any library is built. Play distributions, each keeping DVD's three
20-step keypoint segments (``RandomKeypointPlay``):

- ``uniform``: the benchmark's play, keypoints uniform in ``KEYPOINT_LOW``/``KEYPOINT_HIGH``;
- ``object_p<p>_r<cm>``: each keypoint with probability p moved (in x, y) to a point within +-r of one of the
  three objects' contact sites (drawer front, mug, faucet lever tip at 7 cm from its pivot), chosen at random;
- ``push``: segment 1 to 7 cm before a random object along a random direction u in the table plane, at the
  object's contact height, segment 2 through it to 6 cm beyond, segment 3 uniform.

``--mug-angles`` also pushes the mug itself along fixed directions (the physics behind the cup's share:
which push directions the success test, dy > 3 cm and |dx| < 5 cm, accepts).

    PYTHONPATH=. python -m scripts.play_rate_probe --episodes 300 --variant 1 --mug-angles \
        --json docs/results/play_rate_probe.json

Episode i uses env seed 10,000 + i for every distribution (the same scenes).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from eval.provenance import provenance, write_result
from lerobot_vip.envs.tabletop.behaviours import ObjectCentricPlay, RandomKeypointPlay, contact_sites, rollout
from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

SEED0 = 10_000


class PushThroughPlay(RandomKeypointPlay):
    """Segment 1 to ``back`` before a random object along a direction u, segment 2 ``through`` beyond it.

    ``angle`` fixes u's angle (radians from +x) and ``site`` the object; None draws them per episode.
    """

    def __init__(
        self, back: float = 0.07, through: float = 0.06, angle: float | None = None, site: int | None = None
    ):
        super().__init__()
        self.back, self.through, self.angle, self.site = back, through, angle, site

    def reset(self, env: TableTopEnv, rng: np.random.Generator) -> None:
        super().reset(env, rng)
        sites = contact_sites(env)
        centre, z = sites[rng.integers(len(sites)) if self.site is None else self.site]
        angle = rng.uniform(0, 2 * np.pi) if self.angle is None else self.angle
        u = np.array([np.cos(angle), np.sin(angle)])
        high = np.array([self.high[0], self.high[1], 0.09])
        self.keypoints[0] = np.clip(np.append(centre - self.back * u, z), self.low, high)
        self.keypoints[1] = np.clip(np.append(centre + self.through * u, z), self.low, high)
        if self.site is not None:  # the mug-angle check: lift off after the push
            self.keypoints[2] = self.keypoints[1] + [0.0, 0.0, 0.05]


def task_rates(env: TableTopEnv, behaviour, episodes: int, desc: str) -> dict[str, float]:
    """Share of ``episodes`` (env seeds SEED0 + i) that achieve each task."""
    counts: dict[str, int] = {}
    for i in tqdm(range(episodes), desc=desc, leave=False):
        for task, ok in rollout(env, behaviour, SEED0 + i)["success"].items():
            counts[task] = counts.get(task, 0) + int(ok)
    return {task: round(c / episodes, 4) for task, c in counts.items()}


def mug_push_directions(env: TableTopEnv, degrees=(90, 70, 110, 60, 45, 0), episodes: int = 10) -> list[dict]:
    """Push the mug along fixed directions: success rate and the mug's mean max dy and max |dx| (m)."""
    rows = []
    for deg in degrees:
        out = []
        for i in range(episodes):
            ep = rollout(env, PushThroughPlay(back=0.08, angle=np.deg2rad(deg), site=1), SEED0 + i)
            states = np.vstack([ep["environment_state"], ep["final_environment_state"]])
            d = states[:, :2] - states[0, :2]
            out.append((ep["success"]["push_cup_forward"], d[:, 1].max(), np.abs(d[:, 0]).max()))
        a = np.array(out, float)
        rows.append(
            {
                "degrees_from_x": deg,
                "success": a[:, 0].mean(),
                "max_dy": a[:, 1].mean(),
                "max_abs_dx": a[:, 2].mean(),
            }
        )
        print(
            f"  mug pushed at {deg:>3} deg: success {a[:, 0].mean():.2f}, max dy {a[:, 1].mean():.3f} m, max |dx| {a[:, 2].mean():.3f} m"
        )
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--variant", type=int, default=1, choices=[1, 2, 3, 4])
    parser.add_argument("--mug-angles", action="store_true", help="also push the mug along fixed directions")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    env = TableTopEnv(task="push_cup_forward", variant=args.variant, obs_type="state", render_mode=None)
    behaviours = {
        "uniform": RandomKeypointPlay(),
        "object_p0.5_r8": ObjectCentricPlay(p_object=0.5, radius=0.08),
        "object_p1_r8": ObjectCentricPlay(p_object=1.0, radius=0.08),
        "object_p1_r5": ObjectCentricPlay(p_object=1.0, radius=0.05),  # the builder's --behaviour object
        "push": PushThroughPlay(),
    }
    rates = {}
    for name, behaviour in behaviours.items():
        rates[name] = task_rates(env, behaviour, args.episodes, name)
        print(name, " ".join(f"{t} {r:.3f}" for t, r in rates[name].items()), flush=True)
    result = {"variant": args.variant, "episodes": args.episodes, "env_seeds": f"{SEED0}+i", "rates": rates}
    if args.mug_angles:
        result["mug_push_directions"] = mug_push_directions(env)
    if args.json:
        write_result(args.json, {**result, **provenance("scripts.play_rate_probe", argv)})


if __name__ == "__main__":
    main()
