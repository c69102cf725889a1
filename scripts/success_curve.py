"""success(p) per task, for one or more designs, from ``eval.policy_ceiling --json`` files (issue 9).

success(p) is the policy's success when it is handed the aggregate of k library values of which round(p k) come
from episodes that do the task (``sweep_p<p>``; ``oracle_k`` is p = 1): the curve that says what translation
precision the bridge must reach. Each ``--series LABEL FILE [FILE ...]`` names a design and the ceiling files of
its checkpoints (several files of one checkpoint, e.g. a run with p = 0.25, 0.5 and one with p = 0, 0.75, are
merged by checkpoint path). Prints, per design, variant and task, the mean over checkpoints at each p, every
checkpoint's value, and the precision at which the mean first passes 50% (linear between measured p); draws one
panel per (variant, task) with a line per design; ``--json`` writes the same numbers.

    PYTHONPATH=. python -m scripts.success_curve \\
        --series trajectory outputs/bench_size/trajectory_seed0.json outputs/bench_size/trajectory_seed0_p0_p075.json \\
        --series occupancy outputs/bench_size/occupancy_seed0.json outputs/bench_size/occupancy_seed0_p0_p075.json \\
        --out docs/images/success_p.png

``--axis k`` draws ViP (Oracle, k) against k instead: the ``oracle_k`` cells of files evaluated at several
``--k`` (how many positives' values the aggregate averages), with the smallest k that passes 50%.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np
from PIL import Image

from eval.benchmark.plots import HEIGHT, WIDTH, line_plot
from eval.provenance import provenance, write_result

PASS_LEVEL = 50.0  # success %, the level the issue asks the crossing of
# success against translation precision p, or ViP (Oracle, k) against k: the axis and its title
AXIS_TITLES = {"precision": "translation precision p", "k": "k (positives averaged)"}
AXES = tuple(AXIS_TITLES)


def condition_precision(condition: str) -> float | None:
    """``oracle_k`` -> 1.0, ``sweep_p0.25`` -> 0.25; any other condition (random, library_mean, ...) -> None."""
    if condition == "oracle_k":
        return 1.0
    if condition.startswith("sweep_p"):
        return float(condition[len("sweep_p") :])
    return None


def cell_position(cell: dict, axis: str) -> float | None:
    """Where a ceiling cell sits on ``axis``: its precision p (``condition_precision``), or for ``k`` an
    ``oracle_k`` cell's k; None for a cell that is not on the axis."""
    if axis == "k":
        return float(cell["k"]) if cell["condition"] == "oracle_k" else None
    return condition_precision(cell["condition"])


def read_series(
    files: list[Path], axis: str = "precision"
) -> dict[tuple[int, str], dict[float, dict[str, float]]]:
    """Ceiling files -> {(variant, task): {x: {checkpoint: success %}}}, x the cell's position on ``axis``."""
    curves: dict[tuple[int, str], dict[float, dict[str, float]]] = defaultdict(lambda: defaultdict(dict))
    for path in files:
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such eval.policy_ceiling --json file.")
        result = json.loads(path.read_text())
        if "runs" not in result:
            raise ValueError(f"{path} holds no 'runs': is it an eval.policy_ceiling --json file?")
        for run in result["runs"]:
            for cell in run["cells"]:
                p = cell_position(cell, axis)
                if p is not None:
                    curves[(cell["variant"], cell["task"])][p][run["checkpoint"]] = 100.0 * cell["success"]
    return curves


def first_pass(points: list[tuple[float, float]], level: float = PASS_LEVEL) -> float | None:
    """The smallest p at which the piecewise-linear curve through ``points`` (p ascending) reaches ``level``."""
    if points and points[0][1] >= level:
        return points[0][0]
    for (p0, s0), (p1, s1) in zip(points, points[1:], strict=False):
        if s0 < level <= s1:
            return p0 + (level - s0) / (s1 - s0) * (p1 - p0)
    return None


