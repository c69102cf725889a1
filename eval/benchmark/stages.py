"""The benchmark's artifacts, each made by the project's real CLIs, each reused when it exists.

A stage whose output is complete is reused, never overwritten; a killed stage resumes (human videos,
play data: their builders' own resume; training: LeRobot's ``--resume``) or, when nothing of it can be
kept, its folder is set aside as ``<name>.failed-<time>`` (never deleted) and the stage reruns.

Layout under ``--out`` (s = training seed, v = variant):

    human/                       generated human videos (train / validation / held-out prompt splits)
    prompts/<tier>_v<v>.json     prompt sets of held-out human clips (+ the .npy clips)
    human_agent_agnostic/        the same clips without the hand (the agent-agnostic variant's row only)
    prompts_agent_agnostic/      its prompt sets
    human_workspace_clips/       the same training clips plus human clips filmed in the robot's workspace
                                 (train_workspace; the workspace-clips rows only; no prompts)
    human_agent_agnostic_workspace_clips/  the same without the hand
    s<s>/encoders/               train_encoder output: vip/ (f_theta, SupCon), backbone_cosine/, dvd/, ...
    s<s>/encoders_agent_agnostic/  the same trained on human_agent_agnostic/
    s<s>/encoders_workspace_clips/, encoders_agent_agnostic_workspace_clips/  trained on those with
                                 --include-workspace-train
    s<s>/v<v>/play/              random-play LeRobotDataset embedded with f_theta (no task labels)
    s<s>/v<v>/play_cosine/       the same episodes embedded with backbone_cosine (the cosine row)
    s<s>/v<v>/play_windows/      the same episodes cut into segment windows (the vip_segment_windows row)
    s<s>/v<v>/vip_cosine/        the key/value vip checkpoint re-keyed with those embeddings (the cosine row)
    s<s>/v<v>/play_agent_agnostic/  the same episodes rendered without the robot, embedded by that encoder
    s<s>/v<v>/vip_agent_agnostic/   the vip checkpoint re-keyed with those embeddings (lerobot_vip.rekey_library)
    s<s>/v<v>/play_workspace_clips/, play_agent_agnostic_workspace_clips/  play / play_agent_agnostic
                                 re-embedded by the workspace-clips encoders (embed_dataset --replace-embedding)
    s<s>/v<v>/vip_workspace_clips/, vip_agent_agnostic_workspace_clips/  the vip checkpoint re-keyed with them
    s<s>/v<v>/train_<name>/      lerobot-train outputs: vip, vip_paper_design, vip_cosine (the paper's design
                                 only), act_play, diffusion_play,
                                 act_expert_<task>, diffusion_expert_<task>
    v<v>/expert_<task>/          labelled scripted-expert demos of one task (the *_expert rows only)
    v<v>/demos_<task>/           labelled scripted-expert demos for the Table I similarity (variants 1 and 4)
    s<s>/dvd_<setting>/          DVD trained on human videos + those demos (seen_robot_demos | unseen_robot_demos)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

EXPERT_SEED = 4_000_000
# this checkout: every stage's CLI imports its code from here, whichever clone the shared environment's editable
# install points at (two clones sharing one cached venv would otherwise run each other's code)
REPO_ROOT = Path(__file__).resolve().parents[2]
STAGE_TIME_SUFFIX = ".seconds.json"  # beside a stage's log: how long its last completed run took


def stage_kind(log_name: str) -> str:
    """What a stage's log is of, for the report's time table: ``train_vip_paper_design.log`` -> ``train ViP``."""
    stem = log_name.split(".")[0]
    for prefix, kind in (
        ("train_act_expert", "train ACT (expert)"), ("train_diffusion_expert", "train Diffusion (expert)"),
        ("train_act", "train ACT (play)"), ("train_diffusion", "train Diffusion (play)"), ("train_vip", "train ViP"),
        ("play", "build play dataset"), ("expert_", "build expert demos"), ("demos_", "build expert demos"),
        ("human", "generate human videos"), ("encoders", "train encoders"), ("dvd_", "train DVD (robot demos)"),
        ("rekey", "re-key a checkpoint"),
    ):  # fmt: skip
        if stem.startswith(prefix):
            return kind
    return stem


def stage_times(out: Path) -> list[dict]:
    """Every stage's last completed run under ``out/logs``: [{"stage", "kind", "seconds"}] (a resumed stage
    counts its last invocation only)."""
    logs = Path(out) / "logs"
    return [
        {
            "stage": str(p.relative_to(logs)).removesuffix(STAGE_TIME_SUFFIX),
            "kind": stage_kind(p.name),
            "seconds": json.loads(p.read_text())["seconds"],
        }
        for p in sorted(logs.rglob(f"*{STAGE_TIME_SUFFIX}"))
    ]


def run(cmd: list[str], log_file: Path, quiet: bool = False) -> None:
    """Run a CLI, teeing its output to ``log_file`` (and the terminal unless ``quiet``); fail with the log's tail.
    A run that completes writes its wall time beside the log (``<log>.seconds.json``)."""
    print("$ " + " ".join(cmd), flush=True)
    start = time.perf_counter()
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO_ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "HF_HUB_OFFLINE": "1",
        "WANDB_MODE": "disabled",
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
    }
    log_file.parent.mkdir(parents=True, exist_ok=True)
    with open(log_file, "wb") as f:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
        for chunk in iter(lambda: proc.stdout.read1(4096), b""):  # progress bars included, as they come
            if not quiet:
                sys.stdout.buffer.write(chunk)
                sys.stdout.flush()
            f.write(chunk)
        proc.wait()
    if proc.returncode != 0:
        tail = log_file.read_text(errors="replace")[-3000:]
        raise RuntimeError(f"command failed ({proc.returncode}); last lines of {log_file}:\n{tail}")
    seconds = time.perf_counter() - start
    log_file.with_name(log_file.name + STAGE_TIME_SUFFIX).write_text(json.dumps({"seconds": seconds}))


def bin_path(name: str) -> str:
    """A console script of this Python's environment (lerobot-train, lerobot-eval)."""
    return str(Path(sys.executable).with_name(name))


