"""REPORT.md (and its plots) from a benchmark's results.json alone: ``python -m eval.benchmark.report DIR``.

Tables in the paper's layout (Table II: methods x variants with the average; then per task, with the
controls beside every number), the paper's numbers beside ours, the k ablation (the paper's Fig. 4), time
per episode, and where the pipeline loses (translation precision against success and the oracle).
Numbers are success % averaged over tasks, prompts and episodes; "(sd)" is the spread over training
seeds, shown where there are at least two.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from eval.benchmark.cells import BENCHMARK_VERSION, BenchmarkMismatchError

# The paper's Table II (TableTop, no paired data): success % per env and the average.
PAPER_TABLE_II = {
    "random_play": ([25.6, 25.1, 22.2, 18.2], 22.8),
    "human_video_as_input": ([22.7, 32.9, 11.2, 14.3], 20.3),
    "vip_cosine": ([36.9, 66.4, 39.3, 36.4], 44.8),
    "vip_dvd": ([50.8, 67.3, 72.6, 53.4], 61.0),
    "vip": ([79.9, 77.9, 70.6, 56.9], 71.3),
    "vip_paper_design": ([79.9, 77.9, 70.6, 56.9], 71.3),  # the paper's ViP is this design
}
# The paper's Table I (TableTop using robot demonstrations): ViP (DVD similarity) and DVD's own planner.
PAPER_TABLE_I = {
    "vip_dvd_seen_demos": ([97.1, 72.0, 82.1, 42.0], 73.3, [65.2, 62.3, 53.8, 39.6], 55.2),
    "vip_dvd_unseen_demos": ([68.2, 55.2, 60.3, 43.6], 56.8, [55.1, 51.1, 38.4, 35.0], 44.9),
}
TABLE_I_LABELS = {
    "vip_dvd_seen_demos": "seen robot demos",
    "vip_dvd_unseen_demos": "unseen robot demos",
}
LABELS = {
    "random_play": "Random (random play on the evaluation seeds)",
    "vip_random": "ViP (Random)",
    "vip_oracle": "ViP (Oracle, k)",
    "human_video_as_input": "Human video as input",
    "vip_cosine": "ViP (Cosine distance in repr. space)",
    "vip_dvd": "ViP (DVD similarity)",
    "vip": "ViP (Ours)",
    "vip_paper_design": "ViP (Ours), the paper's design (policy on e^r)",
    "vip_paper_design_random": "ViP (Random), the paper's design",
    "vip_paper_design_oracle": "ViP (Oracle, k), the paper's design",
    "vip_agent_agnostic": "ViP (Ours), agent-agnostic video (named variant: no manipulator in either domain)",
    "vip_workspace_clips": "ViP (Ours), workspace clips (named variant: f_theta also saw humans in the robot's "
    "workspace)",
    "vip_agent_agnostic_workspace_clips": "ViP (Ours), agent-agnostic video + workspace clips (two named variants)",
    "act_play": "LeRobot ACT, play data (no task: lower reference)",
    "diffusion_play": "LeRobot Diffusion, play data (no task: lower reference)",
    "act_expert": "LeRobot ACT, per-task labelled expert demos (upper reference, not zero-shot)",
    "diffusion_expert": "LeRobot Diffusion, per-task labelled expert demos (upper reference, not zero-shot)",
    "object_play": "Object-centric play (named play variant) on the evaluation seeds",
    "vip_object_play": "ViP (Ours), object-centric play (named play variant)",
    "vip_segment_windows": "ViP (Ours), a library of segment windows",
    "vip_segment_windows_random": "ViP (Random), a library of segment windows",
    "vip_segment_windows_oracle": "ViP (Oracle, k), a library of segment windows",
    "vip_segment_windows_median": "ViP (Ours), segment windows, the median of the retrieved plans",
    "vip_segment_windows_median_random": "ViP (Random), segment windows, the median of the retrieved plans",
    "vip_segment_windows_median_oracle": "ViP (Oracle, k), segment windows, the median of the retrieved plans",
}
PROMPTED = (
    "human_video_as_input", "vip_cosine", "vip_dvd", "vip_paper_design", "vip", "vip_agent_agnostic",
    "vip_workspace_clips", "vip_agent_agnostic_workspace_clips",
)  # fmt: skip
PAPER_DESIGN_CONTROLS = ("vip_paper_design_random", "vip_paper_design_oracle")
REFERENCES = ("act_play", "diffusion_play", "act_expert", "diffusion_expert")  # LeRobot's policies, no prompt


def load_results(path: Path) -> dict:
    if not Path(path).is_file():
        raise FileNotFoundError(
            f"'{path}' not found: pass a folder made by `python -m eval.benchmark --out DIR` (it writes results.json "
            "when a run finishes; rerun that command to finish a killed run)."
        )
    results = json.loads(Path(path).read_text())
    if results.get("benchmark_version") != BENCHMARK_VERSION:
        raise BenchmarkMismatchError(
            f"'{path}' was made by benchmark version {results.get('benchmark_version')}, this code reports version "
            f"{BENCHMARK_VERSION}: rerun the benchmark into a new --out (its cells are not comparable)."
        )
    return results


def _mean_sd(cells: list[dict]) -> tuple[float | None, float | None, int, int]:
    """(mean %, sd % over seeds or None, seeds, episodes) of the cells that have a success."""
    cells = [c for c in cells if c.get("success") is not None]
    if not cells:
        return None, None, 0, 0
    by_seed = defaultdict(list)
    for c in cells:
        by_seed[c.get("seed")].append(c["success"])
    means = [100 * float(np.mean(v)) for v in by_seed.values()]
    sd = float(np.std(means, ddof=1)) if len(means) >= 2 else None
    return float(np.mean(means)), sd, len(by_seed), sum(c["episodes"] for c in cells)


def _fmt(mean: float | None, sd: float | None) -> str:
    if mean is None:
        return "—"
    return f"{mean:.1f}" + (f" ({sd:.1f})" if sd is not None else "")


def select(cells: list[dict], **where) -> list[dict]:
    return [c for c in cells if all(c.get(k) == v for k, v in where.items())]


def build_report(results: dict, out: Path) -> str:
    from eval.benchmark.plots import line_plot, scatter_plot

    cells, size = results["cells"], results["size_config"]
    variants, tasks, held_out = size["variants"], size["tasks"], size["held_out_tasks"]
    rows_run = {c["row"] for c in cells}
    if any(r.startswith("vip_object_play_k") for r in rows_run):
        rows_run.add("vip_object_play")  # measured at each k of OBJECT_PLAY_K
    lines = [
        f"# ViP benchmark report (size {results['size']})",
        "",
        f"Made by `{results['provenance']['command']}` on {results['provenance']['machine']} "
        f"({', '.join(f'{k} {v}' for k, v in results['provenance']['versions'].items())}); "
        f"{_minutes(results)}."
        + (
            ""
            if results.get("partial")
            else f" Regenerate this file from results.json alone: `python -m eval.benchmark.report {out}`."
        ),
        *_retrained(results),
        "",
        f"Protocol: variants {variants}; tasks {', '.join(tasks)}; {size['prompts_per_task']} held-out human prompts "
        f"per task and tier; {size['episodes']} episodes per (row, variant, task, prompt, seed), "
        f"{size.get('control_episodes') or size['episodes']} per unprompted (row, variant, task, seed); training seeds "
        f"{size['seeds']}; play library {size['play_episodes']} random-play episodes per variant; ViP "
        f"{size['train_steps']} steps, batch {size['batch_size']}, recipe "
        f"{' '.join(size.get('vip_args') or []) or 'the defaults (key/value design: the policy on the trajectories of the retrieved episodes, their mean, the clock)'}. Every row of a (variant, task) runs on the same "
        "evaluation seeds. Zero-shot: the encoders saw human videos only and ViP never saw a task label.",
    ]
    lines += [f"Note: {n}." for n in size.get("notes", [])]

    # --- Table II ---------------------------------------------------------------------------------
    for tier in size["tiers"]:
        lines += ["", f"## Table II layout: human prompts {'in the wild' if tier == 'wild' else 'in the workspace'}",
                  "", "Success % over the paper's three tasks (sd over training seeds); the paper's numbers in "
                  "the last columns.", "",
                  "| method | " + " | ".join(f"env {v}" for v in variants) + " | avg | paper avg | paper per env |",
                  "|---|" + "---|" * (len(variants) + 3)]  # fmt: skip
        for row in (
            "random_play",
            "vip_random",
            "vip_oracle",
            *PAPER_DESIGN_CONTROLS,
            *PROMPTED,
            *REFERENCES,
        ):
            if row not in rows_run:
                continue
            where = {"tier": tier} if row in PROMPTED else {}
            per_env = [_mean_sd([c for c in select(cells, row=row, variant=v, **where) if c["task"] in tasks])
                       for v in variants]  # fmt: skip
            avg = _mean_sd([c for c in select(cells, row=row, **where) if c["task"] in tasks])
            paper = PAPER_TABLE_II.get(row)
            lines.append(
                f"| {LABELS[row]} | "
                + " | ".join(_fmt(m, s) for m, s, _, _ in per_env)
                + f" | {_fmt(avg[0], avg[1])} | {paper[1] if paper else '—'} | "
                + (" / ".join(str(x) for x in paper[0]) if paper else "—")
                + " |"
            )

        order = [(r, _mean_sd([c for c in select(cells, row=r, tier=tier) if c["task"] in tasks])[0])
                 for r in ("vip", "vip_dvd", "vip_cosine", "human_video_as_input") if r in rows_run]  # fmt: skip
        order = [(r, m) for r, m in order if m is not None]
        if len(order) >= 2:
            holds = all(a[1] > b[1] for a, b in zip(order, order[1:], strict=False))
            lines += ["", "The paper's ordering (ours > DVD similarity > cosine > human video as input): "
                      + ", ".join(f"{LABELS[r]} {m:.1f}" for r, m in order)
                      + (" — holds." if holds else " — does not hold here.")]  # fmt: skip
        ours = _mean_sd([c for c in select(cells, row="vip", tier=tier) if c["task"] in tasks])[0]
        oracle = _mean_sd([c for c in select(cells, row="vip_oracle") if c["task"] in tasks])[0]
        if ours is not None and ours < PAPER_TABLE_II["vip"][1]:
            lines += ["", f"ViP (ours) falls short of the paper ({ours:.1f}% against 71.3%). "
                      + (f"Handed k episodes that really do the task, the same policy succeeds {oracle:.1f}% of the "
                         "time (ViP (Oracle, k)), so the" if oracle is not None else "The")
                      + " loss splits between the policy (Oracle below 100%) and retrieval (translation "
                      "precision in the per-task table, against the base rate)."]  # fmt: skip

    # --- Table I (not zero-shot) ------------------------------------------------------------------
    table_i = [r for r in PAPER_TABLE_I if r in rows_run]
    if table_i:
        lines += ["", "## Table I layout: ViP (DVD similarity) with labelled robot demos (NOT zero-shot)", "",
                  "The DVD similarity trained on the human videos plus labelled scripted-expert robot demos "
                  "collected in env 1 and the rearranged env 4 (those this size evaluates), of the target tasks "
                  "(seen) or of open_drawer, push_cup_left and turn_faucet_left only (unseen); wild prompts, the "
                  "paper's three tasks, success % (sd over training seeds). The paper's ViP and DVD-planner "
                  "numbers in the last columns; our zero-shot ViP (DVD similarity) row beside for reference.", "",
                  "| setting | method | " + " | ".join(f"env {v}" for v in variants)
                  + " | avg | paper ViP avg (per env) | paper DVD avg (per env) |",
                  "|---|---|" + "---|" * (len(variants) + 3)]  # fmt: skip
        for row in (*table_i, "vip_dvd"):
            if row not in rows_run:
                continue
            per_env = [_mean_sd([c for c in select(cells, row=row, variant=v, tier="wild") if c["task"] in tasks])
                       for v in variants]  # fmt: skip
            avg = _mean_sd([c for c in select(cells, row=row, tier="wild") if c["task"] in tasks])
            paper = PAPER_TABLE_I.get(row)
            papers = (f"{paper[1]} ({' / '.join(map(str, paper[0]))}) | {paper[3]} ({' / '.join(map(str, paper[2]))})"
                      if paper else "— | —")  # fmt: skip
            setting = TABLE_I_LABELS.get(row, "human videos only (zero-shot)")
            lines.append(f"| {setting} | ViP (DVD similarity) | " + " | ".join(_fmt(m, s) for m, s, _, _ in per_env)
                         + f" | {_fmt(avg[0], avg[1])} | {papers} |")  # fmt: skip
        for row in table_i:
            prec = [
                c["translation_precision"] for c in select(cells, row=row, tier="wild") if c["task"] in tasks
            ]
            if prec:
                lines.append(f"\n{TABLE_I_LABELS[row]}: mean translation precision {np.mean(prec):.2f} over "
                             f"{len(prec)} prompt cells.")  # fmt: skip

    # --- per task, with the controls beside ------------------------------------------------------
    def per_task_tables(task_list: list[str], title: str) -> None:
        controls = [
            r for r in ("random_play", "vip_random", "vip_oracle", *PAPER_DESIGN_CONTROLS) if r in rows_run
        ]
        prompted = [(r, t) for r in PROMPTED if r in rows_run for t in size["tiers"]]
        refs = [r for r in ("act_play", "diffusion_play", "act_expert", "diffusion_expert") if r in rows_run]
        short = {"random_play": "random play", "vip_random": "ViP (Random)", "vip_oracle": "ViP (Oracle, k)",
                 "human_video_as_input": "human video as input", "vip_cosine": "cosine", "vip_dvd": "DVD",
                 "vip": "ours", "vip_paper_design": "ours, paper design", "vip_agent_agnostic": "ours, agent-agnostic",
                 "vip_workspace_clips": "ours, workspace clips",
                 "vip_agent_agnostic_workspace_clips": "ours, agent-agnostic + workspace clips",
                 "vip_paper_design_random": "Random, paper design", "vip_paper_design_oracle": "Oracle, paper design",
                 "act_play": "ACT play", "diffusion_play": "Diffusion play",
                 "act_expert": "ACT expert", "diffusion_expert": "Diffusion expert"}  # fmt: skip
        precision_rows = [r for r in ("vip", "vip_agent_agnostic", "vip_agent_agnostic_workspace_clips")
                          if r in rows_run] or ["vip"]  # fmt: skip
        header = ([short[c] for c in controls] + [f"{short[r]}, {t}" for r, t in prompted]
                  + [f"precision {short[r]} (" + " / ".join(size["tiers"]) + "), base rate"
                     for r in precision_rows])  # fmt: skip
        lines.extend(["", f"## {title}", "",
                      "ViP rows and their controls; precision = translation precision of ours (share of the k "
                      "retrieved play episodes that do the task) beside the library's base rate.", "",
                      "| variant | task | " + " | ".join(header) + " |", "|---|---|" + "---|" * len(header)])  # fmt: skip
        for v in variants:
            for task in task_list:
                vals = [_fmt(*_mean_sd(select(cells, row=c, variant=v, task=task))[:2]) for c in controls]
                vals += [
                    _fmt(*_mean_sd(select(cells, row=r, variant=v, task=task, tier=t))[:2])
                    for r, t in prompted
                ]
                for r in precision_rows:
                    ours = [select(cells, row=r, variant=v, task=task, tier=t) for t in size["tiers"]]
                    base = next((c["library_base_rate"] for o in ours for c in o), None)
                    vals.append(" / ".join(
                        f"{np.mean([c['translation_precision'] for c in o]):.2f}" if o else "—" for o in ours
                    ) + (f", {base:.2f}" if base is not None else ""))  # fmt: skip
                lines.append(f"| {v} | {task} | " + " | ".join(vals) + " |")
        if refs:
            lines.extend(["", "LeRobot's policies on the same variant and seeds: trained on the same unlabelled play "
                          "data (they cannot know the task), and per task on labelled scripted-expert demos (not "
                          "zero-shot: the single-task upper reference).", "",
                          "| variant | task | " + " | ".join(short[r] for r in refs) + " |",
                          "|---|---|" + "---|" * len(refs)])  # fmt: skip
            for v in variants:
                for task in task_list:
                    vals = [_fmt(*_mean_sd(select(cells, row=r, variant=v, task=task))[:2]) for r in refs]
                    lines.append(f"| {v} | {task} | " + " | ".join(vals) + " |")

    per_task_tables(tasks, "Per task, with the controls (success %)")
    if held_out:
        per_task_tables(held_out, "Held-out tasks (no paper counterpart; push_cup_left and turn_faucet_left share "
                                  "one human class)")  # fmt: skip
    seps = [c for c in cells if c["row"] == "separability"]
    if seps:
        lines += ["", "## Robot-side separability of each library", "",
                  "Mean pairwise cosine of the play embeddings and, per task, the self-kNN precision (a positive "
                  "episode's nearest library neighbours that are positive too) against the base rate.", "",
                  "| library | variant | seed | mean pairwise cosine | " + " | ".join(tasks) + " |",
                  "|---|---|---|---|" + "---|" * len(tasks)]  # fmt: skip
        for c in seps:
            sep = c["separability"]
            lines.append(f"| {c['library_of']} | {c['variant']} | {c['seed']} | {sep['mean_pairwise_cosine']:.2f} | "
                         + " | ".join(f"{sep[t]['precision']:.2f} ({sep[t]['base_rate']:.2f})" for t in tasks) + " |")  # fmt: skip

    lines += _object_play_section(cells, size)
    lines += _segment_windows_section(cells, size)

    # --- the k ablation (Fig. 4) -------------------------------------------------------------------
    k_rows = {c["row"] for c in cells if c["row"].startswith("vip_k")}
    if k_rows and select(cells, row="vip", tier="wild"):
        k_rows.add("vip")  # ViP (ours) at the checkpoint's own k
    k_rows = sorted(k_rows, key=lambda r: min(c["k"] for c in select(cells, row=r)))
    if k_rows:
        lines += ["", "## The k ablation (the paper's Fig. 4; wild prompts, the paper's tasks)", "",
                  "Beside each k its controls at the same k (row k_ablation_controls): ViP (Random), k random library "
                  "episodes, and ViP (Oracle, k), k episodes that do the task; a larger k changes what even a random "
                  "or a perfect retrieval hands the policy.", "",
                  "| k | k in episodes | success % | translation precision | ViP (Random) at k | ViP (Oracle, k) at k |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        points, controls, short = [], {"ViP (Random)": [], "ViP (Oracle, k)": []}, False
        for row in k_rows:
            ks = [c for c in select(cells, row=row, tier="wild") if c["task"] in tasks]
            mean, sd, _, _ = _mean_sd(ks)
            prec = float(np.mean([c["translation_precision"] for c in ks]))
            name = f"{ks[0]['knn_k']} (ViP (Ours))" if row == "vip" else row.removeprefix("vip_k")
            suffix = "" if row == "vip" else "_k" + row.removeprefix("vip_k")
            shown = []
            for control, label in (("vip_random", "ViP (Random)"), ("vip_oracle", "ViP (Oracle, k)")):
                measured = [c for c in select(cells, row=control + suffix) if c["task"] in tasks]
                c_mean, c_sd, _, _ = _mean_sd(measured)
                missing = len({c["task"] for c in measured if c.get("success") is not None}) < len(
                    {c["task"] for c in measured}
                )  # a task with fewer positives in the library than k has no oracle
                short |= missing and c_mean is not None
                shown.append(_fmt(c_mean, c_sd) + (" *" if missing and c_mean is not None else ""))
                controls[label].append((ks[0]["k"], c_mean))
            lines.append(
                f"| {name} | {ks[0]['k']} | {_fmt(mean, sd)} | {prec:.2f} | {shown[0]} | {shown[1]} |"
            )
            points.append((ks[0]["k"], mean))
        if short:
            lines += [
                "",
                "\\* over the tasks the library has at least k positive episodes of (the others have no oracle).",
            ]
        more = {label: pts for label, pts in controls.items() if any(y is not None for _, y in pts)}
        png = line_plot(points, out / "k_ablation.png", "k (library episodes averaged)", "success %",
                        "ViP success vs k (wild prompts)", more=more, label="ViP (ours)")  # fmt: skip
        lines += ["", f"![k ablation]({png.name})"]

    # --- where the pipeline loses ------------------------------------------------------------------
    ours = [c for c in select(cells, row="vip") if c["task"] in tasks]
    if ours:
        references = [(1.0, 100 * c["success"]) for c in select(cells, row="vip_oracle")
                      if c["task"] in tasks and c.get("success") is not None]  # fmt: skip
        references += [(c["library_base_rate"], 100 * c["success"]) for c in select(cells, row="vip_random")
                       if c["task"] in tasks and c.get("success") is not None]  # fmt: skip
        png = scatter_plot(
            [(c["translation_precision"], 100 * c["success"]) for c in ours], out / "success_vs_precision.png",
            "translation precision (share of the k retrieved episodes that do the task)", "success %",
            "ViP (ours): success per prompt vs its translation precision",
            references=references,
        )  # fmt: skip
        lines += ["", "## Where the pipeline loses", "",
                  "Success multiplies the translation precision of retrieval and what the policy does with what it "
                  "is handed. Red circles: one prompt each (ours); blue squares: the controls on the same "
                  "policy, ViP (Oracle, k) at precision 1 and ViP (Random) at the library's base rate.", "",
                  f"![success vs translation precision]({png.name})"]  # fmt: skip

    # --- what it looks like ----------------------------------------------------------------------------
    gifs = sorted((out / "media").glob("*.gif"))
    if gifs:
        lines += ["", "## Prompts and rollouts", "", "The first held-out prompt of each task beside ViP's rollout "
                  "on that task's first evaluation episode:", ""]  # fmt: skip
        lines += [f"![{g.stem}](media/{g.name})" for g in gifs]

    # --- time per episode ----------------------------------------------------------------------------
    lines += ["", "## Time on this CPU", "", "| row | prompt encoding + retrieval (s, median) | rollout per episode (s, median) |",
              "|---|---|---|"]  # fmt: skip
    for row in (*PROMPTED, "act_play", "diffusion_play", "act_expert", "diffusion_expert"):
        rc = select(cells, row=row)
        if rc and "episode_seconds" in rc[0]:
            prompt = np.median([c["prompt_seconds"] for c in rc]) if "prompt_seconds" in rc[0] else None
            lines.append(f"| {LABELS[row]} | {'—' if prompt is None else f'{prompt:.2f}'} | "
                         f"{np.median([c['episode_seconds'] for c in rc]):.2f} |")  # fmt: skip
    lines += _time_per_stage(results)
    missing = [r for r in LABELS if r not in rows_run and r not in PAPER_DESIGN_CONTROLS]
    if missing:
        not_run = "Rows not measured yet" if results.get("partial") else "Rows not run at this size"
        lines += ["", f"{not_run}: " + ", ".join(LABELS[r] for r in missing) + "."]
    if not table_i and not results.get("partial"):
        lines += ["", "The paper's Table I (ViP with a DVD similarity trained on labelled robot demos) is not run at "
                  "this size: add --rows vip_dvd_seen_demos vip_dvd_unseen_demos."]  # fmt: skip
    return "\n".join(lines) + "\n"


def _tier_table_head(tier: str, variants: list[int]) -> list[str]:
    """The title and header of a per-tier method table: a column per env and the average."""
    return [f"Human prompts {'in the wild' if tier == 'wild' else 'in the workspace'}:", "",
            "| method | " + " | ".join(f"env {v}" for v in variants) + " | avg |",
            "|---|" + "---|" * (len(variants) + 1)]  # fmt: skip


def _method_lines(cells: list[dict], variants: list[int], tasks: list[str], table: list[tuple]) -> list[str]:
    """One table line per measured (label, row, where) of ``table``: the mean success over ``tasks`` per env and on
    average (sd over seeds); a row with a cell that has no success (fewer positives than k) is starred and footnoted."""
    lines, starred = [], False
    for label, row, where in table:
        if not select(cells, row=row):
            continue
        measured = [c for c in select(cells, row=row, **where) if c["task"] in tasks]
        per_env = [_mean_sd([c for c in measured if c["variant"] == v]) for v in variants]
        avg = _mean_sd(measured)
        short = any(c.get("success") is None for c in measured)  # too few positives for k
        starred |= short
        lines.append(f"| {label}{' *' if short else ''} | " + " | ".join(_fmt(m, sd) for m, sd, _, _ in per_env)
                     + f" | {_fmt(avg[0], avg[1])} |")  # fmt: skip
    if starred:
        lines += ["", "\\* over the tasks the library has at least k positive episodes of (the others have no "
                  "oracle)."]  # fmt: skip
    return lines


def _object_play_section(cells: list[dict], size: dict) -> list[str]:
    """The named play variant (object-centric play) beside the paper's play: per tier, ViP on each library at
    each k with its controls at that k and each play's own rate on the evaluation seeds; then per task."""
    from eval.benchmark.sizes import OBJECT_PLAY_K

    variants, tasks = size["variants"], size["tasks"]
    ks = [k for k in OBJECT_PLAY_K if select(cells, row=f"vip_object_play_k{k}")]
    if not ks:
        return []

    vip_k = next((c["knn_k"] for c in select(cells, row="vip")), None)
    lines = ["", "## Object-centric play (a named play variant, not the paper's play)", "",
             "The same play seeds rolled out with object-centric play (each keypoint of DVD's play drawn near one of "
             "the objects; still no task, no label), embedded by the same f_theta, ViP trained on it with the same "
             "recipe, prompted by the same held-out human videos; its ViP (Random) and ViP (Oracle, k) at the same k "
             "beside it, and each play's own success on the evaluation seeds. The paper's three tasks, success % (sd "
             "over training seeds). The ks are the vip row's own and two points of the paper's play's k ablation (below), "
             "so the two plays meet at equal k; session 25's side runs on env 1, seed 0's own prompts had pointed to "
             "6-15% (docs/policy_ceiling.md).", ""]  # fmt: skip
    for tier in size["tiers"]:
        lines += _tier_table_head(tier, variants)
        table = [("Random play on the evaluation seeds (the paper's play)", "random_play", {}),
                 ("Object-centric play on the evaluation seeds", "object_play", {})]  # fmt: skip
        if vip_k is not None:
            table.append((f"ViP (Ours), the paper's play, k = {vip_k}", "vip", {"tier": tier}))
        for k in ks:
            table += [(f"ViP (Ours), object-centric play, k = {k}", f"vip_object_play_k{k}", {"tier": tier}),
                      (f"ViP (Random), object-centric play, k = {k}", f"vip_object_play_random_k{k}", {}),
                      (f"ViP (Oracle, k), object-centric play, k = {k}", f"vip_object_play_oracle_k{k}", {})]  # fmt: skip
        lines += _method_lines(cells, variants, tasks, table)
        lines.append("")
    header = ["object play"] + [
        f"{what}, k = {k}" for k in ks for what in (*(f"ours {t}" for t in size["tiers"]), "Random", "Oracle")
    ] + [f"precision wild, k = {k} (base rate)" for k in ks]  # fmt: skip
    lines += [
        "Per task:",
        "",
        "| variant | task | " + " | ".join(header) + " |",
        "|---|---|" + "---|" * len(header),
    ]
    for v in variants:
        for task in tasks:
            vals = [_fmt(*_mean_sd(select(cells, row="object_play", variant=v, task=task))[:2])]
            for k in ks:
                vals += [_fmt(*_mean_sd(select(cells, row=f"vip_object_play_k{k}", variant=v, task=task, tier=t))[:2])
                         for t in size["tiers"]]  # fmt: skip
                vals += [_fmt(*_mean_sd(select(cells, row=f"vip_object_play_{c}_k{k}", variant=v, task=task))[:2])
                         for c in ("random", "oracle")]  # fmt: skip
            for k in ks:
                wild = select(cells, row=f"vip_object_play_k{k}", variant=v, task=task, tier="wild")
                vals.append(f"{np.mean([c['translation_precision'] for c in wild]):.2f} "
                            f"({wild[0]['library_base_rate']:.2f})" if wild else "—")  # fmt: skip
            lines.append(f"| {v} | {task} | " + " | ".join(vals) + " |")
    return lines


