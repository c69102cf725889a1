"""Scene styles and how the splits partition them (issue 4, "Splits").

A *style* is the set of discrete look factors of one clip: table and wall texture recipes, the target
object's hue bin and shape variant, the hand's skin (or glove) and sleeve, and the camera's azimuth and
elevation bins. Continuous values (exact colours, sizes, distances, lights) are drawn inside those bins.

- ``train`` and ``validation`` draw every factor from the training pools; a stable hash of the full
  factor tuple decides which of the two a style belongs to, so they never share a style.
- ``prompts_wild`` draws every factor from the held-out pools (textures, hues, hands, viewpoints and
  object variants never used in training): the paper's in-the-wild prompts.
- ``prompts_workspace`` is filmed in the TableTop scene (``workspace.py``); its style is the TableTop
  variant, which no wild split uses.
"""

from __future__ import annotations

import colorsys
import json
import zlib
from dataclasses import dataclass

import numpy as np

SPLITS = ("train", "validation", "prompts_wild", "prompts_workspace")
WILD_SPLITS = ("train", "validation", "prompts_wild")
VALIDATION_HASH_MOD = 8  # one style in eight belongs to validation

TEXTURE_RECIPES = (
    "wood",
    "checker",
    "noise",
    "stripes",
    "grid",
    "speckle",
    "marble",
    "cloth",
    "gradient",
    "dots",
)
HELDOUT_TABLE_TEXTURES = ("marble", "dots", "cloth")
HELDOUT_WALL_TEXTURES = ("wood", "grid")

N_HUE_BINS = 12  # 30 degrees each
HELDOUT_HUE_BINS = (1, 5, 9)

# skin tones (light to dark) then gloves; held-out hands include a skin tone and a glove
HAND_LOOKS = (
    (0.96, 0.80, 0.69),
    (0.92, 0.72, 0.58),
    (0.85, 0.64, 0.50),
    (0.76, 0.55, 0.40),
    (0.62, 0.43, 0.30),
    (0.48, 0.32, 0.22),
    (0.36, 0.24, 0.16),
    (0.27, 0.18, 0.12),
    (0.25, 0.45, 0.85),  # blue nitrile glove
    (0.10, 0.10, 0.10),  # black glove
    (0.90, 0.90, 0.85),  # white cotton glove
)
HELDOUT_HAND_LOOKS = (2, 6, 10)
SLEEVES = (
    (0.15, 0.20, 0.45),
    (0.60, 0.10, 0.12),
    (0.20, 0.45, 0.20),
    (0.85, 0.85, 0.85),
    (0.10, 0.10, 0.10),
    (0.55, 0.45, 0.30),
    (0.85, 0.55, 0.15),
    (0.45, 0.20, 0.55),
    (0.30, 0.60, 0.75),
    (0.95, 0.80, 0.20),
)
HELDOUT_SLEEVES = (3, 7)

AZIMUTH_BINS = tuple((-60.0 + 12.0 * i, -48.0 + 12.0 * i) for i in range(10))  # degrees
HELDOUT_AZIMUTH_BINS = (1, 5, 8)
ELEVATION_BINS = ((15.0, 25.0), (25.0, 35.0), (35.0, 45.0), (45.0, 55.0), (55.0, 68.0))
HELDOUT_ELEVATION_BINS = (3,)

# shape variants of each object family; the last one of each is held out for prompts_wild
OBJECT_VARIANTS = {
    "drawer": ("bar", "cutout", "knob"),
    "lidbox": ("plain", "tab", "chest"),
    "door": ("bar", "knob"),
    "movable": ("cup", "bottle", "box", "can", "mug"),
    "tap": ("lever", "paddle", "cross"),
}


def _split_pool(values: tuple, heldout: tuple, held: bool) -> tuple:
    return tuple(v for v in values if (v in heldout) == held)


