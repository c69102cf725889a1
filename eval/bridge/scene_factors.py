"""Which part of the TableTop scene breaks the scene hop? In-workspace prompts re-filmed with one scene factor made
wild-like at a time (issue 10 diagnostic; the paper setting's encoders, nothing trained here).

    python -m eval.bridge.scene_factors --encoders paper:0=DIR paper:1=DIR --variants 1 3
    #  -> docs/results/scene_factors.json

The paper's encoder puts 95% of the in-workspace prompts into a wrong class of the 13 and a wild prompt finds its
task among them hardly above chance (``scene_gap``: first hop 0.40, chance 1/3), while it classifies held-out wild
prompts (unseen textures, hues, hands, viewpoints, object shapes) at 58%. The camera's geometry explains part of
it (``workspace_camera``). What else in the TableTop scene lies outside the generated wild world? Here the same
in-workspace prompts (the same seeds 700000+, hands, resets and hand plans as the committed ones) are filmed again
with one change to the scene each; only the TableTop's static look changes, never the task objects or the hand:

- ``as_recorded``: the scene as the robot sees it (the control);
- ``no_machine``: the coffee machine (a large dark box behind the mug, no wild scene has one) removed;
- ``checker_table``: the plain table given a checker texture of its own colour (every wild table is textured);
- ``backdrop``: a textured wall behind the table (every wild scene has one at 0.35-1.2 m; the TableTop's camera
  sees the black void beyond the table's edge);
- ``wild_like``: all three at once.

For each set, under each encoder: the action classifier's top-1 on the prompts (``prompt_top1``) and the first
hop (a held-out wild prompt's 5 nearest workspace prompts that show its task, chance 1/3; ``scene_gap``). A factor
whose removal lifts both is one the human data should cover (item 1 of the bridge issue: scene statistics like
the robot camera's while the scenes stay different). The workspace prompts are diagnostics of the scene only: no
robot episode is involved and nothing changes in the env.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import contextlib
import json
import re
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from eval.bridge.scene_gap import K, cross_scene_precision, prompt_top1
from eval.bridge.temporal_focus import cached_prompts
from eval.bridge.workspace_camera import workspace_prompts
from eval.provenance import provenance
from eval.translation_precision import PromptVideos, load_similarities
from lerobot_vip.envs.tabletop import scene as tt

RESULTS = Path("docs/results/scene_factors.json")
# the held-out wild prompts, 10 a task: `python -m eval.bridge.cache_human_clips prompts_wild 10 500000`
WILD_PROMPTS = Path("outputs/human_cache/prompts_wild_n10_s500000.npz")
FACTORS = ("as_recorded", "no_machine", "checker_table", "backdrop", "wild_like")
_EDITS = {
    "as_recorded": (),
    "no_machine": ("no_machine",),
    "checker_table": ("checker_table",),
    "backdrop": ("backdrop",),
    "wild_like": ("no_machine", "checker_table", "backdrop"),
}
_WALL_RGB = ((0.62, 0.66, 0.74), (0.45, 0.49, 0.58))  # a muted checker, as the wild walls' recipes


def _rgb(c) -> str:
    return " ".join(f"{float(x):.3g}" for x in c[:3])


def edit_scene_xml(xml: str, spec: tt.VariantSpec, edits: tuple[str, ...]) -> str:
    """The TableTop MJCF text ``xml`` of ``spec`` with the static-look ``edits`` (see the module doc) applied."""
    assets, walls = "", ""
    if "no_machine" in edits:
        xml, n = re.subn(r'\s*<body name="coffee_machine".*?</body>', "", xml, count=1, flags=re.S)
        if n != 1:
            raise ValueError("scene edit no_machine: the body 'coffee_machine' is not in the TableTop MJCF")
    if "checker_table" in edits:
        table = np.asarray(spec.colors["table"][:3])
        assets += (
            f'<texture name="sf_table" type="2d" builtin="checker" width="64" height="64" rgb1="{_rgb(table)}" '
            f'rgb2="{_rgb(table * 0.72)}"/><material name="sf_table_mat" texture="sf_table" texrepeat="6 6"/>'
        )
        xml, n = re.subn(
            r'(<geom name="table"[^>]*?)rgba="[^"]*"', r'\1material="sf_table_mat"', xml, count=1
        )
        if n != 1:
            raise ValueError(
                "scene edit checker_table: the geom 'table' (with an rgba) is not in the TableTop MJCF"
            )
    if "backdrop" in edits:
        pos, target = np.asarray(spec.camera_pos, float), np.asarray(spec.camera_target, float)
        away = (target - pos)[:2] / np.linalg.norm((target - pos)[:2])  # horizontal, from the camera
        centre = target[:2] + away * 0.75
        yaw = float(np.arctan2(away[1], away[0]) - np.pi / 2)  # the box's thin y axis along ``away``
        assets += (
            f'<texture name="sf_wall" type="2d" builtin="checker" width="64" height="64" rgb1="{_rgb(_WALL_RGB[0])}" '
            f'rgb2="{_rgb(_WALL_RGB[1])}"/><material name="sf_wall_mat" texture="sf_wall" texrepeat="8 5"/>'
        )
        walls = (
            f'<geom name="sf_backdrop" type="box" size="1.6 0.02 1.0" pos="{centre[0]:.4g} {centre[1]:.4g} 0.25" '
            f'euler="0 0 {yaw:.4g}" material="sf_wall_mat" contype="0" conaffinity="0"/>'
        )
    if assets:
        xml = xml.replace("<asset>", "<asset>" + assets, 1)
    if walls:
        xml = xml.replace("</worldbody>", walls + "\n  </worldbody>", 1)
    return xml


@contextlib.contextmanager
def scene_edits(variant: int, edits: tuple[str, ...]):
    """While active, ``tt.build_tabletop_xml(variant, ...)`` (what the workspace prompts are filmed in) returns
    the scene with ``edits``; other variants and the env itself are untouched."""
    original = tt.build_tabletop_xml

    def edited(v, *args, **kwargs):
        xml = original(v, *args, **kwargs)
        return edit_scene_xml(xml, tt.VARIANTS[int(v)], edits) if int(v) == variant and edits else xml

    tt.build_tabletop_xml = edited
    try:
        yield
    finally:
        tt.build_tabletop_xml = original


def wild_prompts() -> PromptVideos:
    if not WILD_PROMPTS.is_file():
        raise FileNotFoundError(
            f"'{WILD_PROMPTS}' is missing: cache the held-out wild prompts first with "
            "`python -m eval.bridge.cache_human_clips prompts_wild 10 500000`."
        )
    return cached_prompts(WILD_PROMPTS, "wild")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--encoders", nargs="+", required=True, help="NAME:SEED=DIR (train_encoder outputs)")
    parser.add_argument("--variants", type=int, nargs="+", default=[1])
    parser.add_argument("--factors", nargs="+", default=list(FACTORS), choices=FACTORS)
    parser.add_argument("--json", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.json.exists():
        raise FileExistsError(
            f"'{args.json}' exists: pass another --json or move it away (it is never overwritten)."
        )
    encoders = {}
    for item in args.encoders:
        name, _, path = item.partition("=")
        if not (Path(path) / "metrics.json").is_file():
            raise FileNotFoundError(
                f"--encoders {item}: '{path}/metrics.json' is missing (a train_encoder output?)"
            )
        encoders[name] = Path(path)
    wild = wild_prompts()
    sets = {}
    for v in args.variants:
        for factor in args.factors:
            with scene_edits(v, _EDITS[factor]):
                sets[(v, factor)] = workspace_prompts(v)
            print(f"filmed variant {v}, {factor}", flush=True)
    cells = []
    for name, enc in encoders.items():
        classes = json.loads((enc / "metrics.json").read_text())["classes"]
        sims = {s.name: s for s in load_similarities(enc, ["vip", "class_probs"])}
        vip = sims["vip"]
        wild_emb = vip.embed(wild.videos)
        for (v, factor), prompts in sets.items():
            probs = np.asarray(sims["class_probs"].embed(prompts.videos))
            scores = vip.scores(wild_emb, vip.embed(prompts.videos))
            cell = {"encoder": name, "variant": v, "factor": factor,
                    "prompt_top1": prompt_top1(probs, prompts.tasks, classes),
                    "wild_to_workspace_humans": cross_scene_precision(scores, wild.tasks, prompts.tasks, K),
                    "predicted": [classes[i] for i in probs.argmax(1)]}  # fmt: skip
            cells.append(cell)
            print(name, v, f"{factor:14s}", "top1", {t[:6]: round(x, 2) for t, x in cell["prompt_top1"].items()},
                  "hop", {t[:6]: round(x, 2) for t, x in cell["wild_to_workspace_humans"].items()}, flush=True)  # fmt: skip
    summary = {}
    for factor in args.factors:
        mine = [c for c in cells if c["factor"] == factor]
        summary[factor] = {
            "prompt_top1": float(np.mean([np.mean(list(c["prompt_top1"].values())) for c in mine])),
            "first_hop": float(
                np.mean([np.mean(list(c["wild_to_workspace_humans"].values())) for c in mine])
            ),
        }
        print(f"{factor:14s} mean over encoders, variants and tasks: prompt top-1 {summary[factor]['prompt_top1']:.2f}"
              f", first hop {summary[factor]['first_hop']:.2f} (chance 0.33)")  # fmt: skip
    out = {"description": __doc__.strip().split("\n\n")[0].replace("\n", " "), "k": K, "chance": 1 / 3,
           "factors": {f: list(_EDITS[f]) for f in args.factors}, "prompts_per_task": len(wild.videos) // 3,
           "encoders": {n: str(p) for n, p in encoders.items()}, "summary": summary, "cells": cells,
           **provenance("eval.bridge.scene_factors", argv)}  # fmt: skip
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1))
    print("wrote", args.json)


if __name__ == "__main__":
    main()