def _segment_windows_section(cells: list[dict], size: dict) -> list[str]:
    """ViP on a library of segment windows beside ViP on the play episodes, each with its controls: per tier,
    then per task with the translation precision of wild prompts against each library's base rate."""
    variants, tasks = size["variants"], size["tasks"]
    if not select(cells, row="vip_segment_windows") and not select(cells, row="vip_segment_windows_median"):
        return []

    w = "vip_segment_windows"  # (library, ours, its ViP (Random), its ViP (Oracle, k))
    libraries = [
        ("play episodes", "vip", "vip_random", "vip_oracle"),
        ("segment windows", w, f"{w}_random", f"{w}_oracle"),
    ]
    if select(cells, row=f"{w}_median"):  # the same checkpoint, --policy.value_aggregate=median
        libraries.append(
            ("segment windows, median", f"{w}_median", f"{w}_median_random", f"{w}_median_oracle")
        )
    lines = ["", "## A library of segment windows (dataset_builders/build_segment_windows.py)", "",
             "The same play episodes cut into windows: each play segment s >= 1 with the segment before it (its reach) "
             "as an episode, keyed on segment s alone, its value the segment's own plan (`--policy.value_key="
             "observation.segment_state`), held still after the window's 40 steps (`--policy.hold_after_plan=true`); ViP "
             "trained on it with the vip row's recipe and prompted by the same held-out "
             "human videos, its ViP (Random) and ViP (Oracle, k) (windows whose segment did the task) beside it; "
             "\"median\": the same checkpoint handed the per-number median of the k retrieved plans' hand x, y, z "
             "instead of their mean (`--policy.value_aggregate=median`, inference only). The "
             "paper's three tasks, success % (sd over training seeds).", ""]  # fmt: skip
    for tier in size["tiers"]:
        lines += _tier_table_head(tier, variants)
        table = [("Random play on the evaluation seeds", "random_play", {})]
        for library, ours, random, oracle in libraries:
            table += [(f"ViP (Ours), {library}", ours, {"tier": tier}), (f"ViP (Random), {library}", random, {}),
                      (f"ViP (Oracle, k), {library}", oracle, {})]  # fmt: skip
        lines += _method_lines(cells, variants, tasks, table)
        lines.append("")
    header = [f"{what}, {library}" for library, *_ in libraries
              for what in (*(f"ours {t}" for t in size["tiers"]), "Random", "Oracle")]  # fmt: skip
    header += [f"precision wild, {library} (base rate)" for library, *_ in libraries]
    lines += [
        "Per task:",
        "",
        "| variant | task | " + " | ".join(header) + " |",
        "|---|---|" + "---|" * len(header),
    ]
    for v in variants:
        for task in tasks:
            vals = []
            for _, ours, *controls in libraries:
                vals += [_fmt(*_mean_sd(select(cells, row=ours, variant=v, task=task, tier=t))[:2])
                         for t in size["tiers"]]  # fmt: skip
                vals += [_fmt(*_mean_sd(select(cells, row=c, variant=v, task=task))[:2]) for c in controls]
            for _, ours, *_ in libraries:
                wild = select(cells, row=ours, variant=v, task=task, tier="wild")
                vals.append(f"{np.mean([c['translation_precision'] for c in wild]):.2f} "
                            f"({wild[0]['library_base_rate']:.2f})" if wild else "—")  # fmt: skip
            lines.append(f"| {v} | {task} | " + " | ".join(vals) + " |")
    return lines


