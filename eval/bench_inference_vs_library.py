"""ViP's inference time per step against the library's size (issue 12): retrieval runs once per prompt.

Loads a ViP checkpoint, swaps its library for synthetic ones of N entries (the checkpoint's own embeddings
resampled with noise, ``bench_knn_index.synthetic_library``; values resampled alike for the key/value
design; searched with ``index=auto``), and times one 60-step TableTop episode as LeRobot's rollout runs it
(env observation -> preprocessors -> select_action -> postprocessors -> env step), prompted by a video.
Step 0 includes encoding the prompt and retrieving from the library; later steps reuse the cached result.

    python -m eval.bench_inference_vs_library --checkpoint CKPT --prompt-video clip.mp4 --sizes 1000 1000000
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
    parser.add_argument("--checkpoint", required=True, type=Path)
    parser.add_argument("--prompt-video", required=True)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 100_000, 1_000_000])
    parser.add_argument("--task", default="close_drawer")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    from lerobot.configs import PreTrainedConfig
    from lerobot.envs.factory import make_env, make_env_config, make_env_pre_post_processors
    from lerobot.envs.utils import preprocess_observation
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from eval.bench_knn_index import synthetic_library
    from lerobot_vip.embedding_library import EmbeddingLibrary
    from lerobot_vip.processor_vip import ViPPromptRetrievalStep

    torch.set_num_threads(1)
    config = PreTrainedConfig.from_pretrained(args.checkpoint)
    config.pretrained_path, config.device, config.prompt_video = args.checkpoint, "cpu", args.prompt_video
    policy = get_policy_class(config.type).from_pretrained(args.checkpoint, config=config)
    pre, post = make_pre_post_processors(config, pretrained_path=str(args.checkpoint))
    retrieval = next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))
    own = retrieval.library
    image_shape = config.input_features["observation.image"].shape
    env_cfg = make_env_config(
        "vip_tabletop", task=args.task, observation_height=image_shape[1], observation_width=image_shape[2]
    )
    env = make_env(env_cfg, n_envs=1)["vip_tabletop"][0]
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=config)

    rows = []
    for n in args.sizes:
        keys, _ = synthetic_library(own.embeddings.numpy(), n, own.dim, 1)
        values = None
        if own.values is not None:
            pick = torch.from_numpy(np.random.default_rng(1).integers(0, len(own), n))
            values = own.values.index_select(0, pick)
        start = time.perf_counter()
        retrieval.library = EmbeddingLibrary(keys, similarity=own.similarity, values=values, index="auto")
        build_s = time.perf_counter() - start
        retrieval._cache.clear()
        policy.reset()
        observation, _ = env.reset(seed=[3_000_000])
        times = []
        for _ in range(env.call("_max_episode_steps")[0]):
            start = time.perf_counter()
            obs = preprocess_observation(observation)
            obs["task"] = list(env.call("task_description"))
            obs = pre(env_pre(obs))
            with torch.inference_mode():
                action = policy.select_action(obs)
            action = env_post({"action": post(action)})["action"]
            times.append(time.perf_counter() - start)
            observation, _, terminated, truncated, _ = env.step(action.numpy())
            if terminated.any() or truncated.any():
                break
        row = {
            "library_size": n,
            "index": retrieval.library.index_kind,
            "library_build_s": build_s,
            "first_step_s": times[0],
            "later_step_ms_median": 1000 * statistics.median(times[1:]),
            "steps": len(times),
        }
        rows.append(row)
        print(
            f"N={n:>10,} ({row['index']}): library built in {build_s:5.1f} s; step 0 (prompt encoded + retrieved) "
            f"{row['first_step_s']:.2f} s; later steps {row['later_step_ms_median']:.1f} ms (median of {len(times) - 1})"
        )
    if args.json:
        write_result(args.json, {"rows": rows, **provenance("eval.bench_inference_vs_library", argv)})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