@dataclass(frozen=True)
class StylePool:
    """The factor values a split may use."""

    table_textures: tuple[str, ...]
    wall_textures: tuple[str, ...]
    hue_bins: tuple[int, ...]
    hand_looks: tuple[int, ...]
    sleeves: tuple[int, ...]
    azimuth_bins: tuple[int, ...]
    elevation_bins: tuple[int, ...]
    variants: dict[str, tuple[str, ...]]


def style_pool(split: str) -> StylePool:
    """Factor pool of a wild split: training pools for train/validation, held-out for prompts_wild."""
    if split not in WILD_SPLITS:
        raise ValueError(f"split={split!r}: wild styles exist for {WILD_SPLITS} only")
    held = split == "prompts_wild"
    return StylePool(
        table_textures=_split_pool(TEXTURE_RECIPES, HELDOUT_TABLE_TEXTURES, held),
        wall_textures=_split_pool(TEXTURE_RECIPES, HELDOUT_WALL_TEXTURES, held),
        hue_bins=_split_pool(tuple(range(N_HUE_BINS)), HELDOUT_HUE_BINS, held),
        hand_looks=_split_pool(tuple(range(len(HAND_LOOKS))), HELDOUT_HAND_LOOKS, held),
        sleeves=_split_pool(tuple(range(len(SLEEVES))), HELDOUT_SLEEVES, held),
        azimuth_bins=_split_pool(tuple(range(len(AZIMUTH_BINS))), HELDOUT_AZIMUTH_BINS, held),
        elevation_bins=_split_pool(tuple(range(len(ELEVATION_BINS))), HELDOUT_ELEVATION_BINS, held),
        variants={f: (v[-1:] if held else v[:-1]) for f, v in OBJECT_VARIANTS.items()},
    )


def style_key(style: dict) -> str:
    """Canonical string of a style's factors (the identity the split tests compare)."""
    return json.dumps({k: style[k] for k in sorted(style) if k != "key"}, sort_keys=True)


def is_validation_style(style: dict) -> bool:
    return zlib.crc32(style_key(style).encode()) % VALIDATION_HASH_MOD == 0


def sample_style(rng: np.random.Generator, split: str, family: str) -> dict:
    """Draw the discrete look factors of one clip of ``split`` whose target belongs to ``family``.

    train and validation redraw until the style's hash lands on their side, so the two never share one.
    """
    pool = style_pool(split)
    for _ in range(1000):
        style = {
            "table_texture": str(rng.choice(pool.table_textures)),
            "wall_texture": str(rng.choice(pool.wall_textures)),
            "hue_bin": int(rng.choice(pool.hue_bins)),
            "hand_look": int(rng.choice(pool.hand_looks)),
            "sleeve": int(rng.choice(pool.sleeves)),
            "azimuth_bin": int(rng.choice(pool.azimuth_bins)),
            "elevation_bin": int(rng.choice(pool.elevation_bins)),
            "family": family,
            "variant": str(rng.choice(pool.variants[family])),
        }
        if split == "prompts_wild" or is_validation_style(style) == (split == "validation"):
            style["key"] = style_key(style)
            return style
    raise RuntimeError("could not draw a style for split " + split)  # unreachable in practice


def hue_colour(rng: np.random.Generator, hue_bin: int, sat: tuple = (0.45, 0.9), val: tuple = (0.45, 0.95)):
    """An RGB colour (3,) whose hue lies in ``hue_bin`` (of :data:`N_HUE_BINS`)."""
    h = (hue_bin + rng.random()) / N_HUE_BINS
    return np.array(colorsys.hsv_to_rgb(h, rng.uniform(*sat), rng.uniform(*val)))


def pool_colour(rng: np.random.Generator, hue_bins: tuple[int, ...], sat=(0.1, 0.7), val=(0.3, 0.95)):
    """A colour from any hue bin of a split's pool (scenery, distractors)."""
    return hue_colour(rng, int(rng.choice(hue_bins)), sat, val)
