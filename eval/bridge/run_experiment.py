"""Train encoders on cached human clips and measure translation precision (docs/bridge_experiments.md).

    python -m eval.bridge.run_experiment --name e6_wsmix --train outputs/human_cache/train_n100_s0_plus_ws40.npz \
        --prompts wild=outputs/human_cache/prompts_wild_n10_s500000.npz workspace=outputs/human_cache/prompts_workspace_n10_s700000.npz \
        --libraries 1:1000:0 --inputs diff,change --epochs 14

Extra flags go to lerobot_vip.encoders.train_encoder. Writes outputs/exp/NAME/{metrics,translation_precision,diagnostics}.json.
"""

# ruff: noqa: E402, E741, B905  (a research script: torch threads are set before the heavy imports)

import argparse
import json

import numpy as np
import torch

torch.set_num_threads(1)
from eval.translation_precision import (
    PromptVideos,
    build_play_library,
    evaluate,
    format_table,
    load_similarities,
)
from lerobot_vip.encoders.human_clips import preprocess_items
from lerobot_vip.encoders.train_encoder import train_all
from lerobot_vip.encoders.vip_encoder import ViPEncoderConfig, ViPVideoEncoder


def items(path):
    d = np.load(path)
    return [
        {"frames": f, "label": int(l), "class_name": str(n), "task": str(t)}
        for f, l, n, t in zip(d["frames"], d["labels"], d["names"], d["tasks"])
    ]


p = argparse.ArgumentParser()
p.add_argument("--name", required=True)
p.add_argument("--train", default="outputs/human_cache/train_n100_s0.npz")
p.add_argument("--val", default="outputs/human_cache/validation_n12_s300000.npz")
p.add_argument("--prompts", nargs="+", default=["wild=outputs/human_cache/prompts_wild_n10_s500000.npz"])
p.add_argument("--libraries", nargs="+", default=["1:1000:0"])
p.add_argument("--skip-train", action="store_true")
p.add_argument("--sims", nargs="+", default=["vip", "backbone_cosine", "class_probs", "dvd"])
args, rest = p.parse_known_args()
out = f"outputs/exp/{args.name}"
cfg_argv = ["--dataset", args.train, "--output-dir", out, "--no-progress"] + rest
from lerobot_vip.encoders.train_encoder import parse_args

cfg = parse_args(cfg_argv)
if not args.skip_train:
    probe = ViPVideoEncoder(ViPEncoderConfig(num_frames=cfg.num_frames, image_size=cfg.image_size))
    train = preprocess_items(items(args.train), probe, progress=False)
    val = preprocess_items(items(args.val), probe, progress=False)
    m = train_all(cfg, train, val)
    print(
        json.dumps(
            {k: m[k] for k in ("validation_top1", "backbone_train_accuracy", "retrieval", "timings")},
            indent=1,
        )
    )
sims = load_similarities(out, args.sims)
prompt_sets = []
for spec in args.prompts:
    tier, path = spec.split("=")
    its = items(path)
    prompt_sets.append(PromptVideos([i["frames"] for i in its], [i["task"] for i in its], tier))
libs = [build_play_library(int(v), int(n), int(s)) for v, n, s in (x.split(":") for x in args.libraries)]
res = evaluate(sims, libs, prompt_sets, progress=False)
print(format_table(res))
json.dump(res, open(f"{out}/translation_precision.json", "w"), indent=1)
# diagnostics: prompt classification accuracy, and the class mix the classifier assigns to robot episodes
from lerobot_vip.encoders import load_video_encoder

cp = load_video_encoder(f"{out}/class_probs")
names = cp.backbone.config.class_names
diag = {}
for ps in prompt_sets:
    pred = cp.encode_batch(ps.videos).argmax(1)
    from lerobot_vip.human_video_dataset import ROBOT_TASK_CLASSES

    truth = [names.index(ROBOT_TASK_CLASSES[t]) for t in ps.tasks]
    diag[f"prompt_top1_{ps.tier}"] = float(np.mean(pred == np.array(truth)))
for lib in libs:
    pred = cp.encode_batch(lib.videos).argmax(1)
    counts = np.bincount(pred, minlength=len(names)) / len(pred)
    diag[f"robot_class_mix_{lib.name}"] = {
        names[i][:30]: round(float(c), 3) for i, c in enumerate(counts) if c > 0
    }
    for task in ("close_drawer", "push_cup_forward", "turn_faucet_right"):
        cls = names.index(ROBOT_TASK_CLASSES[task])
        pos = lib.successes[task]
        diag[f"robot_{lib.name}_{task}_pred_as_its_class"] = {
            "positives": float(np.mean(pred[pos] == cls)),
            "negatives": float(np.mean(pred[~pos] == cls)),
        }
print(json.dumps(diag, indent=1))
json.dump(diag, open(f"{out}/diagnostics.json", "w"), indent=1)
