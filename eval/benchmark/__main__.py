"""``python -m eval.benchmark --size {smoke,demo,full} --out DIR [--rows ROW ...]``

The paper's tables on the TableTop benchmark, with controls and LeRobot's ACT and Diffusion beside ViP,
from nothing (generated human videos, the project's own encoders, random-play data) to DIR/REPORT.md.
Resumable: every artifact is reused and every measured cell is a file under DIR/cells/, so a killed run
rerun with the same command loses at most the cell (or the training) in progress. ``make demo`` runs
``--size demo``; ``python -m eval.benchmark.report DIR`` rewrites REPORT.md from DIR/results.json alone.

``--record REC`` keeps the run's record (benchmark.json, cells/, units/, media/, the stage times, results.json,
REPORT.md) in REC instead of DIR: a few MB, meant to be committed (the full size's is docs/results/benchmark_full),
so a run of many hours goes on across machines: on a machine that has REC but not DIR, the units REC records as
finished are skipped without rebuilding their artifacts, the others are built and measured.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import time
from pathlib import Path

from eval.benchmark.cells import BENCHMARK_VERSION, CellStore, atomic_write_json
from eval.benchmark.report import build_report, write_report
from eval.benchmark.runner import Benchmark
from eval.benchmark.sizes import ALL_ROWS, SIZES, BenchmarkSize, get_size
from eval.benchmark.stages import stage_times
from eval.provenance import machine, provenance


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", default="demo", help=f"one of {sorted(SIZES)} (default demo)")
    parser.add_argument("--out", type=Path, default=None, help="default outputs/benchmark_<size>")
    parser.add_argument(
        "--record", type=Path, default=None,
        help="where the cells, finished units, media and report go (default --out); commit it to carry a long run "
        "across machines",
    )  # fmt: skip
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
    parser.add_argument(
        "--partial-report", action="store_true",
        help="measure nothing: write REPORT_PARTIAL.md (and results_partial.json) from the cells an unfinished "
        "or running run has stored so far",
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


def recorded_stage_times(out: Path, record: Path) -> list[dict]:
    """What each artifact cost to make, for the report's time table: the stage times kept in
    ``record/stage_seconds.json`` by earlier machines, updated with this machine's (``out/logs``), written back."""
    path = record / "stage_seconds.json"
    kept = {s["stage"]: s for s in (json.loads(path.read_text()) if path.exists() else [])}
    kept.update({s["stage"]: s for s in stage_times(out)})
    merged = [kept[k] for k in sorted(kept)]
    if merged or path.exists():
        path.write_text(json.dumps(merged, indent=1))
    return merged


def read_json(path: Path, default):
    return json.loads(path.read_text()) if path.exists() else default


def read_invocations(out: Path) -> list[dict]:
    """Every invocation of this record so far (a resumed run is several; one killed before its end has
    ``finished: null`` and the minutes up to its last measured cell)."""
    return read_json(out / "invocations.json", [])


def run_benchmark(
    size: BenchmarkSize,
    out: Path,
    rows: tuple[str, ...] | None,
    argv: list[str] | None,
    record: Path | None = None,
) -> Path:
    """Every cell of ``size`` not yet in ``record`` (default ``out``), artifacts under ``out``, then results.json
    and REPORT.md in ``record``; the report's path."""
    start = time.perf_counter()
    record = record or out
    benchmark = Benchmark(size, out, rows, record)
    # this invocation's entry is kept up to date cell by cell, so a run killed on one machine and resumed on
    # another still counts the time it spent (up to its last cell)
    invocations = read_invocations(record)
    this = {
        "minutes": 0.0,
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "finished": None,
        "machine": machine(),
    }
    invocations.append(this)

    def keep_time() -> None:
        this["minutes"] = (time.perf_counter() - start) / 60
        atomic_write_json(record / "invocations.json", invocations)

    benchmark.store.on_measured = keep_time
    cells = benchmark.run()
    results = {
        "benchmark_version": BENCHMARK_VERSION,
        "size": size.name,
        "size_config": size.as_dict(),
        "rows": list(benchmark.rows),
        "provenance": provenance("eval.benchmark", argv),
        "minutes": (time.perf_counter() - start) / 60,
        "cells": cells,
        "stage_seconds": recorded_stage_times(out, record),  # what each artifact cost, for the time table
        "artifacts": read_json(record / "artifacts.json", {}),  # weight digests of every training
        "data_digests": read_json(record / "data_digests.json", {}),  # byte digests of the generated data
    }
    # every invocation of this record (a resumed run is several), so the report can say what the whole run cost
    this.update(minutes=results["minutes"], finished=time.strftime("%Y-%m-%d %H:%M:%S"))
    atomic_write_json(record / "invocations.json", invocations)
    results["invocations"] = invocations
    (record / "results.json").write_text(json.dumps(results, indent=1))
    report = write_report(record)
    print(report.read_text())
    print(f"benchmark ({size.name}) finished in {results['minutes']:.1f} min: {report}")
    return report


def partial_report(
    size: BenchmarkSize,
    out: Path,
    rows: tuple[str, ...] | None,
    argv: list[str] | None,
    record: Path | None = None,
) -> Path:
    """REPORT_PARTIAL.md in ``record`` (default ``out``) from the cells stored there so far (the same size and
    version required)."""
    record = record or out
    if not (record / "benchmark.json").is_file():
        raise SystemExit(
            f"'{record}' holds no benchmark run yet (no benchmark.json): start one with --out {out}."
        )
    cells = CellStore(record, size.name, size.as_dict()).all_cells()
    invocations = read_invocations(record)
    results = {
        "benchmark_version": BENCHMARK_VERSION, "size": size.name, "size_config": size.as_dict(),
        "rows": list(rows or size.rows), "provenance": provenance("eval.benchmark", argv), "partial": True,
        "minutes": float("nan"), "invocations": invocations, "cells": cells,
        "stage_seconds": recorded_stage_times(out, record),
        "artifacts": read_json(record / "artifacts.json", {}),
    }  # fmt: skip
    (record / "results_partial.json").write_text(json.dumps(results, indent=1))
    path = record / "REPORT_PARTIAL.md"
    path.write_text(build_report(results, record))
    print(path.read_text())
    print(f"partial report of {len(cells)} cells: {path}")
    return path


def keep_datasets_cache_in(out: Path) -> None:
    """Hugging Face ``datasets`` keeps an Arrow copy of every parquet dataset it loads (each play library a
    training reads: hundreds of MB), by default in ~/.cache/huggingface/datasets, where nothing removes it.
    A run keeps them in ``out/hf_datasets_cache`` (its stages inherit the variable), so deleting the run frees
    them; an HF_DATASETS_CACHE the user set wins. Before ``datasets`` is first imported, which reads it once."""
    os.environ.setdefault("HF_DATASETS_CACHE", str((out / "hf_datasets_cache").resolve()))


def main(argv: list[str] | None = None) -> Path:
    args = parse_args(argv)
    keep_datasets_cache_in(args.out)
    size = dataclasses.replace(get_size(args.size), vip_args=tuple(shlex.split(args.vip_args)))
    if args.seeds:
        size = dataclasses.replace(size, seeds=tuple(args.seeds))
    rows = tuple(args.rows) if args.rows else None
    if args.partial_report:
        return partial_report(size, args.out, rows, argv, args.record)
    return run_benchmark(size, args.out, rows, argv, args.record)


if __name__ == "__main__":
    main()
