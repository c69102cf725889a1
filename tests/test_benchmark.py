"""The benchmark (issue 11): sizes and rows refused by name, cells stored once and versioned, the report from
results.json alone, and one real tiny run through every stage that resumes cell by cell."""

import dataclasses
import json
import os
import shutil

import pytest

from eval.benchmark.__main__ import keep_datasets_cache_in, parse_args
from eval.benchmark.cells import BENCHMARK_VERSION, BenchmarkMismatchError, CellStore, cell_id
from eval.benchmark.report import build_report, load_results
from eval.benchmark.sizes import OBJECT_PLAY_K, SIZES
from eval.provenance import machine


def test_unknown_size_and_rows_are_refused_with_the_accepted_names(capsys):
    with pytest.raises(SystemExit):
        parse_args(["--size", "huge"])
    assert "Unknown benchmark size 'huge'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--size", "smoke", "--rows", "vip", "nonsense"])
    assert "unknown rows ['nonsense']" in capsys.readouterr().err


def test_cells_are_measured_once_and_another_size_is_refused(tmp_path):
    store = CellStore(tmp_path, "smoke", {"a": 1})
    calls = []

    def measure():
        calls.append(1)
        return {"row": "vip", "success": 0.5}

    cid = cell_id("vip", 1, "close_drawer", 0, "wild", 2)
    assert cid == "vip/v1/s0/close_drawer/wild/p2"
    first = store.get_or_run(cid, measure)
    again = CellStore(tmp_path, "smoke", {"a": 1}).get_or_run(cid, measure)
    assert first == again and len(calls) == 1 and first["benchmark_version"] == BENCHMARK_VERSION
    assert not list(tmp_path.rglob("*.tmp"))
    with pytest.raises(BenchmarkMismatchError, match="size 'smoke'.*pass another --out"):
        CellStore(tmp_path, "demo", {"a": 1})
    with pytest.raises(BenchmarkMismatchError, match="another configuration"):
        CellStore(tmp_path, "smoke", {"a": 2})
    (tmp_path / "cells" / "old.json").write_text(json.dumps({"cell": "old", "benchmark_version": 0}))
    with pytest.raises(BenchmarkMismatchError, match="another benchmark version"):
        store.all_cells()


def test_a_run_takes_rows_added_since_it_started_and_nothing_else(tmp_path):
    """Rows added to a size mid-run are measured beside the stored cells (and recorded); a removed row or any
    other changed field is still refused."""
    CellStore(tmp_path, "full", {"rows": ["vip"], "episodes": 9}).get_or_run(
        "vip/v1/x", lambda: {"success": 1}
    )
    grown = CellStore(tmp_path, "full", {"rows": ["vip", "vip_new"], "episodes": 9})
    assert grown.get("vip/v1/x")["success"] == 1
    manifest = json.loads((tmp_path / "benchmark.json").read_text())
    assert manifest["rows_added"] == ["vip_new"] and manifest["size_config"]["rows"] == ["vip", "vip_new"]
    CellStore(tmp_path, "full", {"rows": ["vip", "vip_new"], "episodes": 9})  # reopened as it now is
    for other in ({"rows": ["vip"], "episodes": 9}, {"rows": ["vip", "vip_new", "x"], "episodes": 8}):
        with pytest.raises(BenchmarkMismatchError, match="another configuration"):
            CellStore(tmp_path, "full", other)
    with pytest.raises(BenchmarkMismatchError, match="size 'full'"):
        CellStore(tmp_path, "demo", {"rows": ["vip", "vip_new", "x"], "episodes": 9})


def cell(row, task, success, seed=0, **kw):
    """One stored cell of variant 1, 10 episodes."""
    return {"cell": f"{row}/{task}/{seed}", "row": row, "variant": 1, "task": task, "seed": seed,
            "episodes": 10, "success": success, **kw}  # fmt: skip


def _results(cells, version=BENCHMARK_VERSION):
    size = dataclasses.replace(SIZES["smoke"], held_out_tasks=(), tiers=("wild",))
    return {
        "benchmark_version": version,
        "size": "smoke",
        "size_config": size.as_dict(),
        "provenance": {"command": "python -m eval.benchmark", "machine": "test", "versions": {}},
        "minutes": 1.0,
        "cells": cells,
    }