def set_aside(path: Path) -> None:
    """Keep a half-made output for inspection, out of the way of the rerun."""
    target = path.with_name(f"{path.name}.failed-{int(time.time())}")
    path.rename(target)
    print(f"set aside the unfinished {path} as {target}")


def human_videos(
    out: Path,
    clips_per_class: int,
    prompts_per_task: int,
    variants: tuple[int, ...],
    agent_agnostic: bool = False,
    workspace_clips: bool = False,
) -> Path:
    """The generated human dataset. One variant: every in-workspace prompt is filmed in it; several: prompt
    i of a task is filmed in variant 1 + i % 4, so ``prompts_per_task`` of them per variant are made. With
    ``agent_agnostic``: the same clips rendered without the hand, ``human_agent_agnostic/``. With
    ``workspace_clips`` (the named variant's encoder data): the same training and validation clips, no prompts,
    plus a train_workspace split of ``clips_per_class`` human clips per robot task filmed in the TableTop
    scene by the training hands, ``human[_agent_agnostic]_workspace_clips/``."""
    name = (
        "human"
        + ("_agent_agnostic" if agent_agnostic else "")
        + ("_workspace_clips" if workspace_clips else "")
    )
    path = out / name
    if (path / "human_videos.json").exists():
        print(f"reusing {path}")
        return path
    one_variant = len(variants) == 1
    per_task = 0 if workspace_clips else prompts_per_task if one_variant else 4 * prompts_per_task
    cmd = [
        sys.executable, "-m", "dataset_builders.build_human_videos", "--out", str(path),
        "--clips-per-class", str(clips_per_class), "--prompts-per-task", str(per_task), "--workers", "2",
    ]  # fmt: skip
    if one_variant:
        cmd += ["--workspace-variant", str(variants[0])]
    if agent_agnostic:
        cmd += ["--agent-agnostic"]
    if workspace_clips:
        cmd += ["--no-workspace-prompts", "--workspace-train-clips-per-class", str(clips_per_class)]
    run(cmd + (["--resume"] if path.exists() else []), out / "logs" / f"{path.name}.log")
    return path


