"""Small PNG plots drawn with Pillow (the project carries no plotting library): a line and a scatter."""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

WIDTH, HEIGHT, MARGIN = 640, 420, 60


def _axes(title: str, x_label: str, y_label: str, x_range: tuple[float, float], y_range: tuple[float, float]):
    image = Image.new("RGB", (WIDTH, HEIGHT), "white")
    draw = ImageDraw.Draw(image)
    x0, y0, x1, y1 = MARGIN, HEIGHT - MARGIN, WIDTH - 20, 40
    draw.line([(x0, y0), (x1, y0)], fill="black")
    draw.line([(x0, y0), (x0, y1)], fill="black")
    draw.text((MARGIN, 12), title, fill="black")
    draw.text((MARGIN, HEIGHT - 25), x_label, fill="black")
    draw.text((4, 24), y_label, fill="black")
    (xa, xb), (ya, yb) = x_range, y_range
    xb, yb = (xb if xb > xa else xa + 1), (yb if yb > ya else ya + 1)
    for i in range(5):  # ticks
        fx, fy = xa + (xb - xa) * i / 4, ya + (yb - ya) * i / 4
        px, py = x0 + (x1 - x0) * i / 4, y0 - (y0 - y1) * i / 4
        draw.line([(px, y0), (px, y0 + 4)], fill="black")
        draw.text((px - 10, y0 + 8), f"{fx:.3g}", fill="black")
        draw.line([(x0 - 4, py), (x0, py)], fill="black")
        draw.text((x0 - 40, py - 6), f"{fy:.3g}", fill="black")

    def to_pixel(x: float, y: float) -> tuple[float, float]:
        return x0 + (x - xa) / (xb - xa) * (x1 - x0), y0 - (y - ya) / (yb - ya) * (y0 - y1)

    return image, draw, to_pixel


COLOURS = ((31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189))


def line_plot(
    points: list[tuple[float, float]], path: Path, x_label: str, y_label: str, title: str,
    more: dict[str, list[tuple[float, float]]] | None = None, label: str | None = None,
) -> Path:  # fmt: skip
    """Points joined in x order (y None is skipped); x on a plain axis from 0. ``more``: further named series
    on the same axes, each in its own colour, with a legend (``label`` names the first)."""
    series = [(label, points), *(more or {}).items()]
    series = [(name, sorted((x, y) for x, y in pts if y is not None)) for name, pts in series]
    every = [p for _, pts in series for p in pts]
    xs, ys = [p[0] for p in every] or [1], [p[1] for p in every] or [0]
    image, draw, to_pixel = _axes(title, x_label, y_label, (0, max(xs)), (0, max(100, max(ys))))
    for i, (name, pts) in enumerate(series):
        colour = COLOURS[i % len(COLOURS)]
        pixels = [to_pixel(x, y) for x, y in pts]
        if len(pixels) >= 2:
            draw.line(pixels, fill=colour, width=2)
        for px, py in pixels:
            draw.ellipse([px - 4, py - 4, px + 4, py + 4], fill=colour)
        if name and len(series) > 1:  # legend, top right
            draw.rectangle([WIDTH - 200, 44 + 16 * i, WIDTH - 190, 54 + 16 * i], fill=colour)
            draw.text((WIDTH - 184, 42 + 16 * i), name, fill="black")
    image.save(path)
    return Path(path)


def scatter_plot(
    points: list[tuple[float, float]], path: Path, x_label: str, y_label: str, title: str,
    references: list[tuple[float, float]] = (),
) -> Path:  # fmt: skip
    """Points (red circles) and reference points (blue squares) on x in [0, 1] and y in [0, 100]."""
    image, draw, to_pixel = _axes(title, x_label, y_label, (0, 1), (0, 100))
    for x, y in references:
        px, py = to_pixel(x, y)
        draw.rectangle([px - 4, py - 4, px + 4, py + 4], outline=(31, 119, 180), width=2)
    for x, y in points:
        px, py = to_pixel(x, y)
        draw.ellipse([px - 4, py - 4, px + 4, py + 4], outline=(214, 39, 40), width=2)
    image.save(path)
    return Path(path)
