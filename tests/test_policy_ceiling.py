"""eval.policy_ceiling: oracle / random / sweep conditions, through LeRobot's rollout on a tiny checkpoint."""

import json

import numpy as np
import pytest
import torch
from conftest import train_tiny_vip

from eval.policy_ceiling import ConditionError, condition_rows, evaluate_checkpoint, library_outcomes
from eval.translation_precision import library_separability


@pytest.fixture
def library():
    """8 episodes, D = 2: positives (0, 1, 2) sit at (1, 0), negatives at (0, 1)."""
    positives = np.array([1, 1, 1, 0, 0, 0, 0, 0], dtype=bool)
    embeddings = torch.tensor([[1.0, 0.0] if p else [0.0, 1.0] for p in positives])
    return embeddings, positives


def test_oracle_conditions_use_only_positive_episodes(library):
    _, positives = library
    rng = np.random.default_rng(0)
    for rows in condition_rows("oracle_k", "t", positives, 3, 4, rng):
        assert sorted(rows) == [0, 1, 2]
    (one,) = condition_rows("oracle_1", "t", positives, 3, 1, rng)
    assert len(one) == 1 and positives[one].all()
    (everything,) = condition_rows("library_mean", "t", positives, 3, 4, rng)
    assert sorted(everything) == list(range(8))
    for rows in condition_rows("random", "t", positives, 3, 5, rng):
        assert len(set(rows)) == 3


@pytest.mark.parametrize(("p", "n_positive"), [(0.0, 0), (0.5, 1), (1.0, 2)])
def test_sweep_mixes_positives_at_the_given_precision(library, p, n_positive):
    _, positives = library
    for rows in condition_rows(f"sweep_p{p:g}", "t", positives, 2, 3, np.random.default_rng(1)):
        assert len(rows) == 2 and int(positives[rows].sum()) == n_positive


def test_too_few_positives_names_task_library_and_counts(library):
    _, positives = library
    with pytest.raises(ConditionError, match=r"close_drawer.*'lib'.*3 positives and 5 negatives out of 8"):
        condition_rows("oracle_k", "close_drawer", positives, 4, 1, np.random.default_rng(0), "lib")
    with pytest.raises(ConditionError, match="negative"):
        condition_rows("sweep_p0", "t", positives, 6, 1, np.random.default_rng(0))


def test_library_separability_counts_same_task_neighbours(library):
    embeddings, positives = library
    sep = library_separability(embeddings.numpy(), {"t": positives}, k=2, tasks=("t",))
    assert sep["t"]["precision"] == 1.0 and sep["t"]["base_rate"] == 3 / 8
    assert 0.0 < sep["mean_pairwise_cosine"] < 1.0


@pytest.fixture(scope="module")
def tabletop_checkpoint(tmp_path_factory, encoder_dir):
    """8 TableTop play episodes at 32 px, embedded, trained for 2 steps with lerobot-train."""
    from dataset_builders.build_play_dataset import main as build

    root = tmp_path_factory.mktemp("ceiling")
    play = root / "play"
    build(
        [
            "--out",
            str(play),
            "--episodes",
            "8",
            "--workers",
            "1",
            "--image-size",
            "32",
            "--encoder",
            str(encoder_dir),
        ]
    )
    return train_tiny_vip("local/play", play, encoder_dir, root / "train", steps=2), play


def test_conditions_run_through_lerobot_rollout(tabletop_checkpoint):
    checkpoint, play = tabletop_checkpoint
    result = evaluate_checkpoint(
        checkpoint, play, 1, ("close_drawer",), ["library_mean", "random"], episodes=2, draws=2
    )
    assert [c["condition"] for c in result["cells"]] == ["library_mean", "random"]
    for cell in result["cells"]:
        assert cell["episodes"] == 2 and 0.0 <= cell["success"] <= 1.0 and cell["k"] == 2
    assert result["separability"]["library_size"] == 8
    from lerobot_vip.embedding_provenance import read_embedding_record

    assert read_embedding_record(play)["camera_key"] == "observation.image"  # the builder records its encoder


def test_a_folder_that_is_no_checkpoint_is_named(tmp_path, tabletop_checkpoint):
    _, play = tabletop_checkpoint
    with pytest.raises(FileNotFoundError, match="not a saved policy folder"):
        evaluate_checkpoint(tmp_path, play, 1, ("close_drawer",), ["random"], episodes=1, draws=1)


