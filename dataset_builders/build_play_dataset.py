"""Robot play data for ViP: TableTop episodes as a LeRobotDataset (paper IV-A, DVD's random data).

    python -m dataset_builders.build_play_dataset --out data/play_v1 --variant 1 --episodes 800 \
        --workers 2 [--encoder artifacts/encoder] [--behaviour random | object | expert:close_drawer]

Each episode i runs with seed ``--seed + i`` (env reset and behaviour): random keypoint play by
default (no task, no label), object-centric play (``--behaviour object``: keypoints near the objects,
still no task; a named play variant, ``ObjectCentricPlay``), or a scripted expert. Generation runs on
``--workers`` processes and writes each finished episode to ``<out>.staging/`` atomically; a killed
build rerun with the same command resumes there, losing at most the episodes in progress. The LeRobotDataset is written
from the staging folder in episode order by ``DirectEpisodeWriter`` (``--writer direct``, the default: whole episodes
from memory, LeRobot's layout, schema and metadata code, 2.2x faster than LeRobot's per-frame recording writer, the
same frames and statistics); with ``--workers`` >= 2 it writes while the workers simulate (the default build is 2.0x
the simulate-then-write one end to end, ``eval.bench_play_builder``). ``--writer lerobot`` (and ``--videos``) writes
through LeRobot's own ``add_frame`` / ``save_episode`` after the simulation, by ``--workers`` processes on contiguous
shards merged with LeRobot's ``aggregate_datasets``.
An interrupted writing is redone from the staged episodes; an existing output is never overwritten.

The dataset carries no task label. Which tasks each episode happened to achieve (by the simulator's
success tests) is written beside it, in ``meta/vip_episode_outcomes.json``, for evaluation only
(translation precision, base rates); training never reads it.

With ``--encoder`` each episode also gets ``observation.video_embedding`` = f_theta(episode frames),
the same value ``dataset_builders.embed_dataset`` would compute from the stored frames.

With ``--agent-agnostic`` the camera frames are rendered without the robot (``lerobot_vip/agent_agnostic.py``):
the same episodes (seeds, actions, states, outcomes), a view no policy can act on. Embedded with an encoder of
the agent-agnostic variant, it is the retrieval library that ``python -m lerobot_vip.rekey_library`` puts into
a key/value ViP checkpoint trained on the ordinary play data of the same seeds.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import shutil
import threading
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

OUTCOMES_FILE = "meta/vip_episode_outcomes.json"
STAGING_ARGS = "build_args.json"
REPO_ID_DEFAULT = "local/vip_tabletop_play"

_worker_env = None
_worker_behaviour_spec = None


def _init_worker(variant: int, image_size: int, behaviour: str, agent_agnostic: bool = False) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

    global _worker_env, _worker_behaviour_spec
    task = behaviour.split(":", 1)[1] if behaviour.startswith("expert:") else "close_drawer"
    _worker_env = TableTopEnv(
        task=task, variant=variant, image_size=(image_size, image_size), render_robot=not agent_agnostic
    )
    _worker_behaviour_spec = behaviour


def make_behaviour(spec: str):
    from lerobot_vip.envs.tabletop.behaviours import ObjectCentricPlay, RandomKeypointPlay, scripted_expert

    if spec == "random":
        return RandomKeypointPlay()
    if spec == "object":
        return ObjectCentricPlay()
    if spec.startswith("expert:"):
        return scripted_expert(spec.split(":", 1)[1])
    raise ValueError(
        f"--behaviour={spec!r}: use 'random' (DVD's play), 'object' (object-centric play) or 'expert:<task>' "
        "(e.g. expert:close_drawer)."
    )


def _generate(job: tuple[int, int, str]) -> int:
    """Worker: roll out one episode and stage it as <staging>/episode_XXXXXX.npz (atomic rename)."""
    from lerobot_vip.envs.tabletop.behaviours import rollout

    episode, seed, staging = job
    ep = rollout(_worker_env, make_behaviour(_worker_behaviour_spec), seed)
    final = Path(staging) / f"episode_{episode:06d}.npz"
    tmp = final.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp,
        frames=ep["frames"],
        agent_pos=ep["agent_pos"].astype(np.float32),
        environment_state=ep["environment_state"].astype(np.float32),
        actions=ep["actions"].astype(np.float32),
        success=json.dumps(ep["success"]),
        seed=seed,
    )
    os.replace(tmp, final)
    return episode


def prepare_staging(args: argparse.Namespace, staging: Path) -> list[tuple[int, int, str]]:
    """Check ``staging`` against this build's settings (a resumed build must have the same) and list the
    episodes still to simulate: ``(episode index, seed, staging folder)`` jobs for ``_generate``."""
    staging.mkdir(parents=True, exist_ok=True)
    build_args = {k: getattr(args, k) for k in ("variant", "episodes", "seed", "image_size", "behaviour")}
    if getattr(args, "agent_agnostic", False):
        build_args["agent_agnostic"] = True
    args_file = staging / STAGING_ARGS
    if args_file.exists():
        previous = json.loads(args_file.read_text())
        if previous != build_args:
            raise ValueError(
                f"'{staging}' holds a partial build with other settings {previous}; rerun with those settings to "
                f"resume it, or remove the folder to start over (asked for {build_args})."
            )
    else:
        args_file.write_text(json.dumps(build_args, indent=2))
    for stale in staging.glob("*.tmp.npz"):
        stale.unlink()
    done = {int(p.stem.split("_")[1]) for p in staging.glob("episode_*.npz")}
    todo = [(i, args.seed + i, str(staging)) for i in range(args.episodes) if i not in done]
    if done:
        print(f"resuming: {len(done)} of {args.episodes} episodes already staged in {staging}")
    return todo


def _worker_initargs(args: argparse.Namespace) -> tuple:
    return args.variant, args.image_size, args.behaviour, getattr(args, "agent_agnostic", False)


def stage_episodes(args: argparse.Namespace, staging: Path) -> None:
    """Simulate every episode not yet staged (``--workers`` processes), then return."""
    todo = prepare_staging(args, staging)
    if not todo:
        return
    initargs = _worker_initargs(args)
    start = time.perf_counter()
    if args.workers <= 1:
        global _worker_env
        _init_worker(*initargs)
        for job in tqdm(todo, desc="episodes", unit="ep"):
            _generate(job)
        _worker_env.close()  # in this process: its EGL context must not outlive the interpreter's teardown
        _worker_env = None
    else:
        with mp.get_context("spawn").Pool(args.workers, initializer=_init_worker, initargs=initargs) as pool:
            for _ in tqdm(pool.imap_unordered(_generate, todo), total=len(todo), desc="episodes", unit="ep"):
                pass
    _print_simulated(len(todo), time.perf_counter() - start, args.workers)


def _print_simulated(episodes: int, seconds: float, workers: int) -> None:
    print(
        f"generated {episodes} episodes in {seconds:.1f} s ({episodes / seconds:.2f} episodes/s, {workers} workers)"
    )


class BackgroundSimulation:
    """``stage_episodes``' worker pool running in the background while this process writes the dataset (the
    direct writer with ``--workers`` >= 2): episodes are staged as they finish; ``wait(path)`` returns once
    ``path`` is staged and raises as soon as the simulation has failed. Leaving the block on an error (or a
    kill) terminates the workers; what they staged stays for the resumed build."""

    def __init__(self, args: argparse.Namespace, todo: list[tuple[int, int, str]]):
        self.args, self.todo = args, todo
        self.error: BaseException | None = None
        self.pool = self.thread = None

    def __enter__(self) -> BackgroundSimulation:
        if self.todo:
            context = mp.get_context("spawn")
            self.pool = context.Pool(
                self.args.workers, initializer=_init_worker, initargs=_worker_initargs(self.args)
            )
            self.thread = threading.Thread(target=self._simulate, daemon=True)
            self.thread.start()
        return self

    def _simulate(self) -> None:
        start = time.perf_counter()
        try:
            # the jobs go out in index order, so the writer, which takes them in that order, rarely waits
            jobs = self.pool.imap_unordered(_generate, self.todo)
            for _ in tqdm(jobs, total=len(self.todo), desc="simulating", unit="ep", position=1):
                pass
        except BaseException as error:  # handed to the writing thread by wait()
            self.error = error
            return
        _print_simulated(len(self.todo), time.perf_counter() - start, self.args.workers)

    def wait(self, path: Path) -> None:
        while not path.exists():
            if self.error is not None:
                raise RuntimeError(f"the simulation stopped before staging '{path.name}'") from self.error
            if self.thread is None or not self.thread.is_alive():
                if path.exists():
                    return
                raise FileNotFoundError(f"'{path}' was never staged: the simulation ended without it")
            time.sleep(0.05)

    def __exit__(self, exc_type, exc, traceback) -> None:
        if self.pool is None:
            return
        if exc_type is None:
            self.thread.join()
            self.pool.close()
        else:
            self.pool.terminate()
        self.pool.join()


def _features(image_size: int, videos: bool, embedding_dim: int | None) -> dict:
    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING

    features = {
        "observation.image": {
            "dtype": "video" if videos else "image",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {
            "dtype": "float32",
            "shape": (4,),
            "names": ["ee_x", "ee_y", "ee_z", "gripper"],
        },
        "observation.environment_state": {"dtype": "float32", "shape": (9,), "names": None},
        "action": {"dtype": "float32", "shape": (4,), "names": ["dx", "dy", "dz", "gripper"]},
    }
    if embedding_dim is not None:
        features[OBS_VIDEO_EMBEDDING] = {"dtype": "float32", "shape": (embedding_dim,), "names": None}
    return features


def _load_encoder(encoder_path: str | None):
    if not encoder_path:
        return None
    from lerobot_vip.encoders import load_video_encoder

    return load_video_encoder(encoder_path)


def _task(behaviour: str) -> str:
    """The one LeRobot task string of every episode (not a label: the same for all play episodes)."""
    return {"random": "random play", "object": "object-centric play"}.get(behaviour, "scripted demonstration")


def _outcome(index: int, ep) -> dict:
    return {"episode_index": index, "seed": int(ep["seed"]), "success": json.loads(str(ep["success"]))}


def _fps() -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

    return int(TableTopEnv.metadata["render_fps"])


def _write_direct(root: Path, files: list[Path], args: argparse.Namespace, simulation=None) -> list[dict]:
    """Write the staged episodes ``files`` (in this order) with ``DirectEpisodeWriter``; with ``simulation``
    (a ``BackgroundSimulation``) wait for each file as the workers stage it. Returns the episodes' outcomes."""
    from dataset_builders.direct_episode_writer import DirectEpisodeWriter
    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING

    encoder = _load_encoder(args.encoder)
    features = _features(args.image_size, False, encoder.embedding_dim if encoder is not None else None)
    writer = DirectEpisodeWriter(args.repo_id, root, _fps(), features, robot_type="vx300s")
    outcomes = []
    for index, file in enumerate(tqdm(files, desc="writing dataset", unit="ep", position=0)):
        if simulation is not None:
            simulation.wait(file)
        ep = np.load(file)
        frames = ep["frames"]
        columns = {
            "observation.image": frames,
            "observation.state": ep["agent_pos"],
            "observation.environment_state": ep["environment_state"],
            "action": ep["actions"],
        }
        if encoder is not None:  # one embedding per episode, repeated on each of its frames
            embedding = np.asarray(encoder.encode(frames, source=file.name), dtype=np.float32)
            columns[OBS_VIDEO_EMBEDDING] = np.repeat(embedding[None], len(frames), axis=0)
        writer.add_episode(columns, _task(args.behaviour))
        outcomes.append(_outcome(index, ep))
    writer.finalize()
    return outcomes


