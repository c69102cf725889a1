"""The bridge issue, item 4, a learned form: the SupCon head f^p trained with an alignment loss on unlabelled
robot play clips beside SupCon on human clips (a named variant, "robot_play_alignment").

    python -m eval.bridge.play_alignment_head --seeds 0 1 --variants 1 2 3 4 --weight 1.0
    python -m eval.bridge.play_alignment_head --merge   # -> docs/results/translation_precision_play_alignment.json

Everything but the head is the paper setting of docs/results/translation_precision.json: the e5 encoders' frozen
backbone f^b (wild human clips only), their prompts and 1000-episode play libraries. The head f^p_theta is trained
again from scratch on the same human view features with

    L = SupCon(f^p(f^b(x^h)))  +  weight * MMD^2(f^p(f^b(x^h)), f^p(f^b(x^r)))

where x^r are clips of the variant's own unlabelled play library (no label, no pair: the data the policy trains on)
and MMD^2 is the biased RBF-kernel estimate on unit embeddings (bandwidths 0.5, 1, 2), computed between each human
batch and a random batch of play clips. The control (``vip``: the e5 head as trained) and the same head retrained
with weight 0 (``vip_retrained``: isolates the retraining) are measured in the same run; the aligned head is
``vip_play_aligned``. Each (seed, variant) is a file under ``outputs/exp/play_alignment/``, skipped when present.
"""

# ruff: noqa: E402  (torch threads are set before the heavy imports)

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)

from eval.bridge.camera_before_after import CACHE, LIBRARY_FILE, load_items
from eval.bridge.temporal_focus import encoder_dir, paper_setting_prompts, print_table
from eval.bridge.temporal_focus import merge as merge_runs
from eval.translation_precision import CosineSimilarity, evaluate, load_play_library
from lerobot_vip.encoders.augment import VideoAugmentation
from lerobot_vip.encoders.base import load_video_encoder
from lerobot_vip.encoders.human_clips import HumanClips, preprocess_items
from lerobot_vip.encoders.projection import ProjectionHead
from lerobot_vip.encoders.training import _two_views, extract_view_features
from lerobot_vip.similarity.supcon import supcon_loss

RUNS = Path("outputs/exp/play_alignment")
RESULTS = Path("docs/results/translation_precision_play_alignment.json")


def mmd2(x: torch.Tensor, y: torch.Tensor, bandwidths=(0.5, 1.0, 2.0)) -> torch.Tensor:
    """Biased MMD^2 between samples x (n, D) and y (m, D) with a sum of RBF kernels."""
    xy = torch.cat([x, y])
    d2 = torch.cdist(xy, xy).pow(2)
    k = sum(torch.exp(-d2 / (2 * b * b)) for b in bandwidths)
    n = len(x)
    return k[:n, :n].mean() + k[n:, n:].mean() - 2 * k[:n, n:].mean()


def train_head(head, human: torch.Tensor, labels: np.ndarray, robot: torch.Tensor, weight: float, seed: int,
               epochs: int = 60, batch_size: int = 128, lr: float = 1e-3, temperature: float = 0.1) -> dict:  # fmt: skip
    """SupCon on human view features (N, V, R) + weight * MMD^2 to robot view features (M, V, R)."""
    gen = torch.Generator().manual_seed(seed)
    y = torch.as_tensor(labels)
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=1e-4)
    n, v, _ = human.shape
    last = {}
    head.train()
    for _ in range(epochs):
        order = torch.randperm(n, generator=gen)
        for s in range(0, n, batch_size):
            idx = order[s : s + batch_size]
            if len(idx) < 2:
                continue
            a, b = _two_views(len(idx), v, gen)
            z = head(torch.stack([human[idx, a], human[idx, b]], dim=1))  # (B, 2, D)
            loss_supcon = supcon_loss(z, y[idx], temperature)
            loss = loss_supcon
            if weight > 0:
                ridx = torch.randint(0, len(robot), (len(idx),), generator=gen)
                rview = torch.randint(0, robot.shape[1], (len(idx),), generator=gen)
                loss_mmd = mmd2(z[:, 0], head(robot[ridx, rview]))
                loss = loss + weight * loss_mmd
                last["mmd2"] = float(loss_mmd)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            last["supcon"] = float(loss_supcon)
    head.eval()
    return last


def run(seed: int, variant: int, weight: float) -> Path:
    path = RUNS / f"e5_s{seed}_v{variant}.json"
    if path.is_file():
        print(f"{path} exists: skipped", flush=True)
        return path
    start = time.time()
    encoder = load_video_encoder(encoder_dir(seed) / "vip")
    augment = VideoAugmentation()
    human_clips = preprocess_items(load_items(f"{CACHE}/train_n100_s0.npz"), encoder, progress=False)
    human = extract_view_features(encoder.backbone, human_clips, 4, augment, seed=seed + 1, progress=False)
    library = load_play_library(LIBRARY_FILE["new"].format(v=variant), name=f"env{variant}", seed=0)
    items = [{"frames": f, "label": 0, "class_name": "play"} for f in library.videos]  # no task labels
    robot_clips = preprocess_items(items, encoder, "play clip", progress=False)
    robot = extract_view_features(encoder.backbone, HumanClips(robot_clips.clips, robot_clips.labels, {0: "play"}), 2,
                                  augment, seed=seed + 2, progress=False)  # fmt: skip
    encoders, losses = {}, {}
    for name, w in (("vip_retrained", 0.0), ("vip_play_aligned", weight)):
        enc = copy.deepcopy(encoder)
        torch.manual_seed(seed)
        first, last = enc.projection.net[0], enc.projection.net[2]
        enc.projection = ProjectionHead(
            first.in_features, last.out_features, first.out_features
        )  # fresh, as train_encoder
        losses[name] = train_head(enc.projection, human, human_clips.labels, robot, w, seed)
        encoders[name] = enc
    sims = [CosineSimilarity(encoder, "vip")] + [CosineSimilarity(e, n) for n, e in encoders.items()]
    wild, ws = paper_setting_prompts(variant)
    result = evaluate(sims, [library], [wild, ws], progress=False)
    RUNS.mkdir(parents=True, exist_ok=True)
    record = {"seed": seed, "variant": variant, "weight": weight, "losses": losses, "results": result,
              "seconds": time.time() - start}  # fmt: skip
    path.write_text(json.dumps(record, indent=1))
    print(f"[s{seed} v{variant}] done in {time.time() - start:.0f} s; losses {losses}", flush=True)
    return path


def merge(argv: list[str] | None) -> dict:
    description = (
        "A learned alignment with unlabelled robot play (issue 10, item 4, a named variant: robot_play_alignment): "
        "translation precision at k = 1% with the SupCon head retrained with an MMD loss to the variant's own play "
        "clips (vip_play_aligned), against the e5 head (vip) and the same head retrained without it (vip_retrained); "
        "e5 backbones, the prompts and libraries of docs/results/translation_precision.json; mean over seeds."
    )
    setting = {"vip": "paper", "vip_retrained": "paper", "vip_play_aligned": "robot_play_alignment"}
    return merge_runs(argv, RUNS, RESULTS, setting.get, description, "eval.bridge.play_alignment_head")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--variants", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--weight", type=float, default=1.0, help="weight of the MMD^2 term")
    parser.add_argument("--merge", action="store_true", help="only merge the runs into " + str(RESULTS))
    args = parser.parse_args(argv)
    if not args.merge:
        for variant in args.variants:
            for seed in args.seeds:
                run(seed, variant, args.weight)
    print_table(merge(argv))


if __name__ == "__main__":
    main()