def test_a_dataset_other_than_the_checkpoints_is_refused(tabletop_checkpoint, tmp_path):
    from dataset_builders.build_play_dataset import main as build

    _, play = tabletop_checkpoint
    other = tmp_path / "other"
    build(["--out", str(other), "--episodes", "3", "--workers", "1", "--image-size", "32"])
    with pytest.raises(ValueError, match="holds 8 episodes .* labels 3"):
        library_outcomes(other, torch.arange(8))
    assert library_outcomes(play, torch.arange(8))["close_drawer"].shape == (8,)


@pytest.fixture(scope="module")
def key_value_checkpoint(tmp_path_factory, encoder_dir, tabletop_checkpoint):
    """The same play data, trained with the key/value design, the policy's clock and the medoid aggregate."""
    _, play = tabletop_checkpoint
    root = tmp_path_factory.mktemp("key_value")
    extra = (
        "--policy.design=key_value",
        "--policy.time_input=true",
        "--policy.value_points=5",
        "--policy.value_aggregate=medoid",
    )
    return train_tiny_vip("local/play", play, encoder_dir, root / "train", steps=2, extra=extra), play


def test_key_value_checkpoint_carries_its_values_and_clock(key_value_checkpoint):
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_vip.episode_values import episode_trajectories_from_dataset_root, standardise
    from lerobot_vip.processor_vip import ViPPromptRetrievalStep

    checkpoint, play = key_value_checkpoint
    config = PreTrainedConfig.from_pretrained(checkpoint)
    assert config.design == "key_value" and config.fps == 80 and config.episode_horizon == 60
    pre, _ = make_pre_post_processors(config, pretrained_path=str(checkpoint))
    step = next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))
    episodes, raw = episode_trajectories_from_dataset_root(play, points=5)
    assert raw.shape == (8, 5 * 4)  # 5 frames x (end-effector xyz, gripper)
    # a joined value_key: each frame's state, then its object poses (9: drawer, mug, faucet)
    _, joined = episode_trajectories_from_dataset_root(
        play, points=5, key="observation.state+observation.environment_state"
    )
    joined = joined.reshape(8, 5, 4 + 9)
    torch.testing.assert_close(joined[:, :, :4].reshape(8, -1), raw)
    _, poses = episode_trajectories_from_dataset_root(play, points=5, key="observation.environment_state")
    torch.testing.assert_close(joined[:, :, 4:].reshape(8, -1), poses)
    with pytest.raises(KeyError, match=r"no \['observation.bogus'\] column"):
        episode_trajectories_from_dataset_root(play, points=5, key="observation.state+observation.bogus")
    torch.testing.assert_close(step.library.values, standardise(raw)[0])
    assert torch.equal(step.library.episode_index, episodes)


def test_key_value_conditions_run_through_lerobot_rollout(key_value_checkpoint):
    checkpoint, play = key_value_checkpoint
    result = evaluate_checkpoint(
        checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=2, draws=2
    )
    (cell,) = result["cells"]
    assert cell["design"] == "key_value" and cell["value_aggregate"] == "medoid" and cell["time_input"]
    assert cell["episodes"] == 2 and 0.0 <= cell["success"] <= 1.0 and cell["value_guidance"] == 1.0
    guided = evaluate_checkpoint(
        checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=1, draws=1, value_aggregate="mean",
        value_guidance=2.0,
    )  # fmt: skip
    assert guided["cells"][0]["value_aggregate"] == "mean" and guided["cells"][0]["value_guidance"] == 2.0
    assert cell["value_median_dims"] is None  # recorded for the median only
    median = evaluate_checkpoint(
        checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=1, draws=1, value_aggregate="median",
        value_median_dims=(0, 1),
    )  # fmt: skip
    assert median["cells"][0]["value_aggregate"] == "median" and median["cells"][0]["value_median_dims"] == [
        0,
        1,
    ]
    assert cell["action_repeat"] == 1 and cell["hold_after_plan"] is False
    # hold_after_plan on a checkpoint trained without it: the zero motion read from its saved postprocessor
    held = evaluate_checkpoint(
        checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=1, draws=1, action_repeat=5,
        hold_after_plan=True,
    )  # fmt: skip
    assert held["cells"][0]["action_repeat"] == 5 and held["cells"][0]["hold_after_plan"] is True
    with pytest.raises(ValueError, match="--action-repeat must be >= 1"):
        evaluate_checkpoint(checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=1, draws=1,
                            action_repeat=0)  # fmt: skip
    with pytest.raises(ValueError, match="value_guidance must be > 0"):
        evaluate_checkpoint(checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=1, draws=1,
                            value_guidance=0.0)  # fmt: skip
    assert cell["value_runup"] == 0.0
    runup = evaluate_checkpoint(
        checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=1, draws=1, value_aggregate="median",
        value_runup=0.05,
    )  # fmt: skip
    assert runup["cells"][0]["value_runup"] == 0.05 and runup["cells"][0]["value_runup_progress"] == "time"
    assert cell["value_runup_progress"] is None  # no run-up, no rule
    with pytest.raises(ValueError, match="--value-runup must be >= 0"):
        evaluate_checkpoint(checkpoint, play, 1, ("turn_faucet_left",), ["oracle_k"], episodes=1, draws=1,
                            value_runup=-0.01)  # fmt: skip