def _write_dataset(job: tuple) -> list[dict]:
    """LeRobot's recording writer (``--writer lerobot``): write staged episodes ``files`` as one LeRobotDataset at
    ``root`` frame by frame; returns their outcomes, numbered from ``first_index`` (a shard's position in the whole
    build). Runs in the main process or a shard worker."""
    root, files, repo_id, encoder_path, behaviour, image_size, videos, first_index, position = job
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING

    encoder = _load_encoder(encoder_path)
    features = _features(image_size, videos, encoder.embedding_dim if encoder is not None else None)
    dataset = LeRobotDataset.create(
        repo_id, fps=_fps(), features=features, root=root, robot_type="vx300s", use_videos=videos
    )
    task = _task(behaviour)
    outcomes = []
    desc = "writing dataset" if position is None else f"writing shard {position}"
    for offset, file in enumerate(tqdm(files, desc=desc, unit="ep", position=position or 0)):
        ep = np.load(file)
        frames = ep["frames"]
        embedding = encoder.encode(frames, source=Path(file).name) if encoder is not None else None
        for t in range(len(frames)):
            frame = {
                "observation.image": frames[t],
                "observation.state": ep["agent_pos"][t],
                "observation.environment_state": ep["environment_state"][t],
                "action": ep["actions"][t],
                "task": task,
            }
            if embedding is not None:
                frame[OBS_VIDEO_EMBEDDING] = embedding
            dataset.add_frame(frame)
        dataset.save_episode()
        outcomes.append(_outcome(first_index + offset, ep))
    dataset.finalize()
    return outcomes