def test_a_partial_report_shows_the_cells_so_far_and_says_it_is_unfinished(tmp_path, capsys):
    from eval.benchmark.__main__ import main

    out = tmp_path / "run"
    with pytest.raises(SystemExit, match="holds no benchmark run yet"):
        main(["--size", "smoke", "--out", str(out), "--partial-report"])
    store = CellStore(out, "smoke", SIZES["smoke"].as_dict())
    for task in SIZES["smoke"].tasks:  # a run killed after its random-play cells
        store.get_or_run(cell_id("random_play", 1, task), lambda t=task: {
            "row": "random_play", "variant": 1, "task": t, "seed": None, "episodes": 1, "success": 0.0})  # fmt: skip
    report = main(["--size", "smoke", "--out", str(out), "--partial-report"])
    text = report.read_text()
    assert report.name == "REPORT_PARTIAL.md" and "UNFINISHED" in text and "3 cells measured so far" in text
    assert "| Random (random play on the evaluation seeds) | 0.0 |" in text
    assert not (out / "results.json").exists() and not (out / "REPORT.md").exists()  # never the final files
    with pytest.raises(BenchmarkMismatchError):  # another size's folder is not reported as this one
        main(["--size", "demo", "--out", str(out), "--partial-report"])


def test_report_puts_the_paper_and_the_controls_beside_ours(tmp_path):
    prompted = dict(tier="wild", prompt=0, translation_precision=0.5, k=4, knn_k="1%", library_base_rate=0.1,
                    prompt_seconds=0.1, episode_seconds=0.4)  # fmt: skip
    cells = [cell("random_play", t, 0.1, seed=None) for t in SIZES["smoke"].tasks]
    cells += [
        cell("vip", t, s, seed=seed, **prompted)
        for t in SIZES["smoke"].tasks
        for seed, s in ((0, 0.4), (1, 0.6))
    ]
    cells += [cell("vip_oracle", t, 0.9, k=4, library_base_rate=0.1) for t in SIZES["smoke"].tasks]
    text = build_report(_results(cells), tmp_path)
    assert "Table I (ViP with a DVD similarity trained on labelled robot demos) is not run" in text
    # the k ablation carries ViP (Random) and ViP (Oracle, k) measured at the same k; a task with fewer
    # positives than k has no oracle, and the average says so
    k_cells = [cell("vip_k5%", t, 0.3, **{**prompted, "k": 50, "knn_k": "5%"}) for t in SIZES["smoke"].tasks]
    k_cells += [cell("vip_random_k5%", t, 0.1, k=50, knn_k="5%") for t in SIZES["smoke"].tasks]
    k_cells += [cell("vip_oracle_k5%", t, 0.8 if t != "push_cup_forward" else None, k=50, knn_k="5%")
                for t in SIZES["smoke"].tasks]  # fmt: skip
    ablation = (
        build_report(_results(cells + k_cells), tmp_path).split("## The k ablation")[1].split("\n## ")[0]
    )
    assert "| 5% | 50 | 30.0 | 0.50 | 10.0 | 80.0 * |" in ablation and "no oracle" in ablation
    assert (tmp_path / "k_ablation.png").exists()
    table_i = [cell(r, t, s, **prompted) for t in SIZES["smoke"].tasks
               for r, s in (("vip_dvd_seen_demos", 0.8), ("vip_dvd_unseen_demos", 0.3))]  # fmt: skip
    with_table_i = build_report(_results(cells + table_i), tmp_path)
    section = with_table_i.split("## Table I layout")[1].split("\n## ")[0]
    assert "NOT zero-shot" in section
    assert "| seen robot demos | ViP (DVD similarity) | 80.0 | 80.0 | 73.3" in section
    assert "| unseen robot demos | ViP (DVD similarity) | 30.0 | 30.0 | 56.8" in section
    zero_shot = with_table_i.split("## Table II layout")[1].split("\n## ")[0]
    assert "80.0" not in zero_shot and "30.0" not in zero_shot  # never mixed into the zero-shot table
    ours = next(line for line in text.splitlines() if line.startswith("| ViP (Ours) |"))
    assert "50.0 (14.1)" in ours and "71.3" in ours  # mean and sd over the two seeds; the paper's average
    assert "| Random (random play on the evaluation seeds) | 10.0 |" in text
    assert "ViP (Oracle, k)" in text and (tmp_path / "success_vs_precision.png").exists()
    (tmp_path / "results.json").write_text(json.dumps(_results(cells, version=BENCHMARK_VERSION + 1)))
    with pytest.raises(BenchmarkMismatchError, match="rerun the benchmark into a new --out"):
        load_results(tmp_path / "results.json")


