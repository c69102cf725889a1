"""`make demo`: the whole ViP pipeline on this CPU, with the real CLIs, from nothing to success rates.

Stages (each writes under ``--out``, default ``outputs/demo``; a stage whose output exists is reused,
never overwritten, so a killed demo resumes where it stopped):

1. human videos  the generated Something-Something stand-in (``--prompts human``)  -> human/
2. encoder       f_theta trained on the human train split only (``--prompts human``), or the
                 training-free ``pixel_stats`` encoder (``--prompts robot``)        -> encoders/ | encoder/
3. play data     TableTop random play, embedded with f_theta                        -> play/
4. prompts       held-out human prompt videos per tier (in the wild, in the workspace), or
                 scripted-expert robot videos                                       -> prompts/*.json
5. train         ``lerobot-train --policy.type=vip`` on the play data               -> train/
6. evaluate      ``lerobot-eval --env.type=vip_tabletop`` per tier, task and prompt, prompted
                 through ``--policy.prompt_set``                                    -> eval/
   controls      ViP (Oracle, k), ViP (Random), library mean (``eval.policy_ceiling``)  -> eval/controls.json
7. report        success per task beside the controls and the random-play base rate, and the translation
                 precision of each prompt (share of the k retrieved play episodes that do the task, k read
                 from the checkpoint)                                              -> report.json, .md

Seeds: play episodes use seeds [0, N); robot prompt videos [2_000_000, ...); evaluation episodes
[1_000_000, ...); human clips the builder's own (splits never share a style). Training seed 0.

``--prompts human`` (default) is the paper's zero-shot setting: the encoder never sees robot data, the
policy never sees a task label, prompts are held-out human videos. ``--prompts robot`` prompts with
videos of the scripted robot expert (no embodiment gap): a plumbing check and a reference, not the
paper's claim. Every number comes with its episode count; one training seed, so no spread over seeds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

PAPER_TASKS = ("close_drawer", "push_cup_forward", "turn_faucet_right")
PROMPT_SEED = 2_000_000
EVAL_SEED = 1_000_000


def log(msg: str) -> None:
    print(f"\n=== {msg}", flush=True)


def run(cmd: list[str], log_file: Path) -> None:
    """Run a CLI, teeing its output to ``log_file``; fail with the log's tail."""
    print("$ " + " ".join(cmd), flush=True)
    env = {
        **os.environ,
        "HF_HUB_OFFLINE": "1",
        "WANDB_MODE": "disabled",
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
    }
    with open(log_file, "wb") as f:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
        # Stream as it comes (progress bars included) to the terminal and the log.
        for chunk in iter(lambda: proc.stdout.read1(4096), b""):
            sys.stdout.buffer.write(chunk)
            sys.stdout.flush()
            f.write(chunk)
        proc.wait()
    if proc.returncode != 0:
        tail = log_file.read_text()[-3000:]
        raise RuntimeError(f"command failed ({proc.returncode}); last lines of {log_file}:\n{tail}")


def bin_path(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def stage_encoder(out: Path) -> Path:
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    path = out / "encoder"
    if path.exists():
        print(f"reusing {path}")
        return path
    encoder = PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=128, num_frames=16, image_size=32, grid_size=8)
    )
    encoder.save_pretrained(path)
    print(f"training-free pixel_stats encoder (D=128) -> {path}")
    return path


def stage_human_videos(out: Path, clips_per_class: int, prompts_per_task: int, variant: int) -> Path:
    """The human dataset; its in-workspace prompts are filmed in the evaluated ``variant`` (scene and camera)."""
    path = out / "human"
    if (path / "dataset_info.json").exists() or (path / "human_videos.json").exists():
        print(f"reusing {path}")
        return path
    run(
        [
            sys.executable,
            "-m",
            "dataset_builders.build_human_videos",
            "--out",
            str(path),
            "--clips-per-class",
            str(clips_per_class),
            "--prompts-per-task",
            str(prompts_per_task),
            "--workspace-variant",
            str(variant),
            "--workers",
            "2",
        ]
        + (["--resume"] if path.exists() else []),
        out / "logs" / "human.log",
    )
    return path


