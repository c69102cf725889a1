"""Publishing ViP's artifacts to the Hugging Face Hub, with cards that say how each was made.

    python -m lerobot_vip.publish dataset outputs/demo/s0/v1/play --repo-id me/vip_tabletop_play_v1
    python -m lerobot_vip.publish encoder outputs/demo/s0/encoders/vip --repo-id me/vip_encoder
    python -m lerobot_vip.publish policy outputs/demo/s0/v1/train_vip/checkpoints/last/pretrained_model \
        --repo-id me/vip_policy

- A dataset goes through ``LeRobotDataset.push_to_hub`` (data, ``meta/`` with the encoder record
  ``vip_embedding.json`` and the evaluation-only outcomes, the version tag) with a card describing the env,
  variant, behaviour, seeds, base rates and the encoder that embedded it.
- An encoder goes up as its ``save_pretrained`` folder (config.json + model.safetensors).
- A policy goes up the way ``lerobot-train --policy.push_to_hub=true`` pushes it (weights, config, train
  config, README from LeRobot's model card template plus ViP's section, and the pre/post-processors, whose
  state holds the embedding library); the checkpoint's bundled encoder (``video_encoder/``) goes with it,
  so ``lerobot-eval --policy.path=<repo id> --policy.prompt_video=clip.mp4`` runs on a fresh machine.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from lerobot_vip.embedding_provenance import read_embedding_record

TAGS = ["vip", "video-conditioned-policy", "lerobot-vip"]
PAPER = (
    "Chane-Sane, Schmid, Laptev: Learning Video-Conditioned Policies for Unseen Manipulation Tasks, ICRA 2023"
)


def dataset_description(root: str | Path) -> str:
    """Markdown for the dataset card: how the data was made (from the files the builders write beside it)."""
    root = Path(root)
    lines = []
    outcomes_file = root / "meta" / "vip_episode_outcomes.json"
    if outcomes_file.is_file():
        outcomes = json.loads(outcomes_file.read_text())
        rates = ", ".join(f"{t} {100 * r:.1f}%" for t, r in outcomes.get("base_rates", {}).items())
        lines += [
            "Robot trajectories in the lerobot-vip TableTop environment (MuJoCo, gym-aloha's ViperX arm), made by "
            "`dataset_builders.build_play_dataset`.",
            "",
            f"- variant: {outcomes.get('variant')}; behaviour: {outcomes.get('behaviour')} "
            f"(random keypoint play carries no task label); episode seeds {outcomes.get('seeds')}",
            f"- share of episodes that happen to achieve each task (simulator success tests): {rates}",
            "- `meta/vip_episode_outcomes.json` holds these per-episode outcomes for evaluation only "
            "(translation precision, oracle controls); ViP training never reads it.",
        ]
    record = read_embedding_record(root)
    if record is not None:
        enc = record["encoder"]
        lines += [
            f"- `observation.video_embedding` (D = {record['embedding_dim']}, one per episode, constant over its "
            f"frames) = f_theta(episode video from `{record.get('camera_key')}`), encoder `{enc['source']}` "
            f"({enc['encoder_type']}, fingerprint `{enc['fingerprint']}`; `meta/vip_embedding.json`). Train ViP "
            "with that encoder: another is refused.",
        ]
    return "\n".join(lines)


def push_dataset(root: str | Path, repo_id: str, private: bool | None = None) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root)
    dataset.push_to_hub(
        tags=TAGS, private=private, dataset_description=dataset_description(root), paper=PAPER
    )


def push_encoder(path: str | Path, repo_id: str, private: bool = False) -> str:
    from lerobot_vip.encoders import load_video_encoder

    return load_video_encoder(path).push_to_hub(repo_id, private=private)


def vip_card_section(config: Any, library_size: int | None, library_encoder: str | None) -> str:
    """ViP's part of a policy's model card: what retrieval uses and how to prompt it."""
    return "\n".join(
        [
            "",
            "## ViP: video-conditioned policy",
            "",
            f"{PAPER}. Trained on unlabelled robot play; prompted at test time by a video of a person doing the task: "
            "the prompt is embedded by the bundled encoder (`video_encoder/`), the k nearest robot episodes of the "
            "embedding library (saved in the preprocessor state) are averaged, and the policy acts on the result.",
            "",
            f"- library: {library_size} episodes, k = {config.knn_k}, similarity {config.similarity}, "
            f"design {config.design}; encoder fingerprint `{library_encoder}`",
            "",
            "```bash",
            f"lerobot-eval --policy.path={config.repo_id or '<this repo>'} --policy.prompt_video=person_doing_it.mp4 \\",
            "    --env.type=<your env> --eval.n_episodes=10",
            "```",
        ]
    )


def push_policy(checkpoint: str | Path, repo_id: str, private: bool | None = None) -> None:
    """Push a saved ViP checkpoint as ``lerobot-train --policy.push_to_hub=true`` would at the end of training."""
    from lerobot.configs import PreTrainedConfig
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    checkpoint = Path(checkpoint)
    config = PreTrainedConfig.from_pretrained(checkpoint)
    config.pretrained_path = checkpoint
    config.repo_id, config.private = repo_id, private
    policy = get_policy_class(config.type).from_pretrained(checkpoint, config=config)
    cfg = TrainPipelineConfig.from_pretrained(checkpoint)
    cfg.policy = config
    policy.push_model_to_hub(cfg)
    pre, post = make_pre_post_processors(config, pretrained_path=str(checkpoint))
    pre.push_to_hub(repo_id)
    post.push_to_hub(repo_id)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("what", choices=["dataset", "encoder", "policy"])
    parser.add_argument(
        "path", type=Path, help="dataset root, encoder folder, or checkpoint pretrained_model folder"
    )
    parser.add_argument("--repo-id", required=True)
    parser.add_argument("--private", action="store_true")
    args = parser.parse_args(argv)
    if not args.path.exists():
        parser.error(f"'{args.path}' does not exist")
    push = {"dataset": push_dataset, "encoder": push_encoder, "policy": push_policy}[args.what]
    push(args.path, args.repo_id, private=args.private)
    print(f"pushed {args.what} {args.path} -> https://huggingface.co/{args.repo_id}")


if __name__ == "__main__":
    main()
