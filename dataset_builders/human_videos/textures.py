"""Procedural surface textures (table tops, walls, object skins) as small RGB arrays.

MuJoCo's builtin textures (checker, gradient, flat) give little variety, so every scene declares its
textures as ``builtin="flat"`` buffers of :data:`TEXTURE_SIZE` pixels and the generator overwrites
``model.tex_data`` with one of these recipes before the render context uploads them. Recipes are named
so that a split can hold some of them out (see ``styles.py``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

TEXTURE_SIZE = 64


def _smooth_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """(size, size) float in [0, 1]: bilinear upsampling of a (cells, cells) random grid, tiling."""
    grid = rng.random((cells, cells))
    coords = np.arange(size) * cells / size
    i0 = np.floor(coords).astype(int)
    f = coords - i0
    i1 = (i0 + 1) % cells
    rows = grid[i0][:, i0] * (1 - f)[None, :] + grid[i0][:, i1] * f[None, :]
    rows1 = grid[i1][:, i0] * (1 - f)[None, :] + grid[i1][:, i1] * f[None, :]
    return rows * (1 - f)[:, None] + rows1 * f[:, None]


def _mix(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per-pixel blend of colours ``a`` and ``b`` (3,) by weights ``w`` (S, S) -> (S, S, 3)."""
    return a[None, None, :] * (1 - w[..., None]) + b[None, None, :] * w[..., None]


def _wood(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    y = np.arange(s)[:, None] / s
    warp = _smooth_noise(rng, s, 4) * rng.uniform(1.0, 3.0)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (y * rng.integers(3, 9) + warp))
    return _mix(c1, c2, rings**2 * np.ones((1, s)))


def _checker(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    n = int(rng.choice([2, 4, 8]))
    idx = np.arange(s) * n // s
    return _mix(c1, c2, ((idx[:, None] + idx[None, :]) % 2).astype(float))


def _noise(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    w = 0.6 * _smooth_noise(rng, s, 8) + 0.4 * _smooth_noise(rng, s, 16)
    return _mix(c1, c2, w)


def _stripes(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    n = int(rng.integers(2, 8))
    x = np.arange(s)[None, :] * n / s
    w = ((x % 1.0) < rng.uniform(0.3, 0.7)).astype(float) * np.ones((s, 1))
    return _mix(c1, c2, w)


def _grid(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    n = int(rng.choice([2, 4, 8]))
    line = (np.arange(s) % (s // n)) < max(1, s // (n * 8))
    return _mix(c1, c2, (line[:, None] | line[None, :]).astype(float))


def _speckle(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    return _mix(c1, c2, (rng.random((s, s)) < rng.uniform(0.03, 0.15)).astype(float))


def _marble(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    x = np.arange(s)[None, :] / s
    turb = _smooth_noise(rng, s, 4) + 0.5 * _smooth_noise(rng, s, 8)
    return _mix(c1, c2, np.abs(np.sin(2 * np.pi * (x * 2 + turb * 1.5))) ** 0.5)


def _cloth(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    i = np.arange(s)
    weave = ((i[:, None] // 2 + i[None, :] // 2) % 2).astype(float) * 0.5
    return _mix(c1, c2, np.clip(weave + 0.3 * _smooth_noise(rng, s, 16), 0, 1))


def _gradient(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    return _mix(c1, c2, np.linspace(0, 1, s)[:, None] * np.ones((1, s)))


def _dots(rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, s: int) -> np.ndarray:
    n = int(rng.choice([4, 8]))
    period = s // n
    i = (np.arange(s) % period) - period / 2
    r = np.sqrt(i[:, None] ** 2 + i[None, :] ** 2)
    return _mix(c1, c2, (r < period * rng.uniform(0.2, 0.4)).astype(float))


RECIPES: dict[str, Callable[[np.random.Generator, np.ndarray, np.ndarray, int], np.ndarray]] = {
    "wood": _wood,
    "checker": _checker,
    "noise": _noise,
    "stripes": _stripes,
    "grid": _grid,
    "speckle": _speckle,
    "marble": _marble,
    "cloth": _cloth,
    "gradient": _gradient,
    "dots": _dots,
}


def make_texture(
    recipe: str, rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, size: int = TEXTURE_SIZE
) -> np.ndarray:
    """(size, size, 3) uint8 texture of ``recipe`` in colours ``c1``, ``c2`` (RGB floats in [0, 1])."""
    img = RECIPES[recipe](rng, np.asarray(c1, float), np.asarray(c2, float), size)
    return (np.clip(img, 0.0, 1.0) * 255).astype(np.uint8)