def _time_per_stage(results: dict) -> list[str]:
    """Where the run's time went: each kind of stage (its last completed run each) and the rollouts."""
    stages = results.get("stage_seconds") or []
    if not stages:
        return []
    by_kind: dict[str, list[float]] = defaultdict(list)
    for s in stages:
        by_kind[s["kind"]].append(s["seconds"])
    rollout = sum(
        c["episode_seconds"] * c["episodes"] for c in results["cells"] if c.get("episode_seconds") is not None
    )
    lines = ["", "Where the time went (each stage's last completed run; a resumed stage counts that run only):", "",
             "| stage | runs | minutes | minutes per run |", "|---|---|---|---|"]  # fmt: skip
    for kind, seconds in sorted(by_kind.items(), key=lambda kv: -sum(kv[1])):
        lines.append(f"| {kind} | {len(seconds)} | {sum(seconds) / 60:.1f} | {np.mean(seconds) / 60:.1f} |")
    lines.append(f"| rollouts of the measured cells | — | {rollout / 60:.1f} | — |")
    return lines


def _retrained(results: dict) -> list[str]:
    """A warning when a resumed run trained an artifact again with other weights (artifacts.json), with how many
    cells of its seed or unit each training measured (a cell names its digests; one without them was measured
    before cells did, with the artifact's first training)."""
    artifacts = results.get("artifacts") or {}
    twice = sorted(a for a, digests in artifacts.items() if len(digests) > 1)
    if not twice:
        return []
    lines = ["", "**Warning:** trained again with other weights when the run was resumed on another machine, so "
             "the cells of their seed or unit come from two trainings of the same seed and data (cells measured "
             "with each training, in the order they were trained):"]  # fmt: skip
    for artifact in twice:
        seed_unit = artifact.split("/")[0]  # "s0" (encoders) or "s0_v1" (a training of that unit)
        seed, _, variant = seed_unit.partition("_v")
        mine = [
            c for c in results.get("cells", [])
            if f"s{c.get('seed')}" == seed and (not variant or str(c.get("variant")) == variant)
        ]  # fmt: skip
        counts = [
            sum((c.get("artifacts") or {}).get(artifact, artifacts[artifact][0]) == digest for c in mine)
            for digest in artifacts[artifact]
        ]
        per_training = ", ".join(f"{d[:12]}: {n}" for d, n in zip(artifacts[artifact], counts, strict=True))
        lines.append(f"- {artifact}: {per_training} cells")
    data = results.get("data_digests") or {}
    regenerated = sorted(d for d, digests in data.items() if len(digests) > 1)
    if regenerated:
        lines.append(f"- generated again with other bytes from the same seeds: {', '.join(regenerated)}")
    elif data:
        lines.append(f"- the generated data (data_digests.json, {len(data)} datasets) has one set of bytes in every "
                     "invocation that recorded it, so where those invocations trained again, the training changed, "
                     "not its data")  # fmt: skip
    return lines


def _minutes(results: dict) -> str:
    if results.get("partial"):
        done = sum(r["minutes"] for r in results.get("invocations") or [])
        return (f"UNFINISHED: a partial report of the {len(results['cells'])} cells measured so far "
                f"(invocations so far: {done:.0f} min); rerun the command to go on")  # fmt: skip
    runs = results.get("invocations") or [{"minutes": results.get("minutes", float("nan"))}]
    total = sum(r["minutes"] for r in runs)
    return f"{total:.0f} min" + (f" over {len(runs)} invocations (resumed)" if len(runs) > 1 else "")


def write_report(out: Path) -> Path:
    results = load_results(out / "results.json")
    path = out / "REPORT.md"
    path.write_text(build_report(results, out))
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("out", type=Path, help="a benchmark --out folder holding results.json")
    args = parser.parse_args(argv)
    print(write_report(args.out).read_text())


if __name__ == "__main__":
    main()