def test_report_puts_object_centric_play_beside_the_papers_play_with_its_controls_at_each_k(tmp_path):
    tasks = SIZES["smoke"].tasks
    prompted = dict(tier="wild", prompt=0, translation_precision=0.3, k=4, library_base_rate=0.2)
    cells = [cell("random_play", t, 0.1, seed=None) for t in tasks]
    cells += [cell("object_play", t, 0.2, seed=None) for t in tasks]
    cells += [cell("vip", t, 0.25, **prompted, knn_k="3%") for t in tasks]
    assert "## Object-centric play" not in build_report(_results(cells), tmp_path)  # not run: no section
    for k, ours in zip(OBJECT_PLAY_K, (0.3, 0.5), strict=False):
        cells += [cell(f"vip_object_play_k{k}", t, ours, **{**prompted, "knn_k": k}) for t in tasks]
        cells += [cell(f"vip_object_play_random_k{k}", t, 0.1, knn_k=k) for t in tasks]
        cells += [cell(f"vip_object_play_oracle_k{k}", t, 0.9, knn_k=k) for t in tasks[:-1]]
        cells += [cell(f"vip_object_play_oracle_k{k}", tasks[-1], None, knn_k=k)]  # fewer positives than k
    text = build_report(_results(cells), tmp_path)
    section = text.split("## Object-centric play")[1].split("\n## ")[0]
    lines = section.splitlines()
    assert "| Random play on the evaluation seeds (the paper's play) | 10.0 | 10.0 |" in lines
    assert "| Object-centric play on the evaluation seeds | 20.0 | 20.0 |" in lines
    assert "| ViP (Ours), the paper's play, k = 3% | 25.0 | 25.0 |" in lines
    k = OBJECT_PLAY_K[1]
    assert f"| ViP (Ours), object-centric play, k = {k} | 50.0 | 50.0 |" in lines
    assert f"| ViP (Random), object-centric play, k = {k} | 10.0 | 10.0 |" in lines
    assert (
        f"| ViP (Oracle, k), object-centric play, k = {k} * | 90.0 | 90.0 |" in lines
        and "no oracle" in section
    )
    per_task = next(line for line in lines if line.startswith(f"| 1 | {tasks[0]} |"))
    assert per_task.endswith("| 0.30 (0.20) | 0.30 (0.20) |")  # wild precision at each k (base rate)
    zero_shot = text.split("## Table II layout")[1].split("\n## ")[0]
    assert "50.0" not in zero_shot  # a named variant's rows are never mixed into the paper's table