def writer_of(args: argparse.Namespace) -> str:
    """'direct' or 'lerobot': videos are written by LeRobot's writer only."""
    writer = getattr(args, "writer", "direct")
    return "lerobot" if args.videos else writer


def assemble_dataset(
    args: argparse.Namespace, staging: Path, out: Path, simulation: BackgroundSimulation | None = None
):
    """Write the LeRobotDataset from the staged episodes (and their embeddings with --encoder).

    The direct writer (default) writes episodes 0 .. N-1 in one process, waiting for each with ``simulation``
    when the workers are still staging them. LeRobot's writer (``--writer lerobot``) with ``--workers`` W > 1
    splits the staged episodes into W contiguous shards, each written as its own LeRobotDataset by one process,
    then merged in order with LeRobot's ``aggregate_datasets`` (the way LeRobot ports large datasets). The merged
    dataset equals a one-process build; LeRobot's merge re-reads and re-embeds every image frame in one process,
    so on 2 cores at 96 px the gain is small (1.10x, ``python -m eval.bench_play_builder``)."""
    partial = out.with_name(out.name + ".assembling")
    if partial.exists():
        shutil.rmtree(partial)  # an interrupted assembly: rebuilt from the staged episodes
    start = time.perf_counter()
    if writer_of(args) == "direct":
        files = [staging / f"episode_{i:06d}.npz" for i in range(args.episodes)]
        outcomes, shards = _write_direct(partial, files, args, simulation), 1
    else:
        files = [str(f) for f in sorted(staging.glob("episode_*.npz"))]
        outcomes, shards = _write_lerobot(partial, files, args)
    elapsed = time.perf_counter() - start
    print(
        f"wrote the LeRobotDataset in {elapsed:.1f} s ({len(files) / elapsed:.2f} episodes/s, {writer_of(args)} "
        f"writer, {shards} process(es))"
    )
    return _finish(args, partial, out, outcomes)


