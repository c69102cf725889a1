"""Build the generated human-video dataset (issue 4, item 5): resumable, parallel, with progress bars.

    python -m dataset_builders.build_human_videos --out DIR --clips-per-class N --workers 2 [--resume]

Every clip is staged to disk as soon as it is accepted, so a killed build continues with ``--resume``
and loses at most the clips that were in progress. An existing output folder is never overwritten:
without ``--resume`` the command refuses to start, and ``--resume`` refuses a folder built with other
settings. At the end the staged clips become a Hugging Face dataset (``writer.py``) and a summary
prints the counts, the speed and each class's outcome-check rejection rate. Publish the folder with
``lerobot_vip.human_video_dataset.push_to_hub``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from collections import Counter
from pathlib import Path

from tqdm import tqdm

from dataset_builders.human_videos import writer
from dataset_builders.human_videos.classes import CLASS_NAMES
from dataset_builders.human_videos.splits import BuildConfig, Job, plan_jobs


def make_clip(job: Job, config: BuildConfig):
    """The clip of one job (wild scenes or the TableTop workspace)."""
    if job.tier == "workspace":
        from dataset_builders.human_videos.workspace import generate_workspace_clip

        return generate_workspace_clip(
            job, config.num_frames, config.size, agent_agnostic=config.agent_agnostic
        )
    from dataset_builders.human_videos.generate import ClipRequest, generate_clip

    request = ClipRequest(
        job.class_name,
        job.seed,
        job.split,
        config.num_frames,
        config.size,
        job.robot_task,
        agent_agnostic=config.agent_agnostic,
        actor_offset=job.split in ("train", "validation") and actor_offset_drawn(job, config.actor_offset),
    )
    return generate_clip(request)


def actor_offset_drawn(job: Job, share: float) -> bool:
    """Whether this job's clip has its person turned from the camera: a draw from the job's own seed, so the same
    clips are turned whatever the order or the workers (``share`` 1.0: every clip, 0.0: none)."""
    import numpy as np

    return bool(np.random.default_rng([job.seed, 0xAC7]).random() < share)


def worker_context():
    """Processes started by a fork server that has imported the generator once: workers start fast and never
    inherit a GL context from the parent (forking one hangs EGL)."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(
        ["dataset_builders.human_videos.generate", "dataset_builders.build_human_videos"]
    )
    return ctx


_CONFIG: BuildConfig | None = None
_OUT: Path | None = None


def _init_worker(out: str, config: dict) -> None:
    global _CONFIG, _OUT
    _OUT, _CONFIG = Path(out), BuildConfig.from_dict(config)
    os.environ.setdefault("MUJOCO_GL", "egl")


def _work(job: Job) -> tuple[str, str, dict | str]:
    """Generate and stage one job -> (key, "ok" | "failed", rejections | error)."""
    try:
        clip = make_clip(job, _CONFIG)
    except Exception as e:  # a job that cannot be generated is reported, never silently dropped
        return job.key, "failed", f"{type(e).__name__}: {e}"
    writer.stage_clip(_OUT, job, clip)
    return job.key, "ok", clip.rejections


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter
    )
    p.add_argument("--out", type=Path, required=True, help="output folder (must not exist unless --resume)")
    p.add_argument("--clips-per-class", type=int, default=100, help="train clips per class")
    p.add_argument(
        "--val-clips-per-class", type=int, default=None, help="default: max(2, clips-per-class // 10)"
    )
    p.add_argument(
        "--prompts-per-task", type=int, default=5, help="prompts per robot task in each prompt tier"
    )
    p.add_argument("--num-frames", type=int, default=16)
    p.add_argument("--size", type=int, default=96, help="frame height and width (pixels)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--classes", nargs="+", default=None, help="SSv2 class names (default: all generated classes)"
    )
    p.add_argument("--no-workspace-prompts", action="store_true", help="skip the TableTop prompt tier")
    p.add_argument(
        "--workspace-train-clips-per-class",
        type=int,
        default=0,
        help="add a train_workspace split (hand in the TableTop scene) for an encoder that may see it",
    )
    p.add_argument(
        "--workspace-variant",
        type=int,
        default=None,
        choices=[1, 2, 3, 4],
        help="film every in-workspace prompt in this TableTop variant (scene and camera); default: cycle 1-4",
    )
    p.add_argument(
        "--agent-agnostic",
        action="store_true",
        help="render every clip without the hand and forearm (a named variant; lerobot_vip/agent_agnostic.py)",
    )
    p.add_argument(
        "--actor-offset",
        type=float,
        nargs="?",
        const=1.0,
        default=0.0,
        metavar="SHARE",
        help="the person of the wild train and validation clips (all, or this share of them) acts turned up to 65 "
        "degrees from the camera, filmed obliquely (a named variant of the bridge; prompts stay camera-aligned)",
    )
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--resume", action="store_true", help="continue a killed build in --out")
    p.add_argument("--keep-staging", action="store_true", help="keep the per-clip files after finalising")
    return p.parse_args(argv)


