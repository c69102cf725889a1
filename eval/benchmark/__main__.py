"""``python -m eval.benchmark --size {smoke,demo,full} --out DIR [--rows ROW ...]``

The paper's tables on the TableTop benchmark, with controls and LeRobot's ACT and Diffusion beside ViP,
from nothing (generated human videos, the project's own encoders, random-play data) to DIR/REPORT.md.
Resumable: every artifact is reused and every measured cell is a file under DIR/cells/, so a killed run
rerun with the same command loses at most the cell (or the training) in progress. ``make demo`` runs
``--size demo``; ``python -m eval.benchmark.report DIR`` rewrites REPORT.md from DIR/results.json alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import time
from pathlib import Path

from eval.benchmark.cells import BENCHMARK_VERSION
from eval.benchmark.report import write_report
from eval.benchmark.runner import Benchmark
from eval.benchmark.sizes import ALL_ROWS, SIZES, BenchmarkSize, get_size
from eval.benchmark.stages import stage_times
from eval.provenance import provenance


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", default="demo", help=f"one of {sorted(SIZES)} (default demo)")
    parser.add_argument("--out", type=Path, default=None, help="default outputs/benchmark_<size>")
    parser.add_argument(
        "--rows", nargs="+", default=None, help=f"a subset of the size's rows: {', '.join(ALL_ROWS)}"
    )
    parser.add_argument(
        "--vip-args", default="", help="extra lerobot-train flags for every ViP training, e.g. "
        "'--policy.design=key_value --policy.value_aggregate=mean --policy.time_input=true' (recorded in results)",
    )  # fmt: skip
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=None,
        help="training seeds (encoder and policies) in place of the size's own, e.g. a second demo seed: --seeds 1",
    )  # fmt: skip
    args = parser.parse_args(argv)
    try:
        size = get_size(args.size)  # an unknown size is refused with the accepted names
    except ValueError as err:
        parser.error(str(err))
    unknown = [r for r in args.rows or () if r not in ALL_ROWS]
    if unknown:
        parser.error(f"unknown rows {unknown}: choose from {', '.join(ALL_ROWS)}")
    args.out = args.out or Path(f"outputs/benchmark_{size.name}")
    return args


def run_benchmark(
    size: BenchmarkSize, out: Path, rows: tuple[str, ...] | None, argv: list[str] | None
) -> Path:
    """Every cell of ``size`` not yet under ``out``, then results.json and REPORT.md; the report's path."""
    start = time.perf_counter()
    benchmark = Benchmark(size, out, rows)
    cells = benchmark.run()
    results = {
        "benchmark_version": BENCHMARK_VERSION,
        "size": size.name,
        "size_config": size.as_dict(),
        "rows": list(benchmark.rows),
        "provenance": provenance("eval.benchmark", argv),
        "minutes": (time.perf_counter() - start) / 60,
        "cells": cells,
        "stage_seconds": stage_times(out),  # what each artifact cost to make, for the report's time table
    }
    # every invocation of this --out (a resumed run is several), so the report can say what the whole run cost
    invocations = (
        json.loads((out / "invocations.json").read_text()) if (out / "invocations.json").exists() else []
    )
    invocations.append({"minutes": results["minutes"], "finished": time.strftime("%Y-%m-%d %H:%M:%S")})
    (out / "invocations.json").write_text(json.dumps(invocations, indent=1))
    results["invocations"] = invocations
    (out / "results.json").write_text(json.dumps(results, indent=1))
    report = write_report(out)
    print(report.read_text())
    print(f"benchmark ({size.name}) finished in {results['minutes']:.1f} min: {report}")
    return report


def main(argv: list[str] | None = None) -> Path:
    args = parse_args(argv)
    size = dataclasses.replace(get_size(args.size), vip_args=tuple(shlex.split(args.vip_args)))
    if args.seeds:
        size = dataclasses.replace(size, seeds=tuple(args.seeds))
    return run_benchmark(size, args.out, tuple(args.rows) if args.rows else None, argv)


if __name__ == "__main__":
    main()
