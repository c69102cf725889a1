"""Library search at scale (issue 12, items 1-2): exact torch search against FAISS indexes, N = 10^4 .. 10^7.

The library: N embeddings of D = 128 drawn around a real play library's embeddings (each a random real
embedding plus Gaussian noise of 0.25 x the library's per-dimension spread), so the neighbourhoods are as
crowded as a real library's; a library of isotropic noise would have no structure for any index to use.
The queries: midpoints of two random real embeddings plus the same noise, outside the library as human
prompts are. k = 1% of N, as the paper's TableTop retrieval.

Per N and search: build seconds, bytes per entry, single-query latency (median of ``--queries`` queries,
``--threads`` threads), recall@k against exact search and the k-NN mean's relative error
(|mean - exact mean| / |exact mean|), what the policy is handed.

    python -m eval.bench_knn_index --sizes 10000 100000 1000000 --json docs/results/knn_index.json
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from eval.provenance import provenance, write_result
from lerobot_vip.embedding_library import EmbeddingLibrary

SEARCHES = ("exact", "faiss_flat", "faiss_ivf", "faiss_ivf_sq8")


def synthetic_library(
    real: np.ndarray, n: int, dim: int, num_queries: int, seed: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """(n, dim) library and (num_queries, dim) queries around ``real`` (M, D0) embeddings (see module doc).
    ``real`` is projected to ``dim`` by a fixed random rotation when D0 != dim."""
    rng = np.random.default_rng(seed)
    if real.shape[1] != dim:
        projection = np.linalg.qr(rng.standard_normal((max(dim, real.shape[1]), dim)))[0][: real.shape[1]]
        real = real @ projection
    real = real.astype(np.float32)
    noise = 0.25 * real.std(axis=0, keepdims=True)
    library = np.empty((n, dim), np.float32)
    for start in range(0, n, 1_000_000):  # in blocks: no (n, dim) float64 temporary
        m = min(1_000_000, n - start)
        library[start : start + m] = real[rng.integers(0, len(real), m)] + noise * rng.standard_normal(
            (m, dim), np.float32
        )
    a, b = rng.integers(0, len(real), (2, num_queries))
    queries = (real[a] + real[b]) / 2 + noise * rng.standard_normal((num_queries, dim), np.float32)
    return torch.from_numpy(library), torch.from_numpy(queries.astype(np.float32))


def measure(library: EmbeddingLibrary, queries: torch.Tensor, k: int) -> tuple[list[torch.Tensor], float]:
    """Top-k sets per query and the median single-query latency (ms)."""
    found, times = [], []
    library.topk_set(queries[0], k)  # warm-up
    for q in queries:
        start = time.perf_counter()
        found.append(library.topk_set(q, k))
        times.append(time.perf_counter() - start)
    return found, 1000 * statistics.median(times)


def nprobe_sweep(library, keys, queries, k, exact_sets, exact_means, base_row) -> list[dict]:
    """The recall / latency trade-off of one built IVF index: the same queries at other nprobe values."""
    calibrated, out = library.index.spec.nprobe, []
    for nprobe in (16, 32, 45, 64, 91, 128, 181, 256):
        if nprobe > library.index.spec.nlist or nprobe == calibrated:
            continue
        library.index.set_nprobe(nprobe)
        found, latency_ms = measure(library, queries, k)
        means = torch.stack([keys.index_select(0, f).mean(0) for f in found])
        out.append(
            {
                **base_row,
                "search": f"faiss_ivf@nprobe{nprobe}",
                "nprobe": nprobe,
                "query_ms_median": latency_ms,
                "recall_at_k": float(
                    np.mean([np.intersect1d(f, e).size / k for f, e in zip(found, exact_sets, strict=True)])
                ),
                "knn_mean_rel_error_max": ((means - exact_means).norm(dim=1) / exact_means.norm(dim=1))
                .max()
                .item(),
            }
        )
        r = out[-1]
        tqdm.write(
            f"    nprobe {nprobe:4d}: query {latency_ms:7.2f} ms  recall {r['recall_at_k']:.3f}  "
            f"mean err {r['knn_mean_rel_error_max']:.4f}"
        )
    library.index.set_nprobe(calibrated)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--dim", type=int, default=128)
    parser.add_argument("--searches", nargs="+", default=list(SEARCHES), choices=SEARCHES)
    parser.add_argument("--queries", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--nprobe-sweep", action="store_true", help="also time the IVF index at other nprobe")
    parser.add_argument(
        "--real-library", default="outputs/ceiling/play1000", help="a LeRobotDataset with embeddings"
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    import faiss

    torch.set_num_threads(args.threads)
    faiss.omp_set_num_threads(args.threads)
    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING

    real = EmbeddingLibrary.from_dataset_root(args.real_library, OBS_VIDEO_EMBEDDING).embeddings.numpy()
    searches = ["exact"] + [s for s in args.searches if s != "exact"]  # exact first: the reference
    rows = []
    for n in args.sizes:
        keys, queries = synthetic_library(real, n, args.dim, args.queries)
        k = max(1, round(0.01 * n))
        exact_sets, exact_means = None, None
        for search in tqdm(searches, desc=f"N={n:,}", unit="search"):
            start = time.perf_counter()
            library = EmbeddingLibrary(keys, index=search, index_k=k)
            build_s = time.perf_counter() - start
            found, latency_ms = measure(library, queries, k)
            means = torch.stack([keys.index_select(0, f).mean(0) for f in found])
            if search == "exact":
                exact_sets, exact_means = found, means
            recall = float(
                np.mean([np.intersect1d(f, e).size / k for f, e in zip(found, exact_sets, strict=True)])
            )
            errors = (means - exact_means).norm(dim=1) / exact_means.norm(dim=1)  # (queries,)
            mean_error = errors.max().item()
            bytes_per_entry = library.index.bytes_per_entry if library.index is not None else 4 * args.dim
            spec = library.index.spec if library.index is not None else None
            row = {
                "n": n,
                "dim": args.dim,
                "k": k,
                "search": search,
                "build_s": build_s,
                "query_ms_median": latency_ms,
                "recall_at_k": recall,
                "knn_mean_rel_error_max": mean_error,
                "knn_mean_rel_error_median": errors.median().item(),
                "bytes_per_entry": bytes_per_entry,
                "nlist": spec.nlist if spec else 0,
                "nprobe": spec.nprobe if spec else 0,
                "threads": args.threads,
                "queries": args.queries,
            }
            rows.append(row)
            tqdm.write(
                f"N={n:>10,} k={k:>6,} {search:14s} build {build_s:7.1f} s  query {latency_ms:8.2f} ms  "
                f"recall {recall:.3f}  mean err {mean_error:.4f}  {bytes_per_entry:6.0f} B/entry"
                + (f"  nprobe {spec.nprobe}/{spec.nlist}" if spec and spec.nlist else "")
            )
            if search == "faiss_ivf" and args.nprobe_sweep:
                rows += nprobe_sweep(library, keys, queries, k, exact_sets, exact_means, row)
            del library
        del keys
    print("\nN, search, query ms, speed-up over exact (same run), recall@k:")
    for row in rows:
        exact = next(r for r in rows if r["n"] == row["n"] and r["search"] == "exact")
        row["speedup_vs_exact"] = exact["query_ms_median"] / row["query_ms_median"]
        print(
            f"  {row['n']:>10,} {row['search']:14s} {row['query_ms_median']:8.2f} ms  x{row['speedup_vs_exact']:6.1f}"
            f"  recall {row['recall_at_k']:.3f}"
        )
    if args.json:
        write_result(args.json, {"rows": rows, **provenance("eval.bench_knn_index", argv)})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
