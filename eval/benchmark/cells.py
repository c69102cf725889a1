"""The benchmark's results, one JSON file per cell, so a killed run loses at most the cell in progress.

A cell is one measured number: a row (method), a variant, a task, a training seed and, for prompted rows, a
tier and a prompt. ``CellStore`` writes each cell atomically (``.tmp`` then rename) under ``<out>/cells/``
and skips cells already there; ``<out>/benchmark.json`` records the size and the benchmark's version, and a
rerun into the same folder with another size or version is refused instead of mixing results. The one change a
rerun may bring is rows added to the size since the run started (a new row's cells mean nothing else): the
manifest then records them (``rows_added``) and the run measures them beside the stored cells.

A unit is every cell of one (training seed, variant). When a unit has run to its end, ``<out>/units/<unit>.json``
lists its cells and the rows it measured; a rerun skips a unit whose listed cells are all stored and whose rows
cover the rows wanted now, without building any of its artifacts. That is what carries a long run across machines:
the record (this folder) is small enough to commit, the artifacts (play data, checkpoints) are rebuilt for the
units still to do only, and within an unfinished unit only for the cells still to measure: a training (or a
library) whose cells are all stored is not made again (``CellStore.stored``).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

# Bump when a cell's meaning changes (seeds, protocol, row definitions): old results are then refused.
BENCHMARK_VERSION = 1


class BenchmarkMismatchError(RuntimeError):
    """An output folder that holds another size's or another version's results."""


def _rows_added(have: dict, wanted: dict) -> list[str]:
    """The rows ``wanted`` adds to the run recorded in ``have``, when that is the only difference (the same
    version, size and every other size field; every stored row still wanted); else []."""
    have_config, wanted_config = dict(have.get("size_config", {})), dict(wanted["size_config"])
    have_rows, wanted_rows = have_config.pop("rows", []), wanted_config.pop("rows", [])
    same_otherwise = (
        have.get("benchmark_version") == wanted["benchmark_version"]
        and have.get("size") == wanted["size"]
        and have_config == wanted_config
    )
    if not same_otherwise or not set(have_rows) <= set(wanted_rows):
        return []
    return [r for r in wanted_rows if r not in have_rows]


def cell_id(
    row: str, variant: int, task: str, seed: int | None = None, tier: str = "", prompt: int | None = None
) -> str:
    """A cell's file stem: ``vip/v1/s0/close_drawer/wild/p0`` (parts that do not apply are left out)."""
    parts = [row, f"v{variant}"]
    if seed is not None:
        parts.append(f"s{seed}")
    parts.append(task)
    if tier:
        parts.append(tier)
    if prompt is not None:
        parts.append(f"p{prompt}")
    return "/".join(parts)