def stage_trained_encoder(out: Path, human: Path, epochs: int) -> Path:
    path = out / "encoders"
    encoder = path / "vip"
    if (path / "metrics.json").exists():
        print(f"reusing {encoder}")
        return encoder
    if path.exists():
        path.rename(path.with_name(f"encoders.failed-{int(time.time())}"))
    run(
        [
            sys.executable,
            "-m",
            "lerobot_vip.encoders.train_encoder",
            "--dataset",
            str(human),
            "--output-dir",
            str(path),
            "--epochs",
            str(epochs),
            "--threads",
            "2",
            "--no-progress",
        ],
        out / "logs" / "encoder.log",
    )
    metrics = json.loads((path / "metrics.json").read_text())
    print(f"encoder: human validation top-1 {metrics.get('validation_top1', float('nan')):.2f}")
    return encoder


def stage_human_prompts(out: Path, human: Path, tier: str, per_task: int) -> Path:
    """Prompt set of held-out human clips (split prompts_<tier>) for the paper's three tasks."""
    from lerobot_vip.envs.tabletop.tasks import TASKS
    from lerobot_vip.human_video_dataset import load_human_videos

    folder = out / "prompts"
    index = folder / f"prompts_{tier}.json"
    if index.exists():
        print(f"reusing {index}")
        return index
    folder.mkdir(parents=True, exist_ok=True)
    split = load_human_videos(human, split=f"prompts_{tier}")
    entries: dict[str, dict] = {
        task: {"videos": [], "aliases": [TASKS[task].description]} for task in PAPER_TASKS
    }
    for item in split:
        task = item.get("robot_task")
        if task in entries and len(entries[task]["videos"]) < per_task:
            name = f"{tier}_{task}_{len(entries[task]['videos'])}.npy"
            np.save(folder / name, item["frames"])
            entries[task]["videos"].append(name)
    missing = [t for t, e in entries.items() if len(e["videos"]) < per_task]
    if missing:
        raise RuntimeError(f"the human dataset has fewer than {per_task} {tier} prompts for {missing}")
    index.write_text(json.dumps(entries, indent=2))
    print(f"{per_task} held-out human prompts per task ({tier}) -> {index}")
    return index


def stage_play(out: Path, encoder: Path, episodes: int, variant: int) -> Path:
    path = out / "play"
    if path.exists():
        print(f"reusing {path}")
        return path
    run(
        [
            sys.executable,
            "-m",
            "dataset_builders.build_play_dataset",
            "--out",
            str(path),
            "--variant",
            str(variant),
            "--episodes",
            str(episodes),
            "--workers",
            "2",
            "--encoder",
            str(encoder),
            "--seed",
            "0",
        ],
        out / "logs" / "play.log",
    )
    return path


def stage_robot_prompts(out: Path, variant: int, per_task: int) -> Path:
    """Prompt videos of the scripted expert (robot prompts), with the env's task descriptions as aliases."""
    from lerobot_vip.envs.tabletop.behaviours import rollout, scripted_expert
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

    folder = out / "prompts"
    index = folder / "prompts.json"
    if index.exists():
        print(f"reusing {index}")
        return index
    folder.mkdir(parents=True, exist_ok=True)
    entries = {}
    for t, task in enumerate(PAPER_TASKS):
        env = TableTopEnv(task=task, variant=variant)
        files = []
        for i in range(per_task):
            ep = rollout(env, scripted_expert(task), seed=PROMPT_SEED + 100 * t + i)
            name = f"{task}_{i}.npy"
            np.save(folder / name, np.concatenate([ep["frames"], ep["final_frame"][None]]))
            files.append(name)
        entries[task] = {"videos": files, "aliases": [env.task_description]}
        env.close()
    index.write_text(json.dumps(entries, indent=2))
    print(f"{per_task} robot-expert prompt videos per task -> {index}")
    return index