def _write_lerobot(partial: Path, files: list[str], args: argparse.Namespace) -> tuple[list[dict], int]:
    shards = max(1, min(args.workers, len(files) // 8))  # tiny builds: one process (start-up costs more)
    common = (args.repo_id, args.encoder, args.behaviour, args.image_size, args.videos)
    if shards == 1:
        outcomes = _write_dataset((partial, files, *common, 0, None))
    else:
        bounds = np.linspace(0, len(files), shards + 1).astype(int)
        parts = partial.with_name(partial.name + ".shards")
        if parts.exists():
            shutil.rmtree(parts)
        jobs = [
            (parts / f"shard_{i}", files[a:b], f"{args.repo_id}_shard_{i}", *common[1:], int(a), i)
            for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True))
        ]
        with mp.get_context("spawn").Pool(shards) as pool:
            outcomes = [o for shard in pool.map(_write_dataset, jobs) for o in shard]
        from lerobot.datasets.aggregate import aggregate_datasets

        aggregate_datasets(
            repo_ids=[job[2] for job in jobs], aggr_repo_id=args.repo_id, roots=[job[0] for job in jobs],
            aggr_root=partial,
        )  # fmt: skip
        shutil.rmtree(parts)
    return outcomes, shards


def _finish(args: argparse.Namespace, partial: Path, out: Path, outcomes: list[dict]) -> dict:
    """Write the evaluation-only outcomes and the embedding record beside the data, then move the finished
    dataset into place (``out`` appears complete or not at all)."""
    meta = {
        "note": "Evaluation-only labels (simulator success tests); ViP training never reads this file.",
        "variant": args.variant,
        "behaviour": args.behaviour,
        # True: the camera frames leave the robot out (a retrieval library of the agent-agnostic variant, which
        # no policy can act on; lerobot_vip.rekey_library puts its keys into a trained key/value checkpoint)
        "agent_agnostic": bool(getattr(args, "agent_agnostic", False)),
        "seeds": [args.seed, args.seed + args.episodes - 1],
        "base_rates": {
            task: float(np.mean([o["success"][task] for o in outcomes])) for task in outcomes[0]["success"]
        },
        "episodes": outcomes,
    }
    (partial / OUTCOMES_FILE).write_text(json.dumps(meta, indent=1))
    if args.encoder:  # which encoder made observation.video_embedding (checked by training and retrieval)
        from lerobot_vip.embedding_provenance import encoder_record, write_embedding_record
        from lerobot_vip.encoders import load_video_encoder

        write_embedding_record(
            partial, encoder_record(load_video_encoder(args.encoder), args.encoder, "observation.image")
        )
    os.replace(partial, out)
    return meta