def test_a_checkpoint_saved_without_value_statistics_gets_them_from_its_dataset(
    key_value_checkpoint, tmp_path
):
    """Checkpoints saved before the library kept its values' standardisation: eval.policy_ceiling recomputes it
    from the training dataset for --value-runup, and refuses a dataset whose values are not the library's."""
    from eval.policy_ceiling import attach_value_statistics
    from eval.rollouts import SavedPolicy

    checkpoint, play = key_value_checkpoint
    saved = SavedPolicy(checkpoint)
    library = saved.retrieval.library
    kept_mean, kept_std = library.value_mean, library.value_std
    assert kept_mean is not None  # trained with this code: kept in the saved state
    library.value_mean = library.value_std = None  # as an older checkpoint loads
    attach_value_statistics(library, saved.config, play)
    torch.testing.assert_close(library.value_mean, kept_mean)
    torch.testing.assert_close(library.value_std, kept_std)
    saved.config.value_points = 3  # values read another way than the library's
    with pytest.raises(ValueError, match="are not the ones this library holds"):
        attach_value_statistics(library, saved.config, play)
    saved.close()


def test_a_variant_other_than_the_librarys_is_refused(tabletop_checkpoint):
    from eval.policy_ceiling import main

    checkpoint, play = tabletop_checkpoint
    with pytest.raises(SystemExit, match="recorded in variant 1"):
        main(["--checkpoint", str(checkpoint), "--dataset", str(play), "--variant", "3", "--episodes", "1"])


def _result(success: float, command: str) -> dict:
    cell = {"variant": 1, "task": "close_drawer", "condition": "oracle_k", "design": "key_value", "success": success,
            "episodes": 10, "eval_seeds": "3000000..3000009", "library_base_rate": 0.1, "k": 10}  # fmt: skip
    return {"command": command, "versions": {"lerobot": "x"}, "cells": [], "runs": [{"cells": [cell]}]}


def test_merged_seeds_give_mean_and_spread_over_checkpoints():
    from eval.merge_policy_ceiling import merge

    merged = merge([_result(0.8, "a"), _result(0.6, "b")])
    (cell,) = merged["cells"]
    assert cell["success"] == pytest.approx(0.7) and cell["success_std_over_checkpoints"] == pytest.approx(
        0.1
    )
    assert cell["checkpoints"] == 2 and cell["episodes"] == 20 and merged["command"] == ["a", "b"]
    other = _result(0.5, "c")
    other["runs"][0]["cells"][0]["condition"] = "random"
    with pytest.raises(ValueError, match="different tasks, conditions"):
        merge([_result(0.8, "a"), other])
    # Allowed explicitly: each cell counts the checkpoints that evaluated it.
    cells = {
        c["condition"]: c for c in merge([_result(0.8, "a"), other], allow_different_conditions=True)["cells"]
    }
    assert cells["oracle_k"]["checkpoints"] == cells["random"]["checkpoints"] == 1
    # Never two libraries of one variant (another k): their cells are not the same measurement.
    bigger = _result(0.9, "d")
    bigger["runs"][0]["cells"][0]["k"] = 30
    with pytest.raises(ValueError, match="different \\(k, library size\\)"):
        merge([_result(0.8, "a"), bigger], allow_different_conditions=True)


def test_merge_refuses_results_of_other_package_versions():
    from eval.merge_policy_ceiling import merge

    a, b = _result(0.8, "a"), _result(0.6, "b")
    a["versions"], b["versions"] = {"torch": "2.11.0+cu130"}, {"torch": "2.11.0", "mujoco": "3.8.1"}
    assert merge([a, b])["cells"][0]["checkpoints"] == 2  # a local build tag is the same version
    b["versions"]["torch"] = "2.10.0"
    with pytest.raises(ValueError, match="different package versions"):
        merge([a, b])