def summarise(series: dict[str, list[Path]], axis: str = "precision") -> list[dict]:
    """{design: files} -> one row per (design, variant, task): the measured positions on ``axis`` (p, or k)
    ascending under the axis's name, the mean success over the checkpoints measured at each (one measured on fewer
    checkpoints is the mean of those; every checkpoint's value is kept beside it) and where that mean first passes
    50%."""
    rows = []
    for label, files in series.items():
        for (variant, task), by_p in sorted(read_series(files, axis).items()):
            ps = sorted(by_p)
            means = [float(np.mean(list(by_p[p].values()))) for p in ps]
            rows.append({
                "design": label, "variant": variant, "task": task, axis: ps, "success_mean": means,
                "success_per_checkpoint": [by_p[p] for p in ps],
                "checkpoints": sorted({c for p in ps for c in by_p[p]}),
                "passes_50_at": first_pass(list(zip(ps, means, strict=True))),
            })  # fmt: skip
    return rows


def draw(rows: list[dict], out: Path, axis: str = "precision") -> None:
    """One line_plot panel per (variant, task), a line per design, pasted into one grid image."""
    panels = sorted({(r["variant"], r["task"]) for r in rows})
    variants = sorted({v for v, _ in panels})
    tasks = sorted({t for _, t in panels})
    grid = Image.new("RGB", (WIDTH * len(tasks), HEIGHT * len(variants)), "white")
    with tempfile.TemporaryDirectory() as tmp:
        for variant, task in panels:
            lines = {
                r["design"]: list(zip(r[axis], r["success_mean"], strict=True))
                for r in rows
                if (r["variant"], r["task"]) == (variant, task)
            }
            first, *rest = lines
            png = line_plot(
                lines[first], Path(tmp) / "panel.png", AXIS_TITLES[axis], "success %",
                f"variant {variant}, {task}", more={d: lines[d] for d in rest}, label=first,
            )  # fmt: skip
            grid.paste(Image.open(png), (WIDTH * tasks.index(task), HEIGHT * variants.index(variant)))
    grid.save(out)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--series", nargs="+", action="append", required=True, metavar=("LABEL", "FILE"),
        help="a design's label, then its checkpoints' eval.policy_ceiling --json files",
    )  # fmt: skip
    parser.add_argument(
        "--axis", choices=AXES, default="precision",
        help="success against translation precision p (default), or ViP (Oracle, k) against k",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, default=None, help="the PNG to write (refused if it exists)")
    parser.add_argument("--json", type=Path, default=None, help="the numbers as JSON (refused if it exists)")
    args = parser.parse_args()
    if any(len(s) < 2 for s in args.series):
        parser.error("each --series needs a label and at least one file")
    for path in (args.out, args.json):
        if path is not None and path.exists():
            parser.error(f"{path} exists: remove it or choose another path (it is never overwritten)")
    try:
        rows = summarise({s[0]: [Path(f) for f in s[1:]] for s in args.series}, args.axis)
    except (FileNotFoundError, ValueError) as err:  # a missing or foreign file: named, no traceback
        parser.error(str(err))
    for r in rows:
        x = "p" if args.axis == "precision" else "k"
        crossing = "never" if r["passes_50_at"] is None else f"{x} = {r['passes_50_at']:.2f}"
        per_p = ", ".join(
            f"{x}={p:g}: {m:.0f} ({'/'.join(f'{v:.0f}' for v in per.values())})"
            for p, m, per in zip(r[args.axis], r["success_mean"], r["success_per_checkpoint"], strict=True)
        )
        print(f"{r['design']:12s} v{r['variant']} {r['task']:18s} {per_p}; passes 50% at {crossing}")
    if args.out is not None:
        draw(rows, args.out, args.axis)
        print(f"wrote {args.out}")
    if args.json is not None:
        inputs = []
        for series in args.series:
            for path in series[1:]:
                result = json.loads(Path(path).read_text())
                inputs.append({"design": series[0], "file": path, "command": result.get("command"),
                               "machine": result.get("machine")})  # fmt: skip
        write_result(args.json, {**provenance("scripts.success_curve"), "inputs": inputs, "rows": rows})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