class CellStore:
    """``<out>/cells/<cell id>.json``, written once each."""

    def __init__(self, out: Path, size_name: str, size_config: dict):
        self.out = Path(out)
        self.root = self.out / "cells"
        manifest = self.out / "benchmark.json"
        wanted = {"benchmark_version": BENCHMARK_VERSION, "size": size_name, "size_config": size_config}
        wanted = json.loads(json.dumps(wanted))  # as it reads back (tuples become lists)
        if manifest.exists():
            have = json.loads(manifest.read_text())
            added = _rows_added(have, wanted)
            if added:
                print(f"'{self.out}': rows added to size {size_name!r} since this run started: {added}")
                have = {**wanted, "rows_added": sorted({*have.get("rows_added", []), *added})}
                atomic_write_json(manifest, have)
            if {k: v for k, v in have.items() if k != "rows_added"} != wanted:
                what = (
                    f"size {have.get('size')!r}"
                    if have.get("size") != size_name
                    else f"benchmark version {have.get('benchmark_version')}"
                    if have.get("benchmark_version") != BENCHMARK_VERSION
                    else "another configuration of this size"
                )
                raise BenchmarkMismatchError(
                    f"'{self.out}' holds results of {what}, not of size {size_name!r} at benchmark version "
                    f"{BENCHMARK_VERSION}: pass another --out, or move that folder away to start over."
                )
        else:
            self.out.mkdir(parents=True, exist_ok=True)
            atomic_write_json(manifest, wanted)
        self.root.mkdir(parents=True, exist_ok=True)
        self.seen: list[str] = []  # every cell id read or measured by this process, in order (for units)
        self.digests: dict[str, str] = {}  # artifact -> digest of the weights this process trained or reused
        self.on_measured: Callable[[], None] | None = None  # called after each newly measured cell

    def path(self, cid: str) -> Path:
        return self.root / f"{cid}.json"

    def get(self, cid: str) -> dict | None:
        path = self.path(cid)
        return json.loads(path.read_text()) if path.exists() else None

    def get_or_run(self, cid: str, measure: Callable[[], dict[str, Any]]) -> dict:
        """The stored cell, or ``measure()`` stored as the cell (with its id and the benchmark version)."""
        cell = self.get(cid)
        self.seen.append(cid)
        if cell is None:
            cell = {"cell": cid, "benchmark_version": BENCHMARK_VERSION, **measure()}
            provenance = self.provenance(cell)
            if provenance:
                cell["artifacts"] = provenance
            atomic_write_json(self.path(cid), cell)
            if self.on_measured is not None:
                self.on_measured()
        return cell

    def provenance(self, cell: dict) -> dict[str, str]:
        """The weight digests a newly measured cell was measured with: every artifact of its training seed
        (``s<seed>/...``: the encoders) and of its unit (``s<seed>_v<variant>/...``: the trainings) this process
        has trained or reused so far. A superset of what the cell read (a resumed unit builds all it needs
        before measuring), enough to tell which of two trainings of one artifact a cell came from."""
        seed, variant = cell.get("seed"), cell.get("variant")
        if seed is None:
            return {}
        prefixes = (f"s{seed}/", f"s{seed}_v{variant}/")
        return {a: d for a, d in sorted(self.digests.items()) if a.startswith(prefixes)}

    def stored(self, cids: list[str]) -> bool:
        """Whether every cell of ``cids`` is stored (then they count as seen: a row whose artifact, say a
        training, can be skipped because its cells are all there)."""
        if all(self.path(c).exists() for c in cids):
            self.seen.extend(cids)
            return True
        return False

    def _unit_path(self, unit: str) -> Path:
        return self.out / "units" / f"{unit}.json"

    def unit_complete(self, unit: str, rows: list[str]) -> bool:
        """``unit`` ran to its end with at least ``rows`` and every cell it listed is still stored."""
        path = self._unit_path(unit)
        if not path.exists():
            return False
        mark = json.loads(path.read_text())
        return set(rows) <= set(mark["rows"]) and all(self.path(c).exists() for c in mark["cells"])

    def complete_unit(self, unit: str, rows: list[str], cells: list[str]) -> None:
        """Record that ``unit`` measured ``rows`` to the end; ``cells``: its cell ids."""
        atomic_write_json(
            self._unit_path(unit), {"unit": unit, "rows": sorted(rows), "cells": sorted(set(cells))}
        )

    def note_weights(self, artifact: str, folder: Path) -> list[str]:
        """Record the digest of a trained artifact's weights (``weights_digest``) under ``artifact`` in
        ``<out>/artifacts.json``; the digests recorded so far. A unit resumed on another machine trains its
        checkpoints again: its cells are comparable only if that gives the same weights, so a different digest is
        kept beside the first, printed, and named in the report; each cell measured from here on names the
        digests it was measured with (``provenance``), so the report counts the cells of each training."""
        digest = weights_digest(folder)
        self.digests[artifact] = digest
        return self._record_digest("artifacts.json", artifact, digest,
                                   "was trained again with other weights than in an earlier invocation",
                                   "its unit's cells now come from both trainings")  # fmt: skip

    def note_data(self, dataset: str, folder: Path) -> list[str]:
        """Record the digest of a generated dataset's bytes (``data_digest``) under ``dataset`` in
        ``<out>/data_digests.json``; the digests recorded so far. The data of every training is generated from
        seeds, so a machine that renders or simulates it with other bytes says so here: when a training's weights
        change on another machine (``note_weights``), this tells whether its data changed or the training alone."""
        return self._record_digest("data_digests.json", dataset, data_digest(folder),
                                   "was generated again with other bytes than in an earlier invocation",
                                   "same seeds, another machine")  # fmt: skip

    def _record_digest(self, filename: str, name: str, digest: str, what: str, meaning: str) -> list[str]:
        """Append ``digest`` to ``name``'s list in ``<out>/<filename>`` if it is new (printing a warning when
        ``name`` had another); the list so far."""
        path = self.out / filename
        known = json.loads(path.read_text()) if path.exists() else {}
        digests = known.setdefault(name, [])
        if digest not in digests:
            if digests:
                print(f"WARNING: {name} {what} ({digests[0][:12]} -> {digest[:12]}): {meaning}")
            digests.append(digest)
            atomic_write_json(path, known)
        return digests

    def all_cells(self) -> list[dict]:
        cells = [json.loads(p.read_text()) for p in sorted(self.root.rglob("*.json"))]
        stale = [c["cell"] for c in cells if c.get("benchmark_version") != BENCHMARK_VERSION]
        if stale:
            raise BenchmarkMismatchError(
                f"{len(stale)} cells under '{self.root}' come from another benchmark version (e.g. {stale[0]}): "
                "move them away and rerun."
            )
        return cells


def atomic_write_json(path: Path, payload) -> None:
    """Write ``payload`` as JSON to ``path`` through a ``.tmp`` file and a rename: a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1))
    os.replace(tmp, path)


def data_digest(folder: Path) -> str:
    """sha256 over a dataset's frames: every file under ``folder``'s ``data/`` and ``videos/``, by relative name
    (not ``meta/``, whose statistics and timestamps follow from them)."""
    folder = Path(folder)
    files = [f for sub in ("data", "videos") for f in (folder / sub).rglob("*") if f.is_file()]
    if not files:
        raise FileNotFoundError(f"'{folder}' has no data/ or videos/ files to digest: is it a built dataset?")
    return _files_digest(folder, files)


def weights_digest(folder: Path) -> str:
    """sha256 over the weight files (*.safetensors) under ``folder``, by relative name."""
    return _files_digest(Path(folder), list(Path(folder).rglob("*.safetensors")))


def _files_digest(folder: Path, files: list[Path]) -> str:
    """sha256 over ``files`` (under ``folder``) in the order of their relative names: each name, then its bytes' sha256."""
    h = hashlib.sha256()
    for f in sorted(files, key=lambda f: str(f.relative_to(folder))):
        h.update(str(f.relative_to(folder)).encode())
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()