def test_report_puts_segment_windows_beside_the_play_episodes_each_with_its_controls(tmp_path):
    tasks = SIZES["smoke"].tasks
    prompted = dict(tier="wild", prompt=0, translation_precision=0.3, k=4, library_base_rate=0.2)
    cells = [cell("random_play", t, 0.1, seed=None) for t in tasks]
    cells += [cell("vip", t, 0.25, **prompted) for t in tasks]
    cells += [cell("vip_random", t, 0.05, library_base_rate=0.2) for t in tasks]
    cells += [cell("vip_oracle", t, 0.6) for t in tasks]
    assert "## A library of segment windows" not in build_report(_results(cells), tmp_path)  # not run
    windows = {**prompted, "translation_precision": 0.4, "library_base_rate": 0.1}
    cells += [cell("vip_segment_windows", t, 0.35, **windows) for t in tasks]
    cells += [cell("vip_segment_windows", t, 0.45, seed=1, **windows) for t in tasks]
    cells += [cell("vip_segment_windows_random", t, 0.02) for t in tasks]
    cells += [cell("vip_segment_windows_oracle", t, 0.95) for t in tasks]
    text = build_report(_results(cells), tmp_path)
    lines = text.split("## A library of segment windows")[1].split("\n## ")[0].splitlines()
    assert "| ViP (Ours), play episodes | 25.0 | 25.0 |" in lines
    assert "| ViP (Oracle, k), play episodes | 60.0 | 60.0 |" in lines
    assert "| ViP (Ours), segment windows | 40.0 (7.1) | 40.0 (7.1) |" in lines  # mean and sd over two seeds
    assert "| ViP (Random), segment windows | 2.0 | 2.0 |" in lines
    assert "| ViP (Oracle, k), segment windows | 95.0 | 95.0 |" in lines
    per_task = next(line for line in lines if line.startswith(f"| 1 | {tasks[0]} |"))
    assert (
        per_task
        == f"| 1 | {tasks[0]} | 25.0 | 5.0 | 60.0 | 40.0 (7.1) | 2.0 | 95.0 | 0.30 (0.20) | 0.40 (0.10) |"
    )
    zero_shot = text.split("## Table II layout")[1].split("\n## ")[0]
    assert "95.0" not in zero_shot and "40.0" not in zero_shot  # its own section, not the paper's table
    # the median row (the same checkpoint, another aggregate): a third library block with its own controls
    cells += [cell("vip_segment_windows_median", t, 0.15, **windows) for t in tasks]
    cells += [cell("vip_segment_windows_median_random", t, 0.04) for t in tasks]
    cells += [cell("vip_segment_windows_median_oracle", t, 0.99) for t in tasks]
    lines = (
        build_report(_results(cells), tmp_path).split("## A library of segment windows")[1].split("\n## ")[0]
    )
    lines = lines.splitlines()
    assert "| ViP (Ours), segment windows, median | 15.0 | 15.0 |" in lines
    assert "| ViP (Oracle, k), segment windows, median | 99.0 | 99.0 |" in lines
    per_task = next(line for line in lines if line.startswith(f"| 1 | {tasks[0]} |"))
    assert per_task.endswith("| 15.0 | 4.0 | 99.0 | 0.30 (0.20) | 0.40 (0.10) | 0.40 (0.10) |")


def test_single_seed_rows_run_at_the_first_seed_and_unprompted_cells_have_their_own_count():
    full = SIZES["full"]
    assert full.runs_at("vip", 1) and full.runs_at("k_ablation", 0) and not full.runs_at("k_ablation", 1)
    assert not full.runs_at("diffusion_play", 1) and full.runs_at("act_play", 1)
    assert (
        full.unprompted_episodes == full.episodes * full.prompts_per_task
    )  # a cell weighs the same either way
    # every (row, variant, task, tier) cell pooled over prompts and seeds is >= 50 episodes
    assert full.episodes * full.prompts_per_task * len(full.seeds) >= 50
    assert SIZES["demo"].unprompted_episodes == SIZES["demo"].episodes  # unset: the same as a prompted cell