def prompt_set(
    out: Path, human: Path, tier: str, variant: int, tasks: tuple[str, ...], per_task: int,
    folder_name: str = "prompts",
) -> Path:  # fmt: skip
    """A prompt set (``lerobot_vip.prompts``) of ``per_task`` held-out human clips per task, for one tier
    and variant (in-workspace clips filmed in that variant; in-the-wild clips have no variant), under
    ``out/folder_name``."""
    from lerobot_vip.envs.tabletop.tasks import TASKS
    from lerobot_vip.human_video_dataset import load_human_videos

    folder = out / folder_name
    index = folder / f"{tier}_v{variant}.json"
    if index.exists():
        return index
    folder.mkdir(parents=True, exist_ok=True)
    entries = {task: {"videos": [], "aliases": [TASKS[task].description]} for task in tasks}
    for item in load_human_videos(human, split=f"prompts_{tier}"):
        task = item.get("robot_task")
        filmed_in = (item.get("style") or {}).get("tabletop_variant")
        if task not in entries or len(entries[task]["videos"]) >= per_task:
            continue
        if tier == "workspace" and filmed_in != variant:
            continue
        name = f"{tier}_v{variant}_{task}_{len(entries[task]['videos'])}.npy"
        np.save(folder / name, item["frames"])
        entries[task]["videos"].append(name)
    missing = {t: len(e["videos"]) for t, e in entries.items() if len(e["videos"]) < per_task}
    if missing:
        raise RuntimeError(
            f"The human dataset '{human}' has fewer than {per_task} {tier} prompts (variant {variant}) for "
            f"{missing}: rebuild it with more --prompts-per-task (move it away; the benchmark rebuilds it)."
        )
    index.write_text(json.dumps(entries, indent=2))
    return index


def module_stage(path: Path, module: str, args: list[str], log: Path) -> Path:
    """``python -m module --output-dir path ...``, reused once its ``metrics.json`` exists (a killed run's
    partial folder is set aside first)."""
    if (path / "metrics.json").exists():
        print(f"reusing {path}")
        return path
    if path.exists():
        set_aside(path)
    run([sys.executable, "-m", module, "--output-dir", str(path), *args], log)
    return path


def encoders(
    out: Path, human: Path, seed: int, epochs: int, extra_args: tuple[str, ...], name: str = "encoders"
) -> Path:
    """train_encoder on the human train split only (the paper's setting): ``s<seed>/<name>``."""
    args = ["--dataset", str(human), "--epochs", str(epochs), "--seed", str(seed), "--threads", "2", "--no-progress",
            *extra_args]  # fmt: skip
    return module_stage(
        out / f"s{seed}" / name,
        "lerobot_vip.encoders.train_encoder",
        args,
        out / "logs" / f"{name}_s{seed}.log",
    )


def dvd_with_robot_demos(
    out: Path, human: Path, seed: int, encoders: Path, setting: str, demos: list[tuple[Path, str]], steps: int
) -> Path:
    """The paper's Table I similarity (not zero-shot): DVD trained on the human train split plus labelled
    robot demos, ``s<seed>/dvd_<setting>`` (a ``--policy.dvd_path``); reused when complete."""
    args = ["--encoders", str(encoders), "--human-videos", str(human), "--setting", setting, "--steps", str(steps),
            "--seed", str(seed), "--threads", "2", "--no-progress",
            "--robot-demos", *(f"{root}:{task}" for root, task in demos)]  # fmt: skip
    return module_stage(
        out / f"s{seed}" / f"dvd_{setting}", "lerobot_vip.encoders.train_dvd_robot_demos", args,
        out / "logs" / f"dvd_{setting}_s{seed}.log",
    )  # fmt: skip


def lerobot_dataset(
    path: Path, log: Path, variant: int, episodes: int, image_size: int, behaviour: str = "random",
    encoder: Path | None = None, seed: int = 0, agent_agnostic: bool = False,
) -> Path:  # fmt: skip
    """build_play_dataset: random play (no labels) or a scripted expert; its own staging resumes a kill.
    ``agent_agnostic``: the camera without the robot (a retrieval library of that variant, never trained on)."""
    if (path / "meta" / "info.json").exists():
        print(f"reusing {path}")
        return path
    cmd = [
        sys.executable, "-m", "dataset_builders.build_play_dataset", "--out", str(path), "--variant", str(variant),
        "--episodes", str(episodes), "--workers", "2", "--seed", str(seed), "--image-size", str(image_size),
        "--behaviour", behaviour,
        # the builder's default writer (direct: 2.2x faster than LeRobot's recording writer, the same frames and
        # statistics in other PNG bytes). The committed full run (docs/results/benchmark_full) was built with
        # `--writer lerobot` and is complete, so nothing of it is rebuilt; a dataset of it rebuilt now would be
        # named in its report as generated again with other bytes (data_digests.json)
    ]  # fmt: skip
    if encoder is not None:
        cmd += ["--encoder", str(encoder)]
    if agent_agnostic:
        cmd += ["--agent-agnostic"]
    run(cmd, log)
    return path


