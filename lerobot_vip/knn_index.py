"""Approximate top-k search over D^e for libraries of 10^5-10^8 episodes (FAISS), behind EmbeddingLibrary.

The exact search (``EmbeddingLibrary``'s own, torch) stays the reference and the default for small libraries:
it scans all N keys per query, ~40 ms at N = 10^6, D = 128 on one core. ``FaissIndex`` keeps the same
similarity (cosine = inner product of unit keys, or dot) and returns the same kind of top-k set, so the
k-NN mean e^r = (1/k) sum of the top-k entries is computed exactly as before from whatever set it returns.

Kinds (``INDEX_KINDS``):
- ``exact``: no index, the torch scan.
- ``faiss_flat``: FAISS's exhaustive inner-product scan (recall 1.0; BLAS-backed, a reference point).
- ``faiss_ivf``: an inverted file, IVF-Flat: the keys are clustered into ``nlist`` = 4 sqrt(N) (at most 4096) cells by
  k-means, a query scans the ``nprobe`` cells whose centroids it is closest to. Retrieval asks for a large k
  (1% of the library), so ``nprobe`` is not a fixed guess: it is calibrated when the index is built, raised in steps of ~sqrt 2
  until the top-k sets of calibration queries (library entries and midpoints between them) reach
  ``target_recall`` against exact search, and saved with the index.
- ``faiss_ivf_sq8``: the same with keys stored as 8-bit scalars (128 B per entry at D = 128 instead of 512).
- ``auto``: ``exact`` below ``AUTO_EXACT_MAX`` entries, ``faiss_ivf`` above.

An index is saved as bytes (``faiss.serialize_index``) beside the library in the checkpoint's processor
state, with the dimension, similarity, size and nprobe it was built for; it is reloaded without rebuilding,
and one that does not match the library it is loaded with is refused.
"""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass

import numpy as np
import torch

INDEX_KINDS = ("auto", "exact", "faiss_flat", "faiss_ivf", "faiss_ivf_sq8")
AUTO_EXACT_MAX = 200_000  # below this, exact search is <= ~8 ms per query on this CPU: no index needed
TRAIN_SAMPLE_PER_CELL = 40  # k-means training points per IVF cell (FAISS warns below 39)
NLIST_MAX = 4096  # cells; past ~10^6 entries more cells cost build time (k-means, assignment) for little gain
KMEANS_ITERATIONS = 10  # FAISS's default 25 buys no recall here and costs 2.5x the build
SCAN_MIN_K = 512  # from this k on, IVF-Flat cells are scanned with BLAS (``FaissIndex._scan_cells``)
PARALLEL_SCAN_MIN = 100_000  # candidates from which a query's cells are scored on every core


@dataclass(frozen=True)
class IndexSpec:
    """What an index was built for; saved with it and checked against the library it serves."""

    kind: str
    dim: int
    similarity: str
    size: int
    nlist: int = 0
    nprobe: int = 0
    calibrated_k: int = 0
    calibrated_recall: float = 1.0


def resolve_index_kind(kind: str, library_size: int) -> str:
    """The concrete kind for ``kind`` ("auto" picks by size); an unknown kind is an error naming the choices."""
    if kind not in INDEX_KINDS:
        raise ValueError(f"index={kind!r} is not a library index kind; choose one of {INDEX_KINDS}.")
    if kind == "auto":
        return "exact" if library_size <= AUTO_EXACT_MAX else "faiss_ivf"
    return kind


_POOLS: dict[int, ThreadPoolExecutor] = {}


def _scan_pool(workers: int) -> ThreadPoolExecutor:
    """One thread pool per size, kept for the process (a prompt is scored once per episode)."""
    if workers not in _POOLS:
        _POOLS[workers] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="vip-ivf-scan")
    return _POOLS[workers]


def _faiss():
    try:
        import faiss
    except ImportError as err:  # pragma: no cover - faiss-cpu is a dependency
        raise ImportError(
            "The FAISS library index needs faiss-cpu: pip install faiss-cpu (or use --policy.index=exact)."
        ) from err
    return faiss


