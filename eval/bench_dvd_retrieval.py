"""Speed of the DVD similarity as the policy's retrieval (issue 10, item 2): one prompt against N episodes.

``DVDLibraryScorer`` (the library's share of the discriminator's first layer precomputed) against scoring
every (prompt, episode) pair through the discriminator (``DVDSimilarity.score``), one thread, median of
``--repeats``; both include the stable top-k selection by logit.

    python -m eval.bench_dvd_retrieval --dvd outputs/ceiling/demo_encoders --sizes 10000 100000
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from eval.provenance import provenance, write_result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--dvd", default=None, help="train_encoder output folder with dvd/ (default: random, R=256)"
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    from lerobot_vip.similarity.dvd import DVDLibraryScorer, DVDSimilarity

    torch.set_num_threads(1)
    dvd = DVDSimilarity.from_pretrained(Path(args.dvd) / "dvd") if args.dvd else DVDSimilarity(256).eval()
    rows = []
    for n in args.sizes:
        g = torch.Generator().manual_seed(0)
        features = torch.nn.functional.normalize(torch.randn(n, dvd.feature_dim, generator=g), dim=-1)
        prompt = torch.nn.functional.normalize(torch.randn(dvd.feature_dim, generator=g), dim=0)
        k = max(1, round(0.01 * n))
        start = time.perf_counter()
        scorer = DVDLibraryScorer(dvd, features)
        precompute_s = time.perf_counter() - start

        def fast(scorer=scorer, prompt=prompt, k=k) -> None:
            scorer.top_k(prompt, k)

        def pairwise(features=features, prompt=prompt, k=k) -> None:
            logits = dvd.score(prompt.numpy(), features.numpy())
            np.argsort(-logits, kind="stable")[:k]

        row = {
            "n": n,
            "k": k,
            "feature_dim": dvd.feature_dim,
            "hidden_dim": dvd.hidden_dim,
            "precompute_s": precompute_s,
        }
        for name, fn in (("library_scorer", fast), ("pairwise", pairwise)):
            fn()
            times = []
            for _ in range(args.repeats):
                t = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t)
            row[f"{name}_ms"] = 1000 * statistics.median(times)
        rows.append(row)
        print(
            f"N={n:>8,}: library scorer {row['library_scorer_ms']:7.1f} ms, pairwise {row['pairwise_ms']:7.1f} ms "
            f"({row['pairwise_ms'] / row['library_scorer_ms']:.1f}x), precompute {precompute_s:.2f} s"
        )
    if args.json:
        write_result(args.json, {"rows": rows, **provenance("eval.bench_dvd_retrieval", argv)})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