@pytest.mark.slow  # ~6 min alone, 15+ beside other jobs: real trainings and rollouts; CI runs it (`make test-slow`)
@pytest.mark.timeout(3600)
def test_a_tiny_run_goes_through_every_stage_and_resumes_cell_by_cell(tmp_path):
    """Human videos -> encoders -> play data -> lerobot-train -> rollouts -> REPORT.md on the smoke size cut
    to one tier and the ViP rows (CI's `make benchmark-smoke` runs every row); then a killed cell (its file
    removed) is the only one measured again."""
    from eval.benchmark.__main__ import run_benchmark

    size = dataclasses.replace(SIZES["smoke"], tiers=("wild",), held_out_tasks=(), control_episodes=2)
    rows = (
        "random_play",
        "vip",
        "vip_paper_design",
        "human_video_as_input",
        "vip_oracle",
        "vip_agent_agnostic",
        "vip_cosine",
        "vip_agent_agnostic_workspace_clips",
        "k_ablation_controls",
        "act_play",
        "object_play",
        "vip_object_play",
        "vip_segment_windows",
        "vip_segment_windows_median",
    )
    out = tmp_path / "bench"
    report = run_benchmark(size, out, rows, argv=[])
    results = json.loads((out / "results.json").read_text())
    controls = {"vip_paper_design_random", "vip_paper_design_oracle"}  # the paper design's own controls
    at_k = {
        f"{c}_k{k}" for c in ("vip_random", "vip_oracle") for k in size.k_ablation
    }  # k_ablation_controls'
    object_rows = {  # the named play variant: ViP on object-centric play at each k, its controls at that k
        f"vip_object_play{c}_k{k}" for c in ("", "_random", "_oracle") for k in OBJECT_PLAY_K
    }
    windows_controls = {
        f"vip_segment_windows{a}{c}" for a in ("", "_median") for c in ("_random", "_oracle")
    }  # the median row: the same checkpoint, its own controls
    assert {c["row"] for c in results["cells"]} == {
        *rows,
        "separability",
        *controls,
        *at_k,
        *object_rows,
        *windows_controls,
    } - {  # fmt: skip
        "k_ablation_controls",
        "vip_object_play",
    }
    object_library = json.loads(
        (out / "s0" / "v1" / "play_object" / "meta" / "vip_episode_outcomes.json").read_text()
    )
    assert object_library["behaviour"] == "object" and object_library["seeds"] == [0, size.play_episodes - 1]
    for k in OBJECT_PLAY_K:  # the paper's tasks, retrieval at that k, one cell per task and prompt
        at = [c for c in results["cells"] if c["row"] == f"vip_object_play_k{k}"]
        assert sorted(c["task"] for c in at) == sorted(size.tasks) and {c["knn_k"] for c in at} == {k}
    assert "## Object-centric play" in report.read_text()
    windows = json.loads(
        (out / "s0" / "v1" / "play_windows" / "meta" / "vip_episode_outcomes.json").read_text()
    )
    assert len(windows["episodes"]) == 2 * size.play_episodes  # segments 1 and 2 of every play episode
    windows_config = (
        out / "s0" / "v1" / "train_vip_segment_windows" / "checkpoints" / "last" / "pretrained_model"
    )
    assert (
        json.loads((windows_config / "config.json").read_text())["value_key"] == "observation.segment_state"
    )
    assert "## A library of segment windows" in report.read_text()
    assert "ViP (Oracle, k), segment windows, median |" in report.read_text()
    for row in (
        "vip_segment_windows_median",
        "vip_segment_windows_median_random",
        "vip_segment_windows_median_oracle",
    ):
        at = [c for c in results["cells"] if c["row"] == row]
        assert len(at) == len(size.tasks) and {c["value_aggregate"] for c in at} == {"median"}
    assert {c["value_aggregate"] for c in results["cells"] if c["row"] == "vip_segment_windows_oracle"} == {
        "mean"
    }
    random_at_k = [c for c in results["cells"] if c["row"] == f"vip_random_k{size.k_ablation[-1]}"]
    assert len(random_at_k) == len(size.tasks) and all(c["knn_k"] == size.k_ablation[-1] for c in random_at_k)
    assert {c["k"] for c in random_at_k} == {4}  # 25% of the 16-episode library
    # the default (key/value) and the paper's design are two trainings; e^h conditions the paper's policy
    designs = {
        json.loads(
            (
                out / "s0" / "v1" / f"train_{n}" / "checkpoints" / "last" / "pretrained_model" / "config.json"
            ).read_text()
        )["design"]
        for n in ("vip", "vip_paper_design")
    }
    assert designs == {"key_value", "paper"}
    assert all(c["success"] is not None for c in results["cells"] if c["row"] == "human_video_as_input")
    ours = [c for c in results["cells"] if c["row"] == "vip"]
    assert len(ours) == len(size.tasks)  # one tier, one prompt per task
    assert all(0.0 <= c["translation_precision"] <= 1.0 and c["k"] >= 1 for c in ours)
    assert all(
        c["translation_precision"] is None for c in results["cells"] if c["row"] == "human_video_as_input"
    )
    assert "ViP (Ours)" in report.read_text() and "Human video as input" in report.read_text()
    # the agent-agnostic variant: its own hand-free encoder, the vip policy re-keyed with the robot-free library
    encoder_metrics = json.loads((out / "s0" / "encoders_agent_agnostic" / "metrics.json").read_text())
    assert encoder_metrics["agent_agnostic"] is True
    assert json.loads((out / "s0" / "encoders" / "metrics.json").read_text())["agent_agnostic"] is False
    rekeyed, trained = out / "s0" / "v1" / "vip_agent_agnostic", out / "s0" / "v1" / "train_vip"
    weights = trained / "checkpoints" / "last" / "pretrained_model" / "model.safetensors"
    assert (rekeyed / "model.safetensors").read_bytes() == weights.read_bytes()
    agnostic = [c for c in results["cells"] if c["row"] == "vip_agent_agnostic"]
    assert len(agnostic) == len(size.tasks) and all(
        0.0 <= c["translation_precision"] <= 1.0 for c in agnostic
    )
    assert "agent-agnostic" in report.read_text()
    # both named variants together: hand-free clips incl. some filmed in the workspace train their own encoder;
    # the robot-free library re-embedded by it (not rendered again) re-keys the same policy
    wc = json.loads((out / "s0" / "encoders_agent_agnostic_workspace_clips" / "metrics.json").read_text())
    assert wc["agent_agnostic"] is True and wc["training_scenes"] == "wild+workspace (named variant)"
    keys = out / "s0" / "v1" / "play_agent_agnostic_workspace_clips"
    record = json.loads((keys / "meta" / "vip_embedding.json").read_text())
    assert record["encoder"]["source"].endswith("encoders_agent_agnostic_workspace_clips/vip")
    assert (out / "s0" / "v1" / "vip_agent_agnostic_workspace_clips" / "model.safetensors").read_bytes() == (
        weights.read_bytes()
    )
    both = [c for c in results["cells"] if c["row"] == "vip_agent_agnostic_workspace_clips"]
    assert len(both) == len(size.tasks) and "agent-agnostic video + workspace clips" in report.read_text()
    # every stage's wall time is kept and the report says where the time went
    kinds = {s["kind"] for s in results["stage_seconds"]}
    assert {"train ViP", "build play dataset", "train encoders", "re-key a checkpoint"} <= kinds
    assert (
        all(s["seconds"] > 0 for s in results["stage_seconds"])
        and "Where the time went" in report.read_text()
    )
    # the cosine row: the same key/value policy re-keyed by the backbone's features, no training of its own
    cosine = out / "s0" / "v1" / "vip_cosine"
    assert (cosine / "model.safetensors").read_bytes() == weights.read_bytes()
    assert not (out / "s0" / "v1" / "train_vip_cosine").exists()
    assert json.loads((cosine / "config.json").read_text())["encoder_path"].endswith("backbone_cosine")
    assert len([c for c in results["cells"] if c["row"] == "vip_cosine"]) == len(size.tasks)
    # a prompted cell is `episodes` episodes per prompt, an unprompted one `control_episodes`
    assert {c["episodes"] for c in ours} == {1}
    assert {c["episodes"] for c in results["cells"] if c["row"] in ("vip_oracle", "random_play")} == {2}

    # every training's weights are fingerprinted in the record, so a unit retrained elsewhere is caught
    artifacts = json.loads((out / "artifacts.json").read_text())
    assert {"s0/encoders", "s0/encoders_agent_agnostic", "s0_v1/train_vip", "s0_v1/train_act_play"} <= set(
        artifacts
    )
    assert all(len(d) == 1 for d in artifacts.values())
    unit = json.loads((out / "units" / "s0_v1.json").read_text())  # the (seed, variant) ran to its end
    unit_rows = {f"{r}@{'+'.join(OBJECT_PLAY_K)}" if r == "vip_object_play" else r for r in rows}
    assert set(unit["rows"]) == unit_rows and len(unit["cells"]) == len(
        [c for c in results["cells"] if c.get("seed") == 0]
    )

    cells = sorted((out / "cells").rglob("*.json"))
    stamps = {p: p.stat().st_mtime_ns for p in cells}
    killed = out / "cells" / "vip" / "v1" / "s0" / "close_drawer" / "wild" / "p0.json"
    killed.unlink()
    shutil.rmtree(out / "s0" / "v1" / "train_act_play")  # its cells are stored: it is not trained again
    measured_for = [  # nor are the re-keyed rows' libraries and the paper design's training made again
        out / "s0" / "v1" / name
        for name in (
            "play_agent_agnostic",
            "vip_agent_agnostic",
            "play_agent_agnostic_workspace_clips",
            "vip_cosine",
            "train_vip_paper_design",
            "play_object",
            "train_vip_object_play",
        )
    ]
    for path in measured_for:
        shutil.rmtree(path)
    run_benchmark(size, out, rows, argv=[])
    assert killed.exists() and not (out / "s0" / "v1" / "train_act_play").exists()
    assert not any(path.exists() for path in measured_for)
    assert all(p.stat().st_mtime_ns == stamps[p] for p in cells if p != killed)

    # another machine: the committed record without any artifact goes on where it stopped, builds nothing
    record = tmp_path / "committed_record"
    record.mkdir()
    for name in (
        "benchmark.json",
        "cells",
        "units",
        "media",
        "invocations.json",
        "stage_seconds.json",
        "artifacts.json",
    ):
        if (out / name).is_dir():
            shutil.copytree(out / name, record / name)
        elif (out / name).exists():
            shutil.copy(out / name, record / name)
    fresh = tmp_path / "fresh_machine"
    report = run_benchmark(size, fresh, rows, argv=[], record=record)
    assert report == record / "REPORT.md" and not (fresh / "human").exists() and not (fresh / "s0").exists()
    again = json.loads((record / "results.json").read_text())
    assert sorted(c["cell"] for c in again["cells"]) == sorted(c["cell"] for c in results["cells"])
    assert len(again["invocations"]) == 3 and {s["stage"] for s in again["stage_seconds"]} == {
        s["stage"] for s in results["stage_seconds"]
    }
    # each invocation names its machine, CPU model included (weights may differ between CPU models)
    assert all(i["machine"] == machine() and "cores (" in i["machine"] for i in again["invocations"])

    # a machine that takes over a unit left unfinished (one ACT cell to go): only what that cell needs is built;
    # the vip checkpoint, whose cells are all in the record, is not trained again
    (record / "units" / "s0_v1.json").unlink()
    (record / "cells" / "act_play" / "v1" / "s0" / f"{size.tasks[0]}.json").unlink()
    takeover = tmp_path / "takeover_machine"
    run_benchmark(size, takeover, rows, argv=[], record=record)
    assert (takeover / "s0" / "v1" / "train_act_play").exists() and (record / "units" / "s0_v1.json").exists()
    assert not (takeover / "s0" / "v1" / "train_vip").exists()
    unit_again = json.loads((record / "units" / "s0_v1.json").read_text())
    assert sorted(unit_again["cells"]) == sorted(unit["cells"])  # the cells skipped still belong to the unit