class FaissIndex:
    """A FAISS inner-product index over the library's search keys (unit rows for cosine).

    Args:
        keys: (N, D) float32, the library's search keys exactly as exact search uses them.
        spec: the kind and, for a loaded index, what it was built for.
    """

    def __init__(self, index, spec: IndexSpec):
        self._index = index
        self.spec = spec
        self._lists: list[tuple[np.ndarray, np.ndarray]] | None = None  # IVF-Flat cells as numpy views
        if spec.nprobe:
            self._index.nprobe = spec.nprobe

    # --- building -----------------------------------------------------------------------------------
    @classmethod
    def build(
        cls,
        keys: torch.Tensor,
        kind: str,
        similarity: str,
        calibration_k: int | None = None,
        target_recall: float = 0.99,
        seed: int = 0,
    ) -> FaissIndex:
        """Build a ``kind`` index over the library's embeddings ``keys`` (N, D), unit-normalised here for cosine
        chunk by chunk (no second (N, D) copy); IVF kinds are calibrated for top-``calibration_k`` (default 1%
        of N) to reach ``target_recall`` (``_calibrate_nprobe``)."""
        faiss = _faiss()
        n, dim = keys.shape
        chunks = KeyChunks(keys, similarity == "cosine")
        if kind == "faiss_flat":
            index = faiss.IndexFlatIP(dim)
            for chunk in chunks:
                index.add(chunk)
            return cls(index, IndexSpec(kind, dim, similarity, n))
        if kind not in ("faiss_ivf", "faiss_ivf_sq8"):
            raise ValueError(
                f"FaissIndex cannot build kind {kind!r}; it builds faiss_flat, faiss_ivf, faiss_ivf_sq8."
            )
        nlist = max(1, min(int(round(4 * math.sqrt(n))), NLIST_MAX, n // TRAIN_SAMPLE_PER_CELL or 1))
        quantizer = faiss.IndexFlatIP(dim)
        if kind == "faiss_ivf":
            index = faiss.IndexIVFFlat(quantizer, dim, nlist, faiss.METRIC_INNER_PRODUCT)
        else:
            index = faiss.IndexIVFScalarQuantizer(
                quantizer, dim, nlist, faiss.ScalarQuantizer.QT_8bit, faiss.METRIC_INNER_PRODUCT
            )
        rng = np.random.default_rng(seed)
        sample = chunks.rows(
            np.sort(rng.choice(n, size=min(n, nlist * TRAIN_SAMPLE_PER_CELL), replace=False))
        )
        index.cp.seed = seed
        index.cp.niter = KMEANS_ITERATIONS
        index.train(sample)
        for chunk in chunks:
            index.add(chunk)
        index.parallel_mode = 1  # one query at a time (a prompt): parallel over the cells it scans
        k = calibration_k or max(1, math.ceil(0.01 * n))
        nprobe, recall = _calibrate_nprobe(index, chunks, k, target_recall, rng)
        spec = IndexSpec(kind, dim, similarity, n, nlist, nprobe, k, recall)
        return cls(index, spec)

    # --- search ---------------------------------------------------------------------------------------
    def search(
        self, queries: torch.Tensor, k: int, ordered: bool = True
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(Q, D) prepared queries -> row indices (Q, k) int64 and scores (Q, k), best first. When the scanned
        cells hold fewer than k entries in all, the missing slots are -1 (``EmbeddingLibrary`` then searches
        that query exactly). ``ordered=False`` may return the top-k set in any order (cheaper for large k)."""
        q = np.ascontiguousarray(queries.numpy(), dtype=np.float32)
        if self.spec.kind == "faiss_ivf" and k >= SCAN_MIN_K:
            return self._scan_cells(q, k, ordered)
        scores, idx = self._index.search(q, k)
        return torch.from_numpy(idx), torch.from_numpy(scores)

    def _scan_cells(self, q: np.ndarray, k: int, ordered: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """IVF-Flat search for large k (retrieval's 1% of the library): the same nprobe cells FAISS would scan,
        scored with one BLAS mat-vec per cell over the index's own storage (no copy) and a partial selection,
        instead of FAISS's per-candidate heap of size k, which dominates its time at k = 10^4 (measured)."""
        faiss = _faiss()
        if self._lists is None:
            invlists, dim = self._index.invlists, self.spec.dim
            empty = (np.zeros((0, dim), np.float32), np.zeros(0, np.int64))
            self._lists = [
                (
                    faiss.rev_swig_ptr(invlists.get_codes(c), n * dim * 4).view(np.float32).reshape(n, dim),
                    faiss.rev_swig_ptr(invlists.get_ids(c), n),
                )
                if (n := invlists.list_size(c))
                else empty
                for c in range(self._index.nlist)
            ]
        _, cells = self._index.quantizer.search(q, self._index.nprobe)  # (Q, nprobe) nearest centroids
        out_idx = np.full((len(q), k), -1, np.int64)
        out_scores = np.full((len(q), k), -np.inf, np.float32)
        for row, (query, probe) in enumerate(zip(q, cells, strict=True)):
            parts = [self._lists[c] for c in probe if c >= 0 and len(self._lists[c][1])]
            offsets = np.cumsum(
                [0] + [len(ids) for _, ids in parts]
            )  # part j -> scores[offsets[j]:offsets[j + 1]]
            total = int(offsets[-1])
            if total < k:
                continue  # fewer candidates than k: left -1, searched exactly by the library
            scores = np.empty(total, np.float32)  # (candidates,), each cell's mat-vec written in place

            def score(
                first: int, stop: int, query=query, parts=parts, offsets=offsets, scores=scores
            ) -> None:
                for j in range(first, stop):
                    np.dot(parts[j][0], query, out=scores[offsets[j] : offsets[j + 1]])

            workers = min(os.cpu_count() or 1, 4) if total >= PARALLEL_SCAN_MIN else 1
            if workers > 1:  # BLAS releases the GIL: the cells are split into `workers` runs of equal size
                bounds = np.searchsorted(offsets, np.linspace(0, total, workers + 1)).tolist()
                list(_scan_pool(workers).map(lambda b: score(*b), zip(bounds[:-1], bounds[1:], strict=True)))
            else:
                score(0, len(parts))
            top = np.argpartition(scores, total - k)[total - k :]  # the k largest, any order
            if ordered:
                top = top[np.argsort(-scores[top], kind="stable")]  # best first
            ids = np.concatenate([ids for _, ids in parts])
            out_idx[row], out_scores[row] = ids[top], scores[top]
        return torch.from_numpy(out_idx), torch.from_numpy(out_scores)

    def set_nprobe(self, nprobe: int) -> None:
        self._index.nprobe = int(nprobe)
        self.spec = IndexSpec(**{**asdict(self.spec), "nprobe": int(nprobe)})

    # --- persistence ----------------------------------------------------------------------------------
    def to_state(self) -> dict[str, torch.Tensor]:
        """Tensors for a processor's state dict: the serialised index and its spec (JSON), as uint8."""
        faiss = _faiss()
        blob = faiss.serialize_index(self._index)  # uint8 numpy array
        spec = np.frombuffer(json.dumps(asdict(self.spec)).encode(), dtype=np.uint8)
        return {
            "library_index": torch.from_numpy(np.array(blob)),
            "library_index_spec": torch.from_numpy(spec.copy()),
        }

    @classmethod
    def from_state(cls, state: dict[str, torch.Tensor]) -> FaissIndex:
        faiss = _faiss()
        spec = IndexSpec(**json.loads(bytes(state["library_index_spec"].numpy().tobytes()).decode()))
        index = faiss.deserialize_index(np.ascontiguousarray(state["library_index"].numpy()))
        if hasattr(index, "parallel_mode"):
            index.parallel_mode = 1
        return cls(index, spec)

    def check_serves(self, dim: int, similarity: str, size: int) -> None:
        """Refuse to serve a library this index was not built for (another encoder, similarity or library)."""
        s = self.spec
        if (s.dim, s.similarity, s.size) != (dim, similarity, size):
            raise ValueError(
                f"The saved {s.kind} index was built for {s.size} entries of dimension {s.dim} with {s.similarity} "
                f"similarity, but the library holds {size} of dimension {dim} searched with {similarity}; rebuild the "
                "index (load the library with index='auto') or use the checkpoint's own library and similarity."
            )

    @property
    def bytes_per_entry(self) -> float:
        """The index's memory per library entry: codes and ids in the cells plus the coarse centroids (IVF), or
        the raw keys (flat); counted from the structure, not by serialising a copy (5 GB at 10^7)."""
        index = self._index
        if hasattr(index, "invlists"):
            total = index.ntotal * (index.code_size + 8) + index.nlist * self.spec.dim * 4
        else:
            total = index.ntotal * self.spec.dim * 4
        return total / max(1, self.spec.size)


class KeyChunks:
    """The search keys of (N, D) embeddings (unit rows for cosine), made 2^20 rows at a time as float32 numpy."""

    def __init__(self, embeddings: torch.Tensor, normalise: bool, chunk_rows: int = 1 << 20):
        self.embeddings, self.normalise, self.chunk_rows = embeddings, normalise, chunk_rows

    def rows(self, index: np.ndarray) -> np.ndarray:
        return self._keys(self.embeddings[torch.from_numpy(np.asarray(index))])

    def __iter__(self):
        for start in range(0, len(self.embeddings), self.chunk_rows):
            yield self._keys(self.embeddings[start : start + self.chunk_rows])

    def _keys(self, block: torch.Tensor) -> np.ndarray:
        block = torch.nn.functional.normalize(block.float(), dim=-1) if self.normalise else block.float()
        return np.ascontiguousarray(block.numpy(), dtype=np.float32)


def exact_top_k_sets(chunks: KeyChunks, queries: np.ndarray, k: int) -> np.ndarray:
    """(Q, k) row indices of each query's exact top-k (any order), chunk by chunk: no (Q, N) score matrix."""
    best_scores = np.full((len(queries), 0), -np.inf, np.float32)
    best_rows = np.zeros((len(queries), 0), np.int64)
    offset = 0
    for chunk in chunks:
        scores = np.concatenate([best_scores, queries @ chunk.T], axis=1)  # (Q, kept + chunk)
        rows = np.concatenate(
            [best_rows, np.broadcast_to(np.arange(offset, offset + len(chunk)), (len(queries), len(chunk)))],
            axis=1,
        )
        offset += len(chunk)
        if scores.shape[1] > k:
            keep = np.argpartition(-scores, k - 1, axis=1)[:, :k]
            scores, rows = np.take_along_axis(scores, keep, 1), np.take_along_axis(rows, keep, 1)
        best_scores, best_rows = scores, rows
    return best_rows


def _calibrate_nprobe(index, chunks: KeyChunks, k: int, target_recall: float, rng) -> tuple[int, float]:
    """Smallest nprobe (1, 2, 3, 4, 6, 8, 11, 16, ...: steps of about sqrt 2) whose top-k sets reach
    ``target_recall`` on average, and no worse than ``target_recall - 0.05`` for 9 queries in 10, against
    exact top-k; returns (nprobe, mean recall). The queries: 32 library entries and 32 midpoints of two random
    entries. Prompts come from another domain (human videos) and fall between the library's clusters, where an
    IVF index needs the most cells."""
    n = len(chunks.embeddings)
    a, b = rng.choice(n, size=(2, min(32, n)))
    entries_a, entries_b = chunks.rows(a), chunks.rows(b)
    queries = np.concatenate([entries_a, (entries_a + entries_b) / 2]).astype(np.float32)
    exact = exact_top_k_sets(chunks, queries, k)
    nprobe = 1
    while True:
        index.nprobe = nprobe
        _, found = index.search(queries, k)
        per_query = np.array(
            [len(np.intersect1d(f[f >= 0], e)) / k for f, e in zip(found, exact, strict=True)]
        )
        good = per_query.mean() >= target_recall and np.quantile(per_query, 0.1) >= target_recall - 0.05
        if (good and (found >= 0).all()) or nprobe >= index.nlist:
            return nprobe, float(per_query.mean())
        nprobe = min(index.nlist, max(nprobe + 1, round(nprobe * math.sqrt(2))))