def stage_train(out: Path, play: Path, encoder: Path, steps: int, batch_size: int) -> Path:
    path = out / "train"
    checkpoint = path / "checkpoints" / "last" / "pretrained_model"
    done_marker = path / "DONE"
    if done_marker.exists():
        print(f"reusing {checkpoint}")
        return checkpoint
    if checkpoint.exists():  # an interrupted run with a saved checkpoint: LeRobot resumes it
        run(
            [bin_path("lerobot-train"), f"--config_path={checkpoint / 'train_config.json'}", "--resume=true"],
            out / "logs" / "train_resume.log",
        )
        done_marker.touch()
        return checkpoint
    if path.exists():  # a run killed before its first checkpoint: nothing to keep, set aside (not deleted)
        path.rename(path.with_name(f"train.failed-{int(time.time())}"))
    run(
        [
            bin_path("lerobot-train"),
            "--policy.type=vip",
            "--dataset.repo_id=local/vip_tabletop_play",
            f"--dataset.root={play}",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            f"--policy.encoder_path={encoder}",
            f"--steps={steps}",
            f"--batch_size={batch_size}",
            "--num_workers=1",
            f"--save_freq={max(1, steps // 3)}",
            "--log_freq=100",
            "--wandb.enable=false",
            "--seed=0",
            f"--output_dir={path}",
        ],
        out / "logs" / "train.log",
    )
    done_marker.touch()
    return checkpoint


def stage_eval(
    out: Path, checkpoint: Path, prompts: Path, tier: str, variant: int, episodes: int, per_task: int
) -> dict:
    results = {}
    for t, task in enumerate(PAPER_TASKS):
        for i in range(per_task):
            path = out / "eval" / f"{tier}_{task}_prompt{i}"
            info_file = path / "eval_info.json"
            if not info_file.exists():
                run(
                    [
                        bin_path("lerobot-eval"),
                        f"--policy.path={checkpoint}",
                        f"--policy.prompt_set={prompts}",
                        f"--policy.prompt_index={i}",
                        "--policy.device=cpu",
                        "--env.type=vip_tabletop",
                        f"--env.task={task}",
                        f"--env.variant={variant}",
                        f"--eval.n_episodes={episodes}",
                        "--eval.batch_size=1",
                        f"--seed={EVAL_SEED + 1000 * t}",
                        f"--output_dir={path}",
                    ],
                    out / "logs" / f"eval_{tier}_{task}_{i}.log",
                )
            info = json.loads(info_file.read_text())
            results[(task, i)] = float(
                info["overall"]["pc_success"] if "overall" in info else info["aggregated"]["pc_success"]
            )
            print(f"[{tier}] {task} prompt {i}: success {results[(task, i)]:.0f}% over {episodes} episodes")
    return results


CONTROLS = ("oracle_k", "random", "library_mean")


def stage_controls(out: Path, checkpoint: Path, play: Path, variant: int, episodes: int) -> dict:
    """ViP (Oracle, k), ViP (Random) and the library mean per task (``eval.policy_ceiling``): the same policy
    handed the mean of k play episodes that do the task, of k random ones, or of the whole library, on the
    prompted rows' evaluation seeds. Read beside a human-prompted success rate, they say how much of the gap
    is retrieval (Oracle high) and how much the policy (Oracle low), and what a prompt-blind policy scores."""
    from eval.policy_ceiling import ConditionError, evaluate_checkpoint

    path = out / "eval" / "controls.json"
    if path.exists():
        print(f"reusing {path}")
        return json.loads(path.read_text())
    controls = {}
    for t, task in enumerate(PAPER_TASKS):
        for condition in CONTROLS:
            try:
                (cell,) = evaluate_checkpoint(
                    checkpoint,
                    play,
                    variant,
                    (task,),
                    [condition],
                    episodes,
                    draws=episodes,  # one conditioning draw per episode: success varies a lot between draws
                    seed=EVAL_SEED + 1000 * t,
                )["cells"]
            except ConditionError as err:  # e.g. no play episode does the task: reported, not fatal
                print(f"  {task} {condition}: not measured ({err})")
                cell = {"task": task, "condition": condition, "success": None, "reason": str(err)}
            controls[f"{task}/{condition}"] = cell
    path.write_text(json.dumps(controls, indent=1))
    return controls


