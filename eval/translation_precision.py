"""Translation precision: does a similarity trained on human videos retrieve robot episodes that do the task?

For a robot task t, a held-out human prompt x^h of t and a library of N robot play episodes, rank the
library by the similarity d(x^h, x^r_i) (paper III-C) and take the top k (k = 1% of N, the paper's k for
TableTop): the translation precision is the fraction of those k episodes that achieve t by the simulator's
success test. It is reported per similarity, prompt tier (in the wild / in the workspace), task and library
(env variant), beside the task's base rate in the library (the precision of a random ranking) and the
lift = precision / base rate. It predicts ViP's success: the policy is conditioned on the mean of these
k embeddings.

In-memory interface (works with any data source):
- library: :class:`RobotLibrary` -- episode videos (uint8 (T, H, W, 3) each) and task -> (N,) bool successes;
- prompts: :class:`PromptVideos` -- videos and the robot task each one shows;
- similarity: anything with ``name``, ``embed(videos) -> (M, D)`` and ``scores(prompts (P, D), library (N, D))
  -> (P, N)``: :class:`CosineSimilarity` (ViP, backbone cosine, any VideoEncoder) or :class:`DVDScore`.

Command line (real data: TableTop play episodes and the human-video dataset's prompt splits):

    python -m eval.translation_precision --encoders outputs/encoders/default --human-videos <dir> \
        --variants 1 --num-episodes 800 --seed 0 --output outputs/translation_precision.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from tqdm import tqdm

from lerobot_vip.encoders.base import VideoEncoder, load_video_encoder
from lerobot_vip.similarity.dvd import DVDLibraryScorer, DVDSimilarity

TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")


@dataclasses.dataclass
class RobotLibrary:
    videos: list[np.ndarray]  # N episodes, uint8 (T, H, W, 3)
    successes: dict[str, np.ndarray]  # task -> (N,) bool, by the simulator's success test
    name: str = "library"  # e.g. "env1"
    seed: int | None = None

    def __post_init__(self) -> None:
        for task, s in self.successes.items():
            s = np.asarray(s, dtype=bool)
            if s.shape != (len(self.videos),):
                raise ValueError(
                    f"RobotLibrary '{self.name}': successes['{task}'] has shape {s.shape}, expected ({len(self.videos)},)."
                )
            self.successes[task] = s


@dataclasses.dataclass
class PromptVideos:
    videos: list[np.ndarray]  # P prompts, uint8 (T, H, W, 3)
    tasks: list[str]  # the robot task each prompt shows
    tier: str = "wild"  # "wild" (unseen scenes) or "workspace" (a human hand in the TableTop scene)


class Similarity(Protocol):
    name: str

    def embed(self, videos: list[np.ndarray]) -> np.ndarray: ...

    def scores(self, prompts: np.ndarray, library: np.ndarray) -> np.ndarray: ...


class CosineSimilarity:
    """d(x, x') = <f_theta(x), f_theta(x')> for any VideoEncoder (ViP, backbone cosine, class_probs, ...)."""

    def __init__(self, encoder: VideoEncoder, name: str):
        self.encoder, self.name = encoder, name

    def embed(self, videos: list[np.ndarray]) -> np.ndarray:
        z = self.encoder.encode_batch(videos)
        return z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)

    def scores(self, prompts: np.ndarray, library: np.ndarray) -> np.ndarray:
        return prompts @ library.T  # (P, N)


class CentredCosineSimilarity(CosineSimilarity):
    """Cosine after centring each domain on its own mean embedding: prompts on the mean of human training clips,
    the library on its own mean. NOT the paper's setting: it uses statistics of the (unlabelled) robot library,
    a mild unsupervised domain adaptation; report it under its own name (``<name>_libcentred``).
    """

    def __init__(self, encoder: VideoEncoder, name: str, human_mean: np.ndarray):
        super().__init__(encoder, f"{name}_libcentred")
        self.human_mean = np.asarray(human_mean, dtype=np.float32)

    def scores(self, prompts: np.ndarray, library: np.ndarray) -> np.ndarray:
        def unit(x: np.ndarray) -> np.ndarray:
            return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)

        return unit(prompts - self.human_mean) @ unit(library - library.mean(0)).T  # (P, N)


def whitening(z: np.ndarray, shrinkage: float) -> tuple[np.ndarray, np.ndarray]:
    """(mean (D,), W (D, D)) with W = (C + shrinkage * tr(C)/D * I)^-1/2 for the embeddings z (N, D)."""
    mean = z.mean(0)
    cov = np.cov(z - mean, rowvar=False)
    cov = cov + shrinkage * np.trace(cov) / len(cov) * np.eye(len(cov))
    vals, vecs = np.linalg.eigh(cov)
    return mean, (vecs / np.sqrt(np.maximum(vals, 1e-12))) @ vecs.T


class WhitenedCosineSimilarity(CosineSimilarity):
    """Cosine after whitening each domain by its own statistics: prompts by the human training clips', the
    library by its own (``vip_libwhitened``; a named variant: unlabelled robot statistics)."""

    def __init__(self, encoder, name: str, human_embeddings: np.ndarray, shrinkage: float):
        super().__init__(encoder, f"{name}_libwhitened")
        self.human = whitening(np.asarray(human_embeddings, dtype=np.float64), shrinkage)
        self.shrinkage = shrinkage

    def scores(self, prompts: np.ndarray, library: np.ndarray) -> np.ndarray:
        def unit(x: np.ndarray) -> np.ndarray:
            return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)

        hm, hw = self.human
        lm, lw = whitening(np.asarray(library, dtype=np.float64), self.shrinkage)
        return unit((prompts - hm) @ hw) @ unit((library - lm) @ lw).T  # (P, N)


def parse_window(spec: str) -> tuple[int, int]:
    """'LENGTH:STRIDE' (steps) -> (length, stride), both >= 1; anything else is refused by name."""
    try:
        length, stride = (int(x) for x in spec.split(":"))
    except ValueError:
        raise ValueError(f"--windows '{spec}': give LENGTH:STRIDE in steps, e.g. 20:10.") from None
    if length < 1 or stride < 1:
        raise ValueError(f"--windows '{spec}': LENGTH and STRIDE must be >= 1.")
    return length, stride


class WindowMaxSimilarity:
    """Temporal focus (the bridge issue, item 5): a prompt scored against every window of a library episode,
    keeping the best window, in place of one embedding of the whole episode.

    A play episode is 60 steps of arm motion (three 20-step keypoint segments) in which the object changes
    during a few; a human clip shows the action for most of its length. Window w of an episode covers steps
    [w * stride, w * stride + length); each window is embedded as a clip by the base encoder (it samples its
    T frames inside the window), so library videos must hold every step (``--library-frames`` = the episode
    length). d(x^h, x^r_i) = max_w <f(x^h), f(x^r_i[window w])>. Prompts are embedded whole, as ViP does.
    """

    def __init__(self, base: CosineSimilarity, length: int, stride: int):
        if length < 1 or stride < 1:
            raise ValueError(f"window length and stride must be >= 1, got {length}:{stride}.")
        self.base, self.length, self.stride = base, length, stride
        self.name = f"{base.name}_window{length}s{stride}"

    def embed(self, videos: list[np.ndarray]) -> np.ndarray:
        return self.base.embed(videos)  # prompts: the whole clip

    def embed_library(self, videos: list[np.ndarray]) -> np.ndarray:
        steps = len(videos[0])
        if steps < self.length:
            raise ValueError(
                f"{self.name}: library episodes hold {steps} frames, fewer than the window ({self.length}); "
                "build the library with every step (--library-frames 60)."
            )
        starts = range(0, steps - self.length + 1, self.stride)
        windows = [v[s : s + self.length] for v in videos for s in starts]  # views, N * W clips
        z = self.base.embed(windows)  # (N * W, D), unit norm
        return z.reshape(len(videos), len(starts), -1)  # (N, W, D)

    def scores(self, prompts: np.ndarray, library: np.ndarray) -> np.ndarray:
        return np.einsum("pd,nwd->pnw", prompts, library).max(axis=2)  # (P, N): the best window


class DVDScore:
    """d(x, x') = the DVD discriminator's same-task logit on head="none" encoder features. Ranked on logits, not
    on P(same task): probabilities saturate at 1.0 and would turn the top of the ranking into ties. The
    policy's ``--policy.similarity=dvd`` ranks the same way (``DVDLibraryScorer``)."""

    def __init__(self, feature_encoder: VideoEncoder, dvd: DVDSimilarity, name: str = "dvd"):
        self.encoder, self.dvd, self.name = feature_encoder, dvd, name

    def embed(self, videos: list[np.ndarray]) -> np.ndarray:
        return self.encoder.encode_batch(videos)

    def scores(self, prompts: np.ndarray, library: np.ndarray) -> np.ndarray:
        scorer = DVDLibraryScorer(self.dvd, torch.as_tensor(np.asarray(library), dtype=torch.float32))
        return np.stack([scorer.logits(torch.as_tensor(p)).numpy() for p in np.asarray(prompts)])  # (P, N)


def resolve_k(library_size: int, k: int | None = None, k_fraction: float = 0.01) -> int:
    """k = ``k`` if given, else the policy's rule for a fraction of the library (``KnnK``: ceil, >= 1)."""
    from lerobot_vip.embedding_library import KnnK

    return int(k) if k else KnnK(k_fraction, is_fraction=True).resolve(library_size)


def translation_precision(
    scores: np.ndarray, prompt_tasks: list[str], successes: dict[str, np.ndarray], k: int
) -> dict[str, dict[str, Any]]:
    """Scores (P, N) of P prompts against N episodes -> per task: precision of the top-k, base rate, lift.

    Ties in the ranking are broken by episode index (stable), so results are deterministic.
    """
    scores = np.asarray(scores)
    if scores.shape[0] != len(prompt_tasks):
        raise ValueError(f"{scores.shape[0]} score rows but {len(prompt_tasks)} prompt tasks.")
    n = scores.shape[1]
    if not 1 <= k <= n:
        raise ValueError(f"k={k} must be between 1 and the library size {n}.")
    top = np.argsort(-scores, axis=1, kind="stable")[:, :k]  # (P, k)
    out: dict[str, dict[str, Any]] = {}
    for task in dict.fromkeys(prompt_tasks):
        if task not in successes:
            raise KeyError(f"No success flags for task '{task}' in the library (have {sorted(successes)}).")
        rows = [i for i, t in enumerate(prompt_tasks) if t == task]
        per_prompt = [float(successes[task][top[i]].mean()) for i in rows]
        base = float(successes[task].mean())
        mean = float(np.mean(per_prompt))
        out[task] = {
            "precision": mean,
            "precision_std": float(np.std(per_prompt)),
            "precision_per_prompt": per_prompt,
            "base_rate": base,
            "lift": mean / base if base > 0 else float("nan"),
            "num_prompts": len(rows),
            "num_positives": int(successes[task].sum()),
            "k": k,
            "library_size": n,
        }
    return out


def library_separability(
    embeddings: np.ndarray, successes: dict[str, np.ndarray], k: int = 10, tasks: tuple[str, ...] = TASKS
) -> dict[str, Any]:
    """How well the library's own embeddings tell episodes apart by what they did (robot side only).

    ``mean_pairwise_cosine`` over distinct episodes, and per task the self-kNN precision: for each positive
    episode, the share of its ``k`` most cosine-similar other episodes that are positive too (itself
    excluded), beside the base rate. It bounds both retrieval and what a policy conditioned on the
    embeddings can follow.
    """
    z = np.asarray(embeddings, dtype=np.float64)
    z = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    n = len(z)
    if n < k + 1:
        raise ValueError(f"library_separability needs more than k={k} episodes, got {n}.")
    sim = z @ z.T  # (N, N)
    mean_cos = float((sim.sum() - np.trace(sim)) / (n * (n - 1)))
    np.fill_diagonal(sim, -np.inf)
    nearest = np.argsort(-sim, axis=1, kind="stable")[:, :k]  # (N, k)
    out: dict[str, Any] = {"mean_pairwise_cosine": mean_cos, "k": k, "library_size": n}
    for task in tasks:
        pos = np.asarray(successes[task], dtype=bool)
        out[task] = {
            "precision": float(pos[nearest[pos]].mean()) if pos.any() else float("nan"),
            "base_rate": float(pos.mean()),
            "positives": int(pos.sum()),
        }
    return out


def evaluate(
    similarities: list[Similarity],
    libraries: list[RobotLibrary],
    prompt_sets: list[PromptVideos],
    k: int | None = None,
    k_fraction: float = 0.01,
    progress: bool = True,
) -> dict[str, Any]:
    """Translation precision for every similarity x library x prompt tier x task, as a nested dict."""
    names = [lib.name for lib in libraries]
    if len(set(names)) != len(names):
        raise ValueError(f"library names must be unique (results are keyed by them), got {names}.")
    result: dict[str, Any] = {}
    for sim in similarities:
        t0 = time.perf_counter()
        prompt_emb = {p.tier: sim.embed(p.videos) for p in prompt_sets}
        per_sim: dict[str, Any] = {}
        for lib in tqdm(libraries, desc=f"{sim.name}: libraries", disable=not progress, leave=False):
            lib_emb = getattr(sim, "embed_library", sim.embed)(lib.videos)
            kk = resolve_k(len(lib.videos), k, k_fraction)
            per_sim[lib.name] = {
                p.tier: translation_precision(
                    sim.scores(prompt_emb[p.tier], lib_emb), p.tasks, lib.successes, kk
                )
                for p in prompt_sets
            }
        per_sim["seconds"] = time.perf_counter() - t0
        result[sim.name] = per_sim
    return result


def format_table(result: dict[str, Any]) -> str:
    """Rows: similarity, library, tier, task, precision (std), base rate, lift."""
    lines = [
        f"{'similarity':<16} {'library':<10} {'tier':<10} {'task':<18} {'prec':>6} {'(std)':>7} {'base':>6} {'lift':>5}  n"
    ]
    for sim, libs in result.items():
        for lib, tiers in libs.items():
            if not isinstance(tiers, dict):
                continue
            for tier, tasks in tiers.items():
                for task, r in tasks.items():
                    lines.append(
                        f"{sim:<16} {lib:<10} {tier:<10} {task:<18} {r['precision']:6.3f} ({r['precision_std']:5.3f}) "
                        f"{r['base_rate']:6.3f} {r['lift']:5.2f}  {r['num_prompts']}p k={r['k']} N={r['library_size']}"
                    )
    return "\n".join(lines)


# --- wiring to the project's data ------------------------------------------------------------------------------
def load_similarities(
    encoders_dir: str | Path, names: list[str], human_videos: str | None = None, mean_clips: int = 300
) -> list[Similarity]:
    """Similarities from a train_encoder output directory: vip, backbone_cosine, class_probs, dvd, and
    ``<encoder>_libcentred`` (:class:`CentredCosineSimilarity`; needs ``human_videos`` for the human mean,
    taken over ``mean_clips`` clips spread over its train split)."""
    root = Path(encoders_dir)
    sims: list[Similarity] = []
    for name in names:
        if name == "dvd":
            feats = load_video_encoder(root / "backbone_cosine")
            sims.append(DVDScore(feats, DVDSimilarity.from_pretrained(root / "dvd", feats.embedding_dim)))
        elif name.endswith("_libcentred"):
            base = name.removesuffix("_libcentred")
            if human_videos is None:
                raise ValueError(f"similarity '{name}' needs --human-videos for the human mean embedding.")
            from lerobot_vip.human_video_dataset import load_human_videos

            train = load_human_videos(human_videos, split="train")
            enc = load_video_encoder(root / base)
            picks = np.unique(np.linspace(0, len(train) - 1, min(mean_clips, len(train))).astype(int))
            clips = [
                train[int(i)]["frames"] for i in picks
            ]  # spread over the split (it may be class-ordered)
            sims.append(CentredCosineSimilarity(enc, base, enc.encode_batch(clips).mean(0)))
        else:
            sims.append(CosineSimilarity(load_video_encoder(root / name), name))
    return sims


def load_prompt_sets(
    human_videos: str, tiers: list[str], tasks: tuple[str, ...] = TASKS
) -> list[PromptVideos]:
    """The human-video dataset's prompt splits (``prompts_<tier>``), each clip labelled with its ``robot_task``
    or, where it has none, the task(s) in ``tasks`` whose SSv2 class it shows
    (``human_video_dataset.ROBOT_TASK_CLASSES``); clips for other tasks are skipped.
    """
    from lerobot_vip import human_video_dataset as hv
    from lerobot_vip.encoders.human_clips import item_fields

    class_tasks: dict[str, list[str]] = {}
    for task in tasks:
        class_tasks.setdefault(hv.canonical_class_name(hv.ROBOT_TASK_CLASSES[task]), []).append(task)
    sets = []
    for tier in tiers:
        videos, labels = [], []
        for item in hv.load_human_videos(human_videos, split=f"prompts_{tier}"):
            frames, _, name = item_fields(item)
            robot_task = item.get("robot_task", "") if isinstance(item, dict) else ""
            # a prompt generated for a robot task names it; otherwise every task its class shows
            matches = [robot_task] if robot_task else class_tasks.get(hv.canonical_class_name(name), [])
            for task in (t for t in matches if t in tasks):
                videos.append(frames)
                labels.append(task)
        if not videos:
            raise ValueError(
                f"No prompts for tasks {list(tasks)} in split prompts_{tier} of '{human_videos}'."
            )
        sets.append(PromptVideos(videos, labels, tier))
    return sets


def load_play_library(path: str | Path, name: str, seed: int | None = None) -> RobotLibrary:
    """A library cached by :func:`build_play_library` (.npz: ``videos`` and ``success_<task>`` arrays)."""
    data = np.load(path)
    successes = {k[len("success_") :]: data[k] for k in data.files if k.startswith("success_")}
    return RobotLibrary(list(data["videos"]), successes, name=name, seed=seed)


def build_play_library(
    variant: int,
    num_episodes: int,
    seed: int,
    image_size: tuple[int, int] = (96, 96),
    num_frames: int = 16,
    cache_dir: str | Path | None = "outputs/libraries",
    progress: bool = True,
    agent_agnostic: bool = False,
) -> RobotLibrary:
    """Random keypoint play episodes (``behaviours.RandomKeypointPlay``) in TableTop env ``variant``.

    With ``agent_agnostic`` the frames are rendered without the robot (``TableTopEnv.render_agent_agnostic``;
    the same episodes, the same success flags, cached as a separate ``_aa`` file).

    Episode i runs from seed ``seed + i``, as ``behaviours.rollout`` does. Only the ``num_frames`` frames the
    encoder samples from the 60 per-step observations (the frames a LeRobotDataset of the episode holds) are
    rendered, so embedding them equals embedding the full video. The cache file names the scene version
    (``scene.SCENE_VERSION``), so a library rendered by other cameras is never reused. Success flags come from
    ``tasks.achieved_tasks`` on the whole trajectory of simulator states. Cached as an .npz in ``cache_dir``.
    """
    from lerobot_vip.encoders.base import sample_frame_indices
    from lerobot_vip.envs.tabletop.behaviours import RandomKeypointPlay
    from lerobot_vip.envs.tabletop.scene import SCENE_VERSION
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv
    from lerobot_vip.envs.tabletop.tasks import achieved_tasks

    h, w = image_size
    cache = (
        Path(cache_dir)
        / (
            f"play_env{variant}_n{num_episodes}_s{seed}_{h}x{w}_f{num_frames}_scene{SCENE_VERSION}"
            + ("_aa" if agent_agnostic else "")
            + ".npz"
        )
        if cache_dir
        else None
    )
    if cache is not None and cache.is_file():
        return load_play_library(cache, name=f"env{variant}_s{seed}", seed=seed)
    env = TableTopEnv(task="close_drawer", variant=variant, image_size=image_size, obs_type="state")
    behaviour = RandomKeypointPlay()
    keep = set(sample_frame_indices(env.episode_length, num_frames).tolist())
    videos = np.empty((num_episodes, num_frames, h, w, 3), dtype=np.uint8)
    flags: dict[str, list[bool]] = {}
    for i in tqdm(range(num_episodes), desc=f"play env{variant}", disable=not progress, leave=False):
        obs, _ = env.reset(seed=seed + i)
        behaviour.reset(env, np.random.default_rng(seed + i))
        frames, states = [], [obs["environment_state"]]
        for t in range(env.episode_length):
            if t in keep:
                # the observation before action t
                frames.append(env.render_agent_agnostic() if agent_agnostic else env.render())
            obs, *_ = env.step(np.asarray(behaviour(obs), dtype=np.float32))
            states.append(obs["environment_state"])
        videos[i] = np.stack(frames)
        for task, ok in achieved_tasks(np.stack(states)).items():
            flags.setdefault(task, []).append(bool(ok))
    env.close()
    successes = {t: np.array(v) for t, v in flags.items()}
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(cache, videos=videos, **{f"success_{t}": v for t, v in successes.items()})
    return RobotLibrary(list(videos), successes, name=f"env{variant}_s{seed}", seed=seed)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--encoders", required=True, help="train_encoder output directory")
    parser.add_argument("--similarities", nargs="+", default=["vip", "backbone_cosine", "dvd", "class_probs"])
    parser.add_argument(
        "--human-videos", required=True, help="human-video dataset (dir or Hub id) with prompt splits"
    )
    parser.add_argument("--tiers", nargs="+", default=["wild", "workspace"])
    parser.add_argument(
        "--tasks", nargs="+", default=list(TASKS), help="robot tasks (default: the paper's three)"
    )
    parser.add_argument("--variants", nargs="+", type=int, default=[1])
    parser.add_argument("--num-episodes", type=int, default=800)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--k", type=int, default=None, help="top-k; default 1%% of the library")
    parser.add_argument("--k-fraction", type=float, default=0.01)
    parser.add_argument("--image-size", type=int, nargs=2, default=[96, 96], help="robot camera (H, W)")
    parser.add_argument("--cache-dir", default="outputs/libraries")
    parser.add_argument("--output", default="outputs/translation_precision.json")
    parser.add_argument(
        "--windows", nargs="+", default=[], metavar="LENGTH:STRIDE",
        help="temporal focus: also score each cosine similarity's prompts against every window of LENGTH "
        "steps (every STRIDE) of a library episode, keeping the best (WindowMaxSimilarity)",
    )  # fmt: skip
    parser.add_argument(
        "--library-frames", type=int, default=None,
        help="frames kept per library episode (default 16, the encoder's; 60 = every step, needed by --windows)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    sims = load_similarities(args.encoders, args.similarities, args.human_videos)
    try:
        windows = [parse_window(w) for w in args.windows]
    except ValueError as err:
        parser.error(str(err))
    sims += [
        WindowMaxSimilarity(s, n, st) for s in sims if isinstance(s, CosineSimilarity) for n, st in windows
    ]
    library_frames = args.library_frames or (60 if windows else 16)
    prompts = load_prompt_sets(args.human_videos, args.tiers, tuple(args.tasks))
    libraries = [
        build_play_library(
            v, args.num_episodes, args.seed, tuple(args.image_size), library_frames, cache_dir=args.cache_dir
        )
        for v in args.variants
    ]
    result = evaluate(sims, libraries, prompts, args.k, args.k_fraction)
    result["_meta"] = {**vars(args), "prompt_counts": {p.tier: len(p.tasks) for p in prompts}}
    print(format_table({k: v for k, v in result.items() if k != "_meta"}))
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    Path(args.output).write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