def test_scene_nearest_picks_the_episodes_that_started_from_this_scene(tabletop_checkpoint):
    """oracle_scene_<m>: a library episode's first frame is the frame an evaluation episode of the same seed
    starts from (play episode i is the env's reset with seed i), so the nearest scene of seed i is episode i."""
    from eval.policy_ceiling import evaluation_first_frame, library_first_frames, scene_nearest_rows

    _, play = tabletop_checkpoint
    rows = np.arange(8)
    frames = library_first_frames(play, torch.as_tensor(rows), "observation.image")
    assert frames.shape == (8, 32, 32, 3) and frames.dtype == np.uint8
    for seed in (2, 5):
        start = evaluation_first_frame("close_drawer", 1, seed, (32, 32))
        np.testing.assert_array_equal(start, frames[seed])
        assert scene_nearest_rows(start, frames, rows, 3)[0] == seed
        candidates = rows[rows != seed]
        assert seed not in scene_nearest_rows(start, frames[candidates], candidates, 3)


def test_a_scene_condition_with_too_few_positives_names_task_library_and_counts(tabletop_checkpoint):
    checkpoint, play = tabletop_checkpoint
    with pytest.raises(ConditionError, match="'oracle_scene_9' for task 'close_drawer' needs 9 positive"):
        evaluate_checkpoint(checkpoint, play, 1, ("close_drawer",), ["oracle_scene_9"], episodes=1, draws=1)


def test_prompted_success_runs_the_benchmarks_prompted_cell_on_any_checkpoint(tabletop_checkpoint, tmp_path):
    import json

    from conftest import synthetic_episode_frames

    from scripts.prompted_success import main as prompted_success

    checkpoint, play = tabletop_checkpoint
    prompts = tmp_path / "prompts"
    prompts.mkdir()
    np.save(prompts / "wild_v1_close_drawer_0.npy", synthetic_episode_frames(np.random.default_rng(0), 0, 10))
    (prompts / "wild_v1.json").write_text(
        json.dumps({t: ["wild_v1_close_drawer_0.npy"] for t in ("close_drawer", "push_cup_forward")})
    )
    out = tmp_path / "prompted.json"
    prompted_success(
        ["--checkpoint", str(checkpoint), "--dataset", str(play), "--prompts", str(prompts), "--tiers", "wild",
         "--tasks", "close_drawer", "push_cup_forward", "--prompts-per-task", "1", "--episodes", "1", "--base-rate",
         "--all-tests", "--value-aggregate", "median", "--json", str(out)]
    )  # fmt: skip
    result = json.loads(out.read_text())
    assert result["value_aggregate"] == "median"  # the override is what ran, and is recorded
    # the cup's prompt is the drawer's video (the prompt set maps both to it)
    cell, cup_cell = result["cells"]
    assert cell["k"] >= 1 and cell["episodes"] == 1 and cell["success"] in (0.0, 1.0)
    # every task's test on the prompted episodes; the prompted task's own is the cell's success
    assert set(cell["task_success"]) == {"close_drawer", "push_cup_forward"}
    assert cell["task_success"]["close_drawer"] == cell["success"]
    assert cup_cell["task_success"]["push_cup_forward"] == cup_cell["success"]
    assert cell["translation_precision"] * cell["k"] == pytest.approx(
        round(cell["translation_precision"] * cell["k"])
    )
    assert result["base_rate"]["behaviour"] == "random" and set(result["base_rate"]["success"]) == {
        "close_drawer",
        "push_cup_forward",
    }
    assert result["command"].startswith("python -m scripts.prompted_success")
    with pytest.raises(ValueError, match="value_guidance must be > 0"):
        prompted_success(["--checkpoint", str(checkpoint), "--dataset", str(play), "--prompts", str(prompts),
                          "--value-guidance", "0"])  # fmt: skip


def test_the_aligned_mean_keeps_a_step_that_the_mean_blurs_over_two_timings():
    """scripts/aligned_mean_probe.py: plans doing one move at different times average (DBA) into a plan that makes
    the whole move at once, where the point-by-point mean makes part of it over the whole spread of timings."""
    from scripts.aligned_mean_probe import dba, dtw_path

    plans = np.zeros((3, 13, 4))
    for plan, start in zip(plans, (4, 5, 8), strict=True):  # x steps 0 -> 1 m at point 4, 5 or 8
        plan[start:, 0] = 1.0
    barycenter = dba(plans)
    assert set(np.round(barycenter[:, 0], 6)) == {0.0, 1.0}  # no partial move
    assert set(np.round(plans.mean(0)[:, 0], 6)) > {0.0, 1.0}  # the mean has 1/3 and 2/3 steps
    assert barycenter.shape == (13, 4) and np.all(barycenter[:, 1:] == 0)
    path = dtw_path(plans[0], plans[2])  # a warping path: from start to end, monotone
    assert path[0] == (0, 0) and path[-1] == (12, 12)
    assert all(
        0 <= i2 - i1 <= 1 and 0 <= j2 - j1 <= 1 for (i1, j1), (i2, j2) in zip(path, path[1:], strict=False)
    )