def translation_precision(play: Path, encoder: Path, prompts: Path, per_task: int, k: str = "1%") -> dict:
    """Share of the k retrieved play episodes that achieve the prompt's task (by the simulator), per prompt.

    Ranks the policy's own library with the encoder's cosine similarity and scores the ranking with
    ``eval.translation_precision.translation_precision`` against the evaluation-only outcome labels.
    """
    from dataset_builders.build_play_dataset import load_episode_outcomes
    from eval.policy_ceiling import library_outcomes
    from eval.translation_precision import library_separability
    from eval.translation_precision import translation_precision as precision_at_k
    from lerobot_vip.embedding_library import EmbeddingLibrary, KnnK
    from lerobot_vip.encoders import load_video_encoder
    from lerobot_vip.prompts import PromptSet
    from lerobot_vip.video_io import read_video

    library = EmbeddingLibrary.from_dataset_root(play, "observation.video_embedding")
    outcomes = load_episode_outcomes(play)
    successes = library_outcomes(play, library.episode_index)
    enc = load_video_encoder(encoder)
    prompt_set = PromptSet.from_json(prompts)
    tasks = [task for task in PAPER_TASKS for _ in range(per_task)]
    videos = [read_video(prompt_set.video_for(task, i)) for task in PAPER_TASKS for i in range(per_task)]
    scores = library.scores(torch.from_numpy(enc.encode_batch(videos))).numpy()  # (P, N)
    kk = KnnK.parse(k).resolve(len(library))
    result = precision_at_k(scores, tasks, successes, kk)
    precision = {
        (task, i): float(result[task]["precision_per_prompt"][i])
        for task in PAPER_TASKS
        for i in range(per_task)
    }
    return {
        "k": kk,
        "library_size": len(library),
        "precision": precision,
        "base_rates": outcomes["base_rates"],
        # the robot side's own separability, which bounds both retrieval and the policy (issue 9)
        "separability": library_separability(
            library.embeddings.numpy(), successes, k=min(10, len(library) - 1), tasks=PAPER_TASKS
        ),
    }