def config_from_args(args: argparse.Namespace) -> BuildConfig:
    val = (
        args.val_clips_per_class
        if args.val_clips_per_class is not None
        else max(2, args.clips_per_class // 10)
    )
    return BuildConfig(
        clips_per_class=args.clips_per_class,
        val_clips_per_class=val,
        prompts_per_task=args.prompts_per_task,
        num_frames=args.num_frames,
        size=args.size,
        seed=args.seed,
        classes=tuple(args.classes) if args.classes else CLASS_NAMES,
        workspace_prompts=not args.no_workspace_prompts,
        workspace_train_clips_per_class=args.workspace_train_clips_per_class,
        workspace_variant=args.workspace_variant,
        agent_agnostic=args.agent_agnostic,
        actor_offset=args.actor_offset,
    )


def prepare_out(out: Path, config: BuildConfig, resume: bool) -> None:
    """Create ``out`` or check that resuming it is safe; never overwrite a different build."""
    cfg_file = out / writer.CONFIG_FILE
    if out.exists() and any(out.iterdir()):
        if not resume:
            sys.exit(
                f"error: {out} exists and is not empty; pass --resume to continue that build or pick another --out"
            )
        if not cfg_file.exists():
            sys.exit(
                f"error: {out} holds no {writer.CONFIG_FILE}; it is not a human-video build, refusing to touch it"
            )
        # read through BuildConfig, so a build from before a field existed compares with its default
        old = BuildConfig.from_dict(json.loads(cfg_file.read_text())).to_dict()
        if old != config.to_dict():
            diff = {k: (old.get(k), v) for k, v in config.to_dict().items() if old.get(k) != v}
            sys.exit(f"error: --resume with other settings than the build in {out}: {diff} (old, new)")
        return
    out.mkdir(parents=True, exist_ok=True)
    cfg_file.write_text(json.dumps(config.to_dict(), indent=2))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    config = config_from_args(args)
    out = args.out
    prepare_out(out, config, args.resume)
    if (out / writer.INFO_FILE).exists():
        print(f"{out}: already complete ({writer.INFO_FILE} present); nothing to do.")
        return 0
    removed = writer.clean_partial(out) if args.resume else 0
    jobs = plan_jobs(config)
    pending = [j for j in jobs if not writer.is_staged(out, j)]
    print(
        f"{len(jobs)} clips planned, {len(jobs) - len(pending)} already staged, {len(pending)} to generate"
        + (f" ({removed} partial files removed)" if removed else "")
    )
    failures: dict[str, str] = {}
    rejections: Counter[str] = Counter()
    t0 = time.perf_counter()
    if pending:
        ctx = worker_context()
        with ctx.Pool(args.workers, initializer=_init_worker, initargs=(str(out), config.to_dict())) as pool:
            bar = tqdm(
                pool.imap_unordered(_work, pending, chunksize=1),
                total=len(pending),
                desc="clips",
                unit="clip",
            )
            for key, status, detail in bar:
                if status == "ok":
                    rejections.update(detail)
                else:
                    failures[key] = detail
                    tqdm.write(f"failed {key}: {detail}")
    seconds = time.perf_counter() - t0
    n_new = len(pending) - len(failures)
    if failures:
        print(
            f"{len(failures)} of {len(pending)} clips failed; the {n_new} others are staged. Not finalising: "
            f"fix the cause and rerun with --resume. First failures: {dict(list(failures.items())[:3])}"
        )
        return 1
    print("finalising: writing parquet shards ...")
    info = writer.finalize(out, config, jobs, keep_staging=args.keep_staging)
    print(f"\n{out}: {sum(info['splits'].values())} clips {info['splits']}")
    if n_new:
        print(
            f"generated {n_new} clips in {seconds:.1f} s: {n_new / seconds:.2f} clips/s with {args.workers} workers"
        )
    print("outcome-check rejection rate per class (rejected attempts / attempts):")
    for c, s in info["outcome_checks"].items():
        print(f"  {s['rejection_rate']:6.1%}  {c}  {s['rejections']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