def test_a_run_keeps_the_datasets_cache_in_its_own_folder_unless_the_user_chose_one(tmp_path, monkeypatch):
    monkeypatch.delenv("HF_DATASETS_CACHE", raising=False)
    keep_datasets_cache_in(tmp_path / "run")
    assert os.environ["HF_DATASETS_CACHE"] == str((tmp_path / "run" / "hf_datasets_cache").resolve())
    monkeypatch.setenv("HF_DATASETS_CACHE", "/elsewhere")
    keep_datasets_cache_in(tmp_path / "run")
    assert os.environ["HF_DATASETS_CACHE"] == "/elsewhere"


def test_every_stage_runs_this_checkouts_code_whatever_the_environment_points_at(tmp_path, monkeypatch):
    """The cached venv is shared by clones and its editable install points at one of them: a stage's CLI (here a
    stand-in) must import lerobot_vip from this checkout, even with another copy earlier on the path."""
    import sys

    from eval.benchmark.stages import REPO_ROOT, run

    decoy = tmp_path / "other_clone"
    (decoy / "lerobot_vip").mkdir(parents=True)
    (decoy / "lerobot_vip" / "__init__.py").write_text("")
    monkeypatch.setenv("PYTHONPATH", str(decoy))
    monkeypatch.chdir(tmp_path)
    log = tmp_path / "which.log"
    run([sys.executable, "-c", "import lerobot_vip; print(lerobot_vip.__file__)"], log, quiet=True)
    assert log.read_text().strip() == str(REPO_ROOT / "lerobot_vip" / "__init__.py")


