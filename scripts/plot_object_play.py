"""Plot docs/results/object_play_prompted.json: ViP (ours) end to end against k, uniform vs object-centric play.

    python -m scripts.plot_object_play [--json docs/results/object_play_prompted.json] [--out docs/images]

One PNG per prompt tier (``object_play_k_<tier>.png``, drawn with the benchmark's Pillow plots): success averaged
over the three tasks and both training seeds at each k measured (``runs``: ``<play>_seed<s>`` at the checkpoint's
k = 30, ``<play>_seed<s>_k<k>`` otherwise), beside ViP (Random) at that k on the same evaluation seeds
(``controls_eval_seeds``); each play's own success on those seeds is printed.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

PLAYS = {"object": "object-centric play", "uniform": "uniform play"}
BEHAVIOUR = {"object": "object", "uniform": "random"}  # build_play_dataset --behaviour of each play


def success_by_k(runs: dict, play: str, tier: str) -> dict[int, float]:
    """k -> mean success % over tasks and seeds of the ``play`` runs."""
    by_k: dict[int, list[float]] = {}
    for name, run in runs.items():
        m = re.fullmatch(rf"{play}_seed\d+(?:_k(\d+))?", name)
        if m:
            k = int(m.group(1)) if m.group(1) else run["cells"][0]["k"]
            by_k.setdefault(k, []).append(np.mean([v["success"] for v in run["summary"][tier].values()]))
    return {k: 100 * float(np.mean(v)) for k, v in sorted(by_k.items())}


def random_by_k(controls: dict, play: str) -> dict[int, float]:
    """k -> ViP (Random) success % over tasks and seeds."""
    by_k: dict[int, list[float]] = {}
    for name, run in controls.items():
        m = re.fullmatch(rf"controls_{play}_seed\d+_\w+_k(\d+)", name)
        if m:
            by_k.setdefault(int(m.group(1)), []).extend(
                c["success"] for c in run["cells"] if c["condition"] == "random"
            )
    return {k: 100 * float(np.mean(v)) for k, v in sorted(by_k.items())}


def main(argv=None) -> None:
    import json

    from eval.benchmark.plots import line_plot

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", type=Path, default=Path("docs/results/object_play_prompted.json"))
    parser.add_argument(
        "--out", type=Path, default=Path("docs/images"), help="folder for object_play_k_<tier>.png"
    )
    args = parser.parse_args(argv)
    doc = json.loads(args.json.read_text())
    controls = {
        name: run
        for key, block in doc.items()
        if key.startswith("controls_")
        for name, run in block["runs"].items()
    }
    args.out.mkdir(parents=True, exist_ok=True)
    for tier in ("wild", "workspace"):
        series = {}
        for play, label in PLAYS.items():
            series[f"ViP (ours), {label}"] = list(success_by_k(doc["runs"], play, tier).items())
        for play, label in PLAYS.items():
            series[f"ViP (Random), {label}"] = list(random_by_k(controls, play).items())
        first, *rest = series
        path = line_plot(
            series[first], args.out / f"object_play_k_{tier}.png", "k (retrieved episodes of 1000)",
            "success %, 3 tasks x 2 seeds", f"ViP end to end vs k, human prompts {tier} (variant 1, 27 episodes a cell)",
            more={name: series[name] for name in rest}, label=first,
        )  # fmt: skip
        bases = ", ".join(f"{label} {100 * np.mean(list(doc['base_rates_eval_seeds'][BEHAVIOUR[p]].values())):.1f}%"
                          for p, label in PLAYS.items())  # fmt: skip
        print(f"wrote {path} (the plays themselves on these seeds: {bases})")


if __name__ == "__main__":
    main()