def report_rows(success: dict, tp: dict, per_task: int, controls: dict) -> list[dict]:
    rows = []
    for task in PAPER_TASKS:
        rates = [success[(task, i)] for i in range(per_task)]
        precs = [tp["precision"][(task, i)] for i in range(per_task)]
        rows.append(
            {
                "task": task,
                **{
                    f"{c}_success_pct": None
                    if controls[f"{task}/{c}"]["success"] is None
                    else 100 * controls[f"{task}/{c}"]["success"]
                    for c in CONTROLS
                },
                "success_pct_mean": float(np.mean(rates)),
                "success_pct_per_prompt": rates,
                "translation_precision_mean": float(np.mean(precs)),
                "translation_precision_per_prompt": precs,
                "base_rate": tp["base_rates"][task],
            }
        )
    return rows


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    parser.add_argument("--prompts", choices=["human", "robot"], default="human")
    parser.add_argument("--variant", type=int, default=1)
    parser.add_argument("--human-clips-per-class", type=int, default=60)
    parser.add_argument("--encoder-epochs", type=int, default=10)
    parser.add_argument("--play-episodes", type=int, default=400)
    parser.add_argument("--prompts-per-task", type=int, default=2)
    parser.add_argument("--train-steps", type=int, default=2000)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--eval-episodes", type=int, default=10)
    args = parser.parse_args()
    start = time.perf_counter()
    out = args.out
    (out / "logs").mkdir(parents=True, exist_ok=True)
    n = args.prompts_per_task

    if args.prompts == "human":
        log(f"1/7 human videos ({args.human_clips_per_class} train clips per class)")
        human = stage_human_videos(out, args.human_clips_per_class, max(3, n), args.variant)
        log("2/7 encoder f_theta, trained on human videos only")
        encoder = stage_trained_encoder(out, human, args.encoder_epochs)
    else:
        log("1-2/7 encoder: training-free pixel_stats (robot prompts)")
        encoder = stage_encoder(out)
    log(f"3/7 play data: {args.play_episodes} random-play episodes, variant {args.variant}")
    play = stage_play(out, encoder, args.play_episodes, args.variant)
    log("4/7 prompts")
    if args.prompts == "human":
        prompt_sets = {tier: stage_human_prompts(out, human, tier, n) for tier in ("wild", "workspace")}
    else:
        prompt_sets = {"robot": stage_robot_prompts(out, args.variant, n)}
    log(f"5/7 lerobot-train --policy.type=vip ({args.train_steps} steps, batch {args.batch_size})")
    checkpoint = stage_train(out, play, encoder, args.train_steps, args.batch_size)
    log(f"6/7 lerobot-eval ({args.eval_episodes} episodes per task and prompt), then the controls")
    knn_k = json.loads((checkpoint / "config.json").read_text())["knn_k"]  # the k retrieval uses
    tiers = {}
    evals = {
        tier: stage_eval(out, checkpoint, p, tier, args.variant, args.eval_episodes, n)
        for tier, p in prompt_sets.items()
    }
    controls = stage_controls(out, checkpoint, play, args.variant, args.eval_episodes)
    for tier, prompts in prompt_sets.items():
        tp = translation_precision(play, encoder, prompts, n, k=knn_k)
        tiers[tier] = {
            "rows": report_rows(evals[tier], tp, n, controls),
            "k": tp["k"],
            "library_size": tp["library_size"],
            "separability": tp["separability"],
        }
    log("7/7 report")
    setting = (
        "zero-shot: encoder trained on generated human videos only, held-out human prompts"
        if args.prompts == "human"
        else "robot prompts (scripted-expert videos) + training-free pixel_stats encoder: plumbing, not zero-shot"
    )
    report = {
        "setting": setting,
        "variant": args.variant,
        "play_episodes": args.play_episodes,
        "train_steps": args.train_steps,
        "eval_episodes_per_prompt": args.eval_episodes,
        "prompts_per_task": n,
        "seeds": {
            "play": [0, args.play_episodes - 1],
            "robot_prompts": PROMPT_SEED,
            "eval": EVAL_SEED,
            "train": 0,
        },
        "tiers": tiers,
        "minutes": (time.perf_counter() - start) / 60,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2))
    lines = [f"# ViP demo report ({setting})", ""]
    for tier, result in tiers.items():
        lines += [
            f"## prompts: {tier}",
            "",
            f"variant {args.variant}; library {result['library_size']} play episodes, k = {result['k']}; "
            f"{args.eval_episodes} eval episodes per prompt and per control, {n} prompts per task; one "
            "training seed (0). Controls, the same policy on the same evaluation seeds: ViP (Oracle, k) is "
            "handed the mean of k play episodes that do the task, ViP (Random) that of k random ones, 'library "
            "mean' that of all (a fresh draw of k episodes for every evaluation episode).",
            "",
            "| task | success % (per prompt) | ViP (Oracle, k) % | ViP (Random) % | library mean % "
            "| random-play base rate | translation precision (per prompt) |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in result["rows"]:
            lines.append(
                f"| {r['task']} | {r['success_pct_mean']:.0f} ({', '.join(f'{x:.0f}' for x in r['success_pct_per_prompt'])}) "
                + "".join(f"| {_pct(r[f'{c}_success_pct'])} " for c in CONTROLS)
                + f"| {100 * r['base_rate']:.1f}% | {r['translation_precision_mean']:.2f} "
                f"({', '.join(f'{x:.2f}' for x in r['translation_precision_per_prompt'])}) |"
            )
        sep = result["separability"]
        lines += [
            "",
            f"Robot-side separability of the library: mean pairwise cosine {sep['mean_pairwise_cosine']:.2f}; "
            f"self-kNN precision (k = {sep['k']}) "
            + ", ".join(
                f"{t} {sep[t]['precision']:.2f} (base {sep[t]['base_rate']:.2f})" for t in PAPER_TASKS
            )
            + ".",
            "",
        ]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"demo finished in {report['minutes']:.1f} min; report: {out / 'report.md'}")


if __name__ == "__main__":
    main()