def test_a_retrained_artifact_with_other_weights_is_kept_beside_the_first(tmp_path, capsys):
    store = CellStore(tmp_path / "record", "smoke", SIZES["smoke"].as_dict())
    weights = tmp_path / "ckpt"
    weights.mkdir()
    (weights / "model.safetensors").write_bytes(b"first training")
    first = store.note_weights("s0_v1/train_vip", weights)
    assert (
        store.note_weights("s0_v1/train_vip", weights) == first and len(first) == 1
    )  # the same: nothing new
    (weights / "model.safetensors").write_bytes(b"trained again elsewhere")
    both = store.note_weights("s0_v1/train_vip", weights)
    assert (
        len(both) == 2
        and both[0] == first[0]
        and "trained again with other weights" in capsys.readouterr().out
    )
    assert json.loads((tmp_path / "record" / "artifacts.json").read_text()) == {"s0_v1/train_vip": both}
    text = build_report(
        {**_results([]), "artifacts": {"s0_v1/train_vip": both, "s0/encoders": first}}, tmp_path
    )
    assert (
        "trained again with other weights" in text and "s0_v1/train_vip" in text and "s0/encoders" not in text
    )

    assert "trained again" not in build_report(_results([]), tmp_path)


def test_generated_data_is_digested_so_a_retraining_says_whether_its_data_changed(tmp_path, capsys):
    store = CellStore(tmp_path / "record", "smoke", SIZES["smoke"].as_dict())
    play = tmp_path / "play"
    (play / "data" / "chunk-000").mkdir(parents=True)
    (play / "meta").mkdir()
    (play / "data" / "chunk-000" / "file-000.parquet").write_bytes(b"frames")
    (play / "meta" / "info.json").write_text("{}")
    first = store.note_data("s0_v1/play", play)
    (play / "meta" / "info.json").write_text('{"written": "later"}')  # metadata is not the data
    assert store.note_data("s0_v1/play", play) == first and len(first) == 1
    weights = tmp_path / "ckpt"
    weights.mkdir()
    (weights / "model.safetensors").write_bytes(b"first training")
    store.note_weights("s0_v1/train_vip", weights)
    (weights / "model.safetensors").write_bytes(b"trained again elsewhere")
    store.note_weights("s0_v1/train_vip", weights)
    results = {**_results([]), "artifacts": json.loads((tmp_path / "record" / "artifacts.json").read_text()),
               "data_digests": {"s0_v1/play": first}}  # fmt: skip
    assert "the training changed, not its data" in build_report(results, tmp_path)

    (play / "data" / "chunk-000" / "file-000.parquet").write_bytes(b"other frames")
    both = store.note_data("s0_v1/play", play)
    assert len(both) == 2 and "generated again with other bytes" in capsys.readouterr().out
    assert json.loads((tmp_path / "record" / "data_digests.json").read_text()) == {"s0_v1/play": both}
    text = build_report({**results, "data_digests": {"s0_v1/play": both}}, tmp_path)
    assert "generated again with other bytes from the same seeds: s0_v1/play" in text
    with pytest.raises(FileNotFoundError, match="no data/ or videos/"):
        store.note_data("s0_v1/empty", tmp_path / "ckpt")