def test_the_sweep_is_default_chosen_or_switched_off_by_name():
    """`--sweep` takes precisions (a bare `--sweep` once meant no sweep, silently); `--no-sweep` says none."""
    from eval.policy_ceiling import DEFAULT_SWEEP, build_parser, requested_conditions

    base = ["--checkpoint", "c", "--dataset", "d", "--conditions", "oracle_k", "random"]
    parse = build_parser().parse_args
    assert requested_conditions(parse(base)) == ["oracle_k", "random"] + [
        f"sweep_p{p:g}" for p in DEFAULT_SWEEP
    ]
    assert requested_conditions(parse([*base, "--sweep", "0.5", "1"])) == [
        "oracle_k",
        "random",
        "sweep_p0.5",
        "sweep_p1",
    ]
    assert requested_conditions(parse([*base, "--no-sweep"])) == ["oracle_k", "random"]
    assert parse(base).action_repeat is None and parse([*base, "--action-repeat", "5"]).action_repeat == 5
    assert parse(base).hold_after_plan is None and parse([*base, "--hold-after-plan"]).hold_after_plan is True
    assert parse(base).value_median_dims is None
    assert parse([*base, "--value-median-dims", "0", "1"]).value_median_dims == [0, 1]
    for bad in (["--sweep"], ["--sweep", "0.5", "--no-sweep"]):
        with pytest.raises(SystemExit):
            parse([*base, *bad])


def test_success_curves_merge_a_checkpoints_files_and_find_where_they_pass_50(tmp_path):
    """scripts/success_curve.py: two ceiling files of one checkpoint make one curve (p = 1 from oracle_k, the
    random control left out), the mean over checkpoints is taken per p, and the 50% crossing is interpolated."""
    from scripts.success_curve import first_pass, summarise

    def ceiling_file(name, checkpoint, successes):
        cells = [
            {"variant": 4, "task": "close_drawer", "condition": c, "success": s} for c, s in successes.items()
        ]
        path = tmp_path / name
        path.write_text(json.dumps({"runs": [{"checkpoint": checkpoint, "cells": cells}]}))
        return path

    files = [
        ceiling_file("a.json", "ckpt_a", {"oracle_k": 0.9, "random": 0.05, "sweep_p0.5": 0.4}),
        ceiling_file("a_more.json", "ckpt_a", {"sweep_p0": 0.0}),
        ceiling_file("b.json", "ckpt_b", {"oracle_k": 0.7, "sweep_p0.5": 0.2}),
    ]
    (row,) = summarise({"trajectory": files})
    assert row["precision"] == [0.0, 0.5, 1.0]
    assert row["success_mean"] == pytest.approx([0.0, 30.0, 80.0])
    assert row["checkpoints"] == ["ckpt_a", "ckpt_b"]
    assert row["passes_50_at"] == pytest.approx(0.5 + 20 / 50 * 0.5)
    assert first_pass([(0.0, 10.0), (1.0, 40.0)]) is None and first_pass([(0.25, 60.0)]) == 0.25
    with pytest.raises(FileNotFoundError, match="no such eval.policy_ceiling"):
        summarise({"x": [tmp_path / "missing.json"]})


def test_success_curve_against_k_reads_only_oracle_cells_at_their_k(tmp_path):
    """scripts/success_curve.py --axis k: one checkpoint evaluated at several --k gives ViP (Oracle, k) against k
    (sweep and random cells left out), with the smallest k whose success passes 50%."""
    from scripts.success_curve import summarise

    paths = []
    for k, oracle in ((5, 0.2), (30, 0.4), (60, 0.8)):
        cells = [
            {"variant": 4, "task": "push_cup_forward", "condition": "oracle_k", "k": k, "success": oracle},
            {"variant": 4, "task": "push_cup_forward", "condition": "sweep_p0.5", "k": k, "success": 0.1},
            {"variant": 4, "task": "push_cup_forward", "condition": "random", "k": k, "success": 0.0},
        ]
        paths.append(tmp_path / f"k{k}.json")
        paths[-1].write_text(json.dumps({"runs": [{"checkpoint": "ckpt", "cells": cells}]}))
    (row,) = summarise({"windows": paths}, axis="k")
    assert row["k"] == [5.0, 30.0, 60.0] and "precision" not in row
    assert row["success_mean"] == pytest.approx([20.0, 40.0, 80.0])
    assert row["passes_50_at"] == pytest.approx(30 + 10 / 40 * 30)