def segment_windows(path: Path, play: Path, log: Path) -> Path:
    """``play`` cut into a library of segment windows (``dataset_builders.build_segment_windows``: each segment
    s >= 1 with its reach as an episode, keyed on s alone by the encoder that embedded ``play``); reused once
    complete (the builder writes a ``.partial`` folder and renames it)."""
    if (path / "meta" / "info.json").exists():
        print(f"reusing {path}")
        return path
    run([sys.executable, "-m", "dataset_builders.build_segment_windows", "--play", str(play), "--out", str(path)],
        log)  # fmt: skip
    return path


def reembedded_dataset(path: Path, source: Path, encoder: Path, log: Path) -> Path:
    """``source`` (an embedded LeRobotDataset) re-embedded by ``encoder`` into ``path`` (``embed_dataset
    --replace-embedding``: the same episodes, their stored frames, no simulation); reused once
    complete (the embedder writes a ``.partial`` folder and renames it)."""
    if (path / "meta" / "info.json").exists():
        print(f"reusing {path}")
        return path
    run([sys.executable, "-m", "dataset_builders.embed_dataset", "--repo-id", f"local/{path.name}", "--root",
         str(source), "--encoder", str(encoder), "--output-dir", str(path), "--replace-embedding"], log)  # fmt: skip
    return path


def rekeyed_checkpoint(path: Path, policy: Path, keys_dataset: Path, encoder: Path, log: Path) -> Path:
    """``lerobot_vip.rekey_library``: the key/value ``policy`` with the keys of ``keys_dataset``; reused once
    complete (its vip_rekey.json is written last), an unfinished copy set aside."""
    from lerobot_vip.rekey_library import REKEY_FILE

    if (path / REKEY_FILE).exists():
        print(f"reusing {path}")
        return path
    if path.exists():
        set_aside(path)
    run([sys.executable, "-m", "lerobot_vip.rekey_library", "--policy", str(policy), "--keys-dataset",
         str(keys_dataset), "--encoder", str(encoder), "--out", str(path)], log)  # fmt: skip
    return path


def lerobot_train(
    path: Path, log: Path, dataset: Path, seed: int, steps: int, batch_size: int, args: list[str]
) -> Path:
    """lerobot-train into ``path``; the saved policy folder. Resumes a run killed after a checkpoint."""
    checkpoint = path / "checkpoints" / "last" / "pretrained_model"
    done = path / "DONE"
    if done.exists():
        print(f"reusing {checkpoint}")
        return checkpoint
    if checkpoint.exists():  # killed after a checkpoint: LeRobot resumes it
        run(
            [bin_path("lerobot-train"), f"--config_path={checkpoint / 'train_config.json'}", "--resume=true"],
            log.with_name(log.stem + "_resume.log"),
        )
    else:
        if path.exists():  # killed before its first checkpoint: nothing to keep
            set_aside(path)
        run(
            [
                bin_path("lerobot-train"),
                "--dataset.repo_id=local/vip_tabletop",
                f"--dataset.root={dataset}",
                "--policy.device=cpu",
                "--policy.push_to_hub=false",
                f"--steps={steps}",
                f"--batch_size={batch_size}",
                "--num_workers=1",
                f"--save_freq={max(1, steps // 2)}",
                f"--log_freq={max(1, min(100, steps // 4))}",
                "--wandb.enable=false",
                f"--seed={seed}",
                f"--output_dir={path}",
                *args,
            ],  # fmt: skip
            log,
        )
    done.touch()
    return checkpoint


# What the baselines see: the camera and the robot's own state, like ViP. The play data also holds the
# simulator's object poses (observation.environment_state, privileged) and ViP's embedding; ACT and
# Diffusion would otherwise take both as inputs.
BASELINE_INPUT_FEATURES = (
    '--policy.input_features={{"observation.image": {{"type": "VISUAL", "shape": [3, {s}, {s}]}}, '
    '"observation.state": {{"type": "STATE", "shape": [4]}}}}'
)