def load_episode_outcomes(root: str | Path) -> dict:
    """The evaluation-only per-episode success labels written beside a play dataset."""
    path = Path(root) / OUTCOMES_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"'{path}' not found: '{root}' was not built by dataset_builders.build_play_dataset."
        )
    return json.loads(path.read_text())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--variant", type=int, default=1, choices=[1, 2, 3, 4])
    parser.add_argument("--episodes", type=int, default=800)
    parser.add_argument("--seed", type=int, default=0, help="episode i uses seed + i")
    parser.add_argument("--image-size", type=int, default=96)
    parser.add_argument(
        "--behaviour",
        default="random",
        help="'random' (play), 'object' (object-centric play) or 'expert:<task>'",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--encoder", default=None, help="add observation.video_embedding with this encoder")
    parser.add_argument("--videos", action="store_true", help="store the camera as MP4 (default: PNG frames)")
    parser.add_argument(
        "--writer",
        choices=["direct", "lerobot"],
        default=None,
        help="'direct' (default for PNG frames: whole episodes, written while --workers >= 2 simulate) or "
        "'lerobot' (LeRobot's add_frame / save_episode after the simulation; the only writer of --videos)",
    )
    parser.add_argument("--repo-id", default=REPO_ID_DEFAULT)
    parser.add_argument("--keep-staging", action="store_true")
    parser.add_argument(
        "--agent-agnostic",
        action="store_true",
        help="render the camera without the robot: a retrieval library for the agent-agnostic variant (not for "
        "training a policy, which must see the arm)",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    if args.videos and args.writer == "direct":
        parser.error("--writer direct writes PNG frames only: drop --videos, or use --writer lerobot")
    args.writer = args.writer or ("lerobot" if args.videos else "direct")
    make_behaviour(args.behaviour)  # fail fast on a bad spec
    out = args.out
    if out.exists():
        raise FileExistsError(f"Output '{out}' already exists; choose another --out or remove it.")
    staging = out.with_name(out.name + ".staging")
    if args.writer == "direct" and args.workers >= 2:  # write while the workers simulate
        with BackgroundSimulation(args, prepare_staging(args, staging)) as simulation:
            meta = assemble_dataset(args, staging, out, simulation)
    else:
        stage_episodes(args, staging)
        meta = assemble_dataset(args, staging, out)
    if not args.keep_staging:
        shutil.rmtree(staging)
    rates = ", ".join(f"{t} {r:.1%}" for t, r in meta["base_rates"].items())
    print(
        f"wrote {args.episodes} episodes (variant {args.variant}, seeds {meta['seeds']}) to {out}\nbase rates: {rates}"
    )


if __name__ == "__main__":
    main()
