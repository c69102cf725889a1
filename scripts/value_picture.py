"""A picture of what ViP (Oracle, k) hands the policy in each value representation (issue 9; evaluation labels).

Top-down view of the table (x right, y away from the robot). For each task, two panels:

- trajectory: the end-effector paths of 30 positives (grey) and the mean of all positives' 13-point plans (red),
  the value the trajectory representation hands over; the mug's start positions as blue dots (both panels);
- occupancy: the mean of all positives' occupancy (``episode_values.occupancy_flow``) in the lower z layer as
  shades of grey (darker = more time there) and their mean flow as red arrows, the value the occupancy
  representation hands over.

    PYTHONPATH=. python -m scripts.value_picture outputs/ensemble/play3000_s0v4 docs/images/values_v4.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from lerobot_vip.episode_values import (
    episode_frames_from_dataset_root,
    occupancy_bounds,
    occupancy_flow,
    resample_trajectory,
)

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
PANEL = 300  # pixels per panel side
MARGIN = 24


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("dataset", type=Path)
    parser.add_argument("out", type=Path, help="the PNG to write (refused if it exists)")
    parser.add_argument("--grid", default="8,8,2", help="occupancy cells per axis, a,b,c")
    args = parser.parse_args()
    if args.out.exists():
        raise SystemExit(f"{args.out} exists; remove it or give another path.")
    grid = tuple(int(c) for c in args.grid.split(","))
    outcomes_file = args.dataset / "meta" / "vip_episode_outcomes.json"
    if not outcomes_file.is_file():
        raise SystemExit(
            f"{outcomes_file} is missing: build the play dataset with dataset_builders.build_play_dataset."
        )
    episodes = json.loads(outcomes_file.read_text())["episodes"]
    _, frames = episode_frames_from_dataset_root(args.dataset, "observation.state")
    _, scene = episode_frames_from_dataset_root(args.dataset, "observation.environment_state")
    low, high = occupancy_bounds(frames, len(grid))
    pad = 0.1 * (high[:2] - low[:2])
    view_low, view_high = low[:2] - pad, high[:2] + pad

    def to_pixel(xy: np.ndarray, left: int, top: int) -> list[tuple[float, float]]:
        unit = (np.asarray(xy)[..., :2] - view_low) / (view_high - view_low)  # (..., 2) in [0, 1]
        return [(left + u * PANEL, top + (1 - v) * PANEL) for u, v in unit.reshape(-1, 2)]

    canvas = Image.new("RGB", (2 * PANEL + 3 * MARGIN, len(TASKS) * (PANEL + 2 * MARGIN)), "white")
    draw = ImageDraw.Draw(canvas)
    cells = np.stack(
        np.meshgrid(*[np.linspace(low[a], high[a], grid[a]) for a in range(len(grid))], indexing="ij"), -1
    ).reshape(-1, len(grid))  # (C, A), the order occupancy_flow uses
    width = (high - low) / np.maximum(np.array(grid) - 1, 1)
    for row, task in enumerate(TASKS):
        positives = [i for i, e in enumerate(episodes) if e["success"][task]]
        top = row * (PANEL + 2 * MARGIN) + MARGIN
        left_a, left_b = MARGIN, 2 * MARGIN + PANEL
        draw.text((left_a, top - 18), f"{task}: trajectory mean ({len(positives)} positives)", fill="black")
        draw.text((left_b, top - 18), f"{task}: occupancy and flow mean", fill="black")
        for left in (left_a, left_b):
            draw.rectangle([left, top, left + PANEL, top + PANEL], outline="black")
        for i in positives[:30]:
            draw.line(to_pixel(frames[i][:, :2], left_a, top), fill=(190, 190, 190), width=1)
        plan = np.mean([resample_trajectory(frames[i], 13) for i in positives], axis=0)  # (13, S)
        draw.line(to_pixel(plan[:, :2], left_a, top), fill=(220, 30, 30), width=3)
        value = np.mean([occupancy_flow(frames[i], grid, low, high) for i in positives], axis=0)
        occupancy, flow = value[: len(cells)], value[len(cells) :].reshape(len(cells), len(grid))
        lower = cells[:, 2] == cells[:, 2].min() if len(grid) > 2 else np.ones(len(cells), bool)
        shade = occupancy[lower] / occupancy[lower].max()
        for centre, s in zip(cells[lower], shade, strict=True):
            ((cx, cy),) = to_pixel(centre[:2], left_b, top)
            half = PANEL * width[:2] / (view_high - view_low) / 2
            grey = int(255 - 200 * s)
            draw.rectangle([cx - half[0], cy - half[1], cx + half[0], cy + half[1]], fill=(grey, grey, grey))
        scale = 0.45 / max(np.abs(flow[lower][:, :2]).max(), 1e-9)  # the longest arrow: 0.45 cells
        for centre, f in zip(cells[lower], flow[lower], strict=True):
            start = centre[:2]
            end = start + scale * f[:2] * width[:2]
            draw.line(to_pixel(np.stack([start, end]), left_b, top), fill=(220, 30, 30), width=2)
            ((ex, ey),) = to_pixel(end, left_b, top)
            draw.ellipse([ex - 2, ey - 2, ex + 2, ey + 2], fill=(220, 30, 30))
        for i in positives:  # the mug's start positions, on top of both panels
            for left in (left_a, left_b):
                ((x, y),) = to_pixel(scene[i][0, :2], left, top)
                draw.ellipse([x - 2, y - 2, x + 2, y + 2], fill=(60, 90, 220))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    canvas.save(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
