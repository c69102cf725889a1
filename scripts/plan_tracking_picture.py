"""A picture of where the hand went against the plan it was handed (issue 9; from plan_tracking_probe results).

Top-down view of the table (x right, y away from the robot), one panel per result file of
``scripts/plan_tracking_probe.py``: the plan's mean path (dashed: one window's plan, ViP (Oracle, 1); solid red: the
aggregate of k, ViP (Oracle, k)) and the hand's mean path under each (grey and blue), both over the window's frames
(the reach, then the segment; a dot at the reach's end), and the task's object where the variant puts it (the mug, or
the faucet lever's tip), so that a reader sees at once whether the policy follows the aggregate and where that
leaves the hand.

    PYTHONPATH=. python -m scripts.plan_tracking_picture docs/images/plan_tracking.png RUN.json [RUN.json ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

PANEL = 320  # pixels per panel side
MARGIN = 28
VIEW = 0.36  # metres across a panel, centred on the object
COLOURS = {  # (plan, hand) per condition
    "oracle_1": ((150, 150, 150), (90, 90, 90)),
    "oracle_k": ((220, 30, 30), (30, 80, 220)),
}


def object_xy(task: str, variant: int) -> tuple[float, float]:
    """Where ``task``'s object stands in ``variant`` (nominal, before the per-episode jitter): the mug's centre for
    the cup, the faucet lever's tip for the faucet, the drawer's front for the drawer."""
    from lerobot_vip.envs.tabletop.scene import FAUCET_LEVER_LENGTH, check_variant

    spec = check_variant(variant)
    if task.startswith("push_cup"):
        return spec.mug_xy
    if task.startswith("turn_faucet"):
        return spec.faucet_xy[0], spec.faucet_xy[1] - FAUCET_LEVER_LENGTH
    return spec.drawer_xy


def draw_panel(result: dict) -> Image.Image:
    """One PANEL x PANEL picture of ``result``, centred on its object (what leaves the panel is cut off)."""
    centre = np.asarray(object_xy(result["task"], result["variant"]))
    panel = Image.new("RGB", (PANEL, PANEL), "white")
    draw = ImageDraw.Draw(panel)

    def to_pixel(xy: np.ndarray) -> list[tuple[float, float]]:
        u = (xy[:, :2] - centre) / VIEW + 0.5  # (N, 2) in [0, 1] across the panel
        return [(a * PANEL, (1 - b) * PANEL) for a, b in u]  # y away from the robot: up

    (ox, oy), r = to_pixel(centre[None])[0], 0.03 / VIEW * PANEL
    draw.ellipse([ox - r, oy - r, ox + r, oy + r], outline=(0, 140, 0), width=2)
    reach = int(result["steps"]["reach end"])
    lines = []
    for condition, row in result["conditions"].items():
        plan_colour, hand_colour = COLOURS.get(condition, ((0, 0, 0), (0, 0, 0)))
        plan, hand = np.asarray(row["plan_path_mean"]), np.asarray(row["hand_path_mean"])
        draw.line(to_pixel(plan), fill=plan_colour, width=3 if condition == "oracle_k" else 1)
        draw.line(to_pixel(hand), fill=hand_colour, width=2)
        for path, colour in ((plan, plan_colour), (hand, hand_colour)):
            (px, py) = to_pixel(path[reach : reach + 1])[0]
            draw.ellipse([px - 3, py - 3, px + 3, py + 3], fill=colour)
        lines.append(f"{condition}: {100 * row['success']:.0f}%")
    draw.text((4, PANEL - 16), "; ".join(lines), fill="black")
    draw.rectangle([0, 0, PANEL - 1, PANEL - 1], outline="black")
    return panel


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out", type=Path, help="the PNG to write (refused if it exists)")
    p.add_argument("runs", type=Path, nargs="+", help="plan_tracking_probe --json results")
    args = p.parse_args(argv)
    if args.out.exists():
        raise SystemExit(f"'{args.out}' exists; remove it or pass another path.")
    results = []
    for path in args.runs:
        result = json.loads(path.read_text())
        if not all("hand_path_mean" in row for row in result.get("conditions", {}).values()):
            raise SystemExit(
                f"'{path}' is not a plan_tracking_probe result with its mean paths; rerun the probe."
            )
        results.append(result)
    columns = min(len(results), 2)
    rows = (len(results) + columns - 1) // columns
    canvas = Image.new(
        "RGB", (columns * (PANEL + MARGIN) + MARGIN, rows * (PANEL + 2 * MARGIN) + 2 * MARGIN), "white"
    )
    draw = ImageDraw.Draw(canvas)
    draw.text(
        (MARGIN, 6),
        "plan (grey: one window's, red: the aggregate of k) and the hand under it (dark grey, blue); dot: the "
        "reach's end; green: the object",
        fill="black",
    )
    for i, (path, result) in enumerate(zip(args.runs, results, strict=True)):
        left = MARGIN + (i % columns) * (PANEL + MARGIN)
        top = 2 * MARGIN + (i // columns) * (PANEL + 2 * MARGIN)
        title = f"{path.stem}: {result['task']}, v{result['variant']}, {result['value_aggregate']} of {result['k']}"
        draw.text((left, top - 22), title[:60], fill="black")
        canvas.paste(draw_panel(result), (left, top))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    canvas.save(args.out)
    print(f"wrote {args.out} ({len(results)} panels)")


if __name__ == "__main__":
    main()