def test_each_cell_names_the_training_it_was_measured_with_and_the_report_counts_them(tmp_path):
    store = CellStore(tmp_path / "record", "smoke", SIZES["smoke"].as_dict())
    weights = tmp_path / "ckpt"
    weights.mkdir()

    def measure(variant, task):
        cell = {
            "row": "random_play",
            "variant": variant,
            "task": task,
            "seed": 0,
            "episodes": 1,
            "success": 0.0,
        }
        return store.get_or_run(cell_id("random_play", variant, task, 0), lambda: cell)

    old = {
        "cell": "random_play/v1/s0/open_drawer",
        "row": "random_play",
        "variant": 1,
        "task": "open_drawer",
        "seed": 0,
        "episodes": 1,
        "success": 0.0,
    }  # measured before cells named their digests
    (weights / "model.safetensors").write_bytes(b"first training")
    first = store.note_weights("s0_v1/train_vip", weights)[0]
    store.note_weights("s0_v2/train_vip", weights)
    before = measure(1, "close_drawer")
    (weights / "model.safetensors").write_bytes(b"trained again elsewhere")
    second = store.note_weights("s0_v1/train_vip", weights)[1]
    after = [measure(1, "push_cup_forward"), measure(1, "turn_faucet_right")]
    assert before["artifacts"] == {"s0_v1/train_vip": first}  # its own unit's trainings, not s0_v2's
    assert all(c["artifacts"]["s0_v1/train_vip"] == second for c in after)
    assert measure(2, "close_drawer")["artifacts"] == {"s0_v2/train_vip": first}
    other_seed = store.get_or_run(cell_id("random_play", 1, "close_drawer", 1), lambda: {**old, "seed": 1})
    assert "artifacts" not in other_seed
    cells = [old, before, *after, other_seed]
    text = build_report(
        {**_results(cells), "artifacts": json.loads((tmp_path / "record" / "artifacts.json").read_text())},
        tmp_path,
    )
    assert f"- s0_v1/train_vip: {first[:12]}: 2, {second[:12]}: 2 cells" in text
