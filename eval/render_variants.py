"""Render the four TableTop variants into ``docs/images/tabletop_variants.png`` (paper Fig. 2, left).

Top row: each variant at ``--size`` pixels from its camera at the first state of seed 0; bottom row:
the same frames at the env's default 96x96, what a policy sees.

    MUJOCO_GL=egl .venv/bin/python -m eval.render_variants [--out docs/images/tabletop_variants.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from lerobot_vip.envs.tabletop import VARIANTS
from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv


def first_frame(variant: int, size: tuple[int, int], seed: int = 0) -> np.ndarray:
    """(H, W, 3) uint8 image of ``variant`` after ``reset(seed)``."""
    env = TableTopEnv(variant=variant, image_size=size)
    try:
        return env.reset(seed=seed)[0]["pixels"]
    finally:
        env.close()


def render_variants(out: Path, size: int = 240) -> Path:
    """Write the labelled picture of every variant to ``out`` and return its path."""
    label_h = 22
    tiles = []
    for variant, spec in VARIANTS.items():
        big = Image.fromarray(first_frame(variant, (size, size)))
        small = Image.fromarray(first_frame(variant, (96, 96))).resize((size, size), Image.NEAREST)
        tile = Image.new("RGB", (size, 2 * size + label_h), "white")
        ImageDraw.Draw(tile).text((6, 5), f"variant {variant}: {spec.name}", fill="black")
        tile.paste(big, (0, label_h))
        tile.paste(small, (0, label_h + size))
        tiles.append(tile)
    gap = 6
    canvas = Image.new("RGB", (len(tiles) * (size + gap) - gap, tiles[0].height), "white")
    for i, tile in enumerate(tiles):
        canvas.paste(tile, (i * (size + gap), 0))
    out.parent.mkdir(parents=True, exist_ok=True)
    canvas.save(out)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images/tabletop_variants.png"))
    parser.add_argument("--size", type=int, default=240, help="pixels per side of the top-row images")
    args = parser.parse_args()
    print(render_variants(args.out, args.size))


if __name__ == "__main__":
    main()
