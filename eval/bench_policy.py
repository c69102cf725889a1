"""Speed of ViP inference on this machine: select_action per step, and k-NN retrieval per query.

    python -m eval.bench_policy [--threads 1] [--image-size 96]

Prints median and p90 milliseconds over repeated calls (after warm-up). No assertions: a benchmark.
Targets (issue 2): state policy < 1 ms per step; retrieval over 1e6 embeddings (D=128) < 20 ms.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from lerobot.configs import FeatureType, PolicyFeature

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig
from lerobot_vip.embedding_library import EmbeddingLibrary, KnnK
from lerobot_vip.modeling_vip import ViPPolicy


def time_ms(fn, repeats: int, warmup: int = 5) -> tuple[float, float]:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - start) * 1000)
    return float(np.median(samples)), float(np.percentile(samples, 90))


def make_policy(use_images: bool, image_size: int, embedding_dim: int = 128) -> ViPPolicy:
    inputs = {
        "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(4,)),
        OBS_VIDEO_EMBEDDING: PolicyFeature(type=FeatureType.STATE, shape=(embedding_dim,)),
    }
    if use_images:
        inputs["observation.image"] = PolicyFeature(
            type=FeatureType.VISUAL, shape=(3, image_size, image_size)
        )
    config = ViPConfig(
        device="cpu",
        use_images=use_images,
        input_features=inputs,
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(4,))},
    )
    return ViPPolicy(config).eval()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch intra-op threads (the env uses the other core)"
    )
    parser.add_argument("--image-size", type=int, default=96)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s), CPU")

    print("\nselect_action (batch 1, a fresh prediction every call):")
    for use_images in (False, True):
        policy = make_policy(use_images, args.image_size)
        obs = {"observation.state": torch.zeros(1, 4), OBS_VIDEO_EMBEDDING: torch.zeros(1, 128)}
        if use_images:
            obs["observation.image"] = torch.rand(1, 3, args.image_size, args.image_size)

        def step(policy=policy, obs=obs):
            policy.reset()
            with torch.inference_mode():
                policy.select_action(obs)

        median, p90 = time_ms(step, args.repeats)
        name = f"image {args.image_size}x{args.image_size}" if use_images else "state only"
        n_params = sum(p.numel() for p in policy.parameters())
        print(f"  {name:<14} {median:7.3f} ms median, {p90:7.3f} ms p90  ({n_params / 1e3:.0f}k params)")

    print("\nk-NN retrieval (cosine, k = 1% of the library, D = 128, one query):")
    gen = torch.Generator().manual_seed(0)
    for size in (1_000, 100_000, 1_000_000):
        library = EmbeddingLibrary(torch.randn(size, 128, generator=gen))
        query = torch.randn(128, generator=gen)
        k = KnnK.parse("1%").resolve(size)
        median, p90 = time_ms(
            lambda library=library, query=query, k=k: library.translate(query, k), repeats=20, warmup=2
        )
        print(f"  N = {size:>9,}  k = {k:>6,}  {median:8.2f} ms median, {p90:8.2f} ms p90")


if __name__ == "__main__":
    main()
