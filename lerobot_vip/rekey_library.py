"""Give a trained key/value ViP checkpoint the retrieval keys of another encoder, without retraining its policy.

    python -m lerobot_vip.rekey_library --policy RUN/checkpoints/last/pretrained_model \
        --keys-dataset PLAY_AGENT_AGNOSTIC --encoder ENCODERS_AGENT_AGNOSTIC/vip --out NEW_CHECKPOINT

In the key/value design (``episode_values.py``) retrieval and conditioning are separate: a human prompt is matched
against the keys f_theta(x^r_i), and the policy pi(a | s, g_psi(v^r)) only ever sees the values v^r (the
episodes' own robot trajectories). The keys never enter the policy, so another f_theta (a better encoder, or
the agent-agnostic variant's, which sees the episodes rendered without the robot) can replace them on the same
episodes, and the policy, its values and its weights stay exactly as trained.

``--keys-dataset`` must hold the checkpoint's library episodes: the same episode indices and the same robot
trajectories (the values recomputed from it must equal the checkpoint's), embedded by ``--encoder`` (its
``meta/vip_embedding.json`` fingerprint must be that encoder's). Typically it is ``build_play_dataset`` of the
same seeds with ``--agent-agnostic --encoder ...``. The new checkpoint is a copy of the old one with:

- the library keys (``library_embeddings``) read from the keys dataset, the values untouched;
- the saved FAISS index and the DVD features dropped (both were computed from the old keys / frames; the index
  is rebuilt when loaded, ``similarity=dvd`` needs a retraining with ``--policy.dvd_path``);
- ``--encoder`` bundled as its ``video_encoder/`` and set as ``encoder_path`` (prompts are encoded with it);
  its dimension may differ from the old keys' (``embedding_dim``, the feature's shape and the normaliser's
  statistics follow it), e.g. the benchmark's cosine row re-keys by the 256-d backbone features;
- ``vip_rekey.json``: where the policy, the keys and the encoder came from.

The paper's design conditions the policy on the keys themselves (keys = values = f_theta(x^r)): re-keying it
would hand the policy embeddings it never trained on, so it is refused; retrain with ``lerobot-train`` on a
dataset embedded by the new encoder instead.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import torch

from lerobot_vip.checkpoint_encoder import BUNDLED_ENCODER_DIR, bundle_encoder
from lerobot_vip.embedding_provenance import check_encoder, read_embedding_record

REKEY_FILE = "vip_rekey.json"
PREPROCESSOR_FILE = "policy_preprocessor.json"
RETRIEVAL_STEP = "vip_prompt_retrieval"
# state entries computed from the old keys or the old frames: not valid for the new keys
STALE_STATE = ("library_index", "library_index_spec", "library_dvd_features", "library_dvd_features_encoder")


def _retrieval_step(preprocessor: dict, checkpoint: Path) -> dict:
    steps = [s for s in preprocessor.get("steps", []) if s.get("registry_name") == RETRIEVAL_STEP]
    if len(steps) != 1:
        raise ValueError(
            f"'{checkpoint / PREPROCESSOR_FILE}' has no ViP retrieval step: is it a ViP checkpoint?"
        )
    return steps[0]


def _replace_embedding_stats(preprocessor: dict, out: Path, keys_dataset: Path) -> None:
    """The normaliser's statistics of ``observation.video_embedding`` -> the keys dataset's (meta/stats.json), so
    the checkpoint describes its own library. (The key/value policy never reads the embedding; this keeps the
    saved pipeline self-consistent.)"""
    from safetensors.torch import load_file, save_file

    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING

    stats = json.loads((keys_dataset / "meta" / "stats.json").read_text()).get(OBS_VIDEO_EMBEDDING)
    for step in preprocessor.get("steps", []):
        if step.get("registry_name") != "normalizer_processor" or "state_file" not in step or stats is None:
            continue
        state = load_file(out / step["state_file"])
        for name, value in stats.items():
            key = f"{OBS_VIDEO_EMBEDDING}.{name}"
            if key in state:  # (D,) each; D is the new keys' dimension, which may differ from the old
                state[key] = torch.tensor(value, dtype=state[key].dtype).reshape(-1).contiguous()
        save_file(state, out / step["state_file"])


def rekey_checkpoint(
    policy: str | Path, keys_dataset: str | Path, encoder: str | Path, out: str | Path
) -> Path:
    """Write ``out``: ``policy`` with its library keys from ``keys_dataset`` (embedded by ``encoder``)."""
    from safetensors.torch import load_file, save_file

    from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING
    from lerobot_vip.embedding_library import EmbeddingLibrary
    from lerobot_vip.encoders import load_video_encoder
    from lerobot_vip.episode_values import episode_values_from_dataset_root, standardise
    from lerobot_vip.processor_vip import _text_tensor

    policy, keys_dataset, out = Path(policy), Path(keys_dataset), Path(out)
    if out.exists():
        raise FileExistsError(f"'{out}' already exists; choose another --out (nothing is overwritten).")
    config = json.loads((policy / "config.json").read_text()) if (policy / "config.json").is_file() else {}
    if config.get("type") != "vip":
        raise ValueError(
            f"'{policy}' is not a saved ViP policy folder (config.json type {config.get('type')!r})."
        )
    if config.get("design") != "key_value":
        raise ValueError(
            f"'{policy}' uses the {config.get('design')!r} design, whose policy is conditioned on the keys "
            "themselves; re-keying would hand it embeddings it never trained on. Retrain it with lerobot-train on "
            "a dataset embedded by the new encoder (or train with --policy.design=key_value)."
        )
    preprocessor = json.loads((policy / PREPROCESSOR_FILE).read_text())
    step = _retrieval_step(preprocessor, policy)
    state_file = policy / step["state_file"]
    state = load_file(state_file)

    if not (keys_dataset / "meta" / "info.json").is_file():
        raise FileNotFoundError(
            f"--keys-dataset '{keys_dataset}' is not a LeRobotDataset root (no meta/info.json): build it with "
            "python -m dataset_builders.build_play_dataset --agent-agnostic --encoder ENC (the training data's seeds)."
        )
    record = read_embedding_record(keys_dataset)
    if record is None:
        raise ValueError(
            f"'{keys_dataset}' has no meta/vip_embedding.json: embed it with dataset_builders.build_play_dataset "
            "--encoder or dataset_builders.embed_dataset, so the keys' encoder is known."
        )
    # the key/value policy never reads its keys, so they may have another dimension than the old ones
    new_encoder = load_video_encoder(str(encoder))
    check_encoder(
        record["encoder"]["fingerprint"], new_encoder, str(encoder), f"the keys dataset '{keys_dataset}'"
    )
    keys = EmbeddingLibrary.from_dataset_root(keys_dataset, OBS_VIDEO_EMBEDDING)
    if not torch.equal(keys.episode_index, state["library_episode_index"]):
        raise ValueError(
            f"'{keys_dataset}' holds episodes {keys.episode_index.tolist()[:5]}... ({len(keys)}) but the "
            f"checkpoint's library {state['library_episode_index'].tolist()[:5]}... "
            f"({len(state['library_episode_index'])}): build the keys dataset from the same seeds and episodes."
        )
    _, raw_values = episode_values_from_dataset_root(
        keys_dataset,
        config.get("value_representation", "trajectory"),
        int(config["value_points"]),
        config["value_key"],
        tuple(config.get("occupancy_grid", ())),
    )
    values, _, _ = standardise(raw_values)
    if not torch.allclose(values, state["library_values"], atol=1e-4):
        raise ValueError(
            f"'{keys_dataset}' has the checkpoint's episode indices but other robot trajectories "
            f"('{config['value_key']}'): they are not the same episodes (same --seed, --episodes, --variant and "
            "--behaviour as the training data?)."
        )

    shutil.copytree(policy, out)
    new_state = {k: v for k, v in state.items() if k not in STALE_STATE}
    new_state["library_embeddings"] = keys.embeddings.to(state["library_embeddings"].dtype).contiguous()
    new_state["library_encoder_fingerprint"] = _text_tensor(new_encoder.fingerprint())
    save_file(new_state, out / step["state_file"])
    _replace_embedding_stats(preprocessor, out, keys_dataset)
    step_config = step.setdefault("config", {})
    dim = int(new_encoder.embedding_dim)
    step_config.update(encoder_path=str(encoder), dvd_path=None)
    if step_config.get("embedding_dim"):
        step_config["embedding_dim"] = dim
    if step_config.get("similarity") == "dvd":
        step_config["similarity"] = "cosine"
    (out / PREPROCESSOR_FILE).write_text(json.dumps(preprocessor, indent=4))
    config.update(encoder_path=str(encoder), dvd_path=None, embedding_dim=dim)
    if OBS_VIDEO_EMBEDDING in config.get("input_features", {}):
        config["input_features"][OBS_VIDEO_EMBEDDING]["shape"] = [dim]
    if config.get("similarity") == "dvd":
        config["similarity"] = "cosine"
    (out / "config.json").write_text(json.dumps(config, indent=4))
    shutil.rmtree(out / BUNDLED_ENCODER_DIR, ignore_errors=True)
    bundle_encoder(str(encoder), out, new_encoder)
    (out / REKEY_FILE).write_text(
        json.dumps(
            {
                "policy": str(policy),
                "keys_dataset": str(keys_dataset),
                "keys_encoder": record["encoder"],
                "episodes": len(keys),
                "note": "The policy's weights and values are the source checkpoint's; only the retrieval keys "
                "and the prompt encoder changed (lerobot_vip.rekey_library).",
            },
            indent=2,
        )
    )
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--policy", required=True, help="a key/value ViP checkpoint (.../pretrained_model)")
    parser.add_argument(
        "--keys-dataset", required=True, help="LeRobotDataset root of the same episodes, embedded"
    )
    parser.add_argument("--encoder", required=True, help="the encoder that embedded --keys-dataset")
    parser.add_argument("--out", required=True, help="the new checkpoint folder (must not exist)")
    args = parser.parse_args(argv)
    out = rekey_checkpoint(args.policy, args.keys_dataset, args.encoder, args.out)
    print(f"re-keyed {args.policy} with the keys of {args.keys_dataset} -> {out}")


if __name__ == "__main__":
    main()
