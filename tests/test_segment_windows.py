"""dataset_builders.build_segment_windows: each play segment s >= 1 with its reach as an episode, keyed on s alone."""

import json

import numpy as np
import pytest

from dataset_builders.build_play_dataset import OUTCOMES_FILE, load_episode_outcomes
from dataset_builders.build_play_dataset import main as build_play
from dataset_builders.build_segment_windows import (
    SEGMENT_STATE,
    main,
    read_play_episodes,
    segment_outcomes,
    segment_state,
)
from lerobot_vip.envs.tabletop.tasks import ENV_STATE_DIM

L = 20


@pytest.fixture(scope="module")
def play(tmp_path_factory, encoder_dir):
    out = tmp_path_factory.mktemp("windows") / "play"
    build_play(["--out", str(out), "--episodes", "2", "--workers", "1", "--image-size", "32", "--seed", "3",
                "--encoder", str(encoder_dir)])  # fmt: skip
    return out


@pytest.fixture(scope="module")
def windows(play):
    out = play.with_name("windows")
    main(["--play", str(play), "--out", str(out)])  # the encoder read from the play's meta/vip_embedding.json
    return out


def test_every_later_segment_becomes_a_window_of_its_reach_and_itself(play, windows):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/vip_tabletop_windows", root=windows)
    assert ds.meta.total_episodes == 4  # 2 play episodes x segments 1 and 2
    assert set(ds.meta.episodes["length"]) == {2 * L}
    assert SEGMENT_STATE in ds.meta.features
    source = dict(read_play_episodes(play))
    cut = dict(read_play_episodes(windows))  # (the same reader: image features decoded from their PNGs)
    labels = load_episode_outcomes(windows)["episodes"]
    for w, label in enumerate(labels):
        e, s = label["source_episode"], label["segment"]
        assert (e, s) == (w // 2, 1 + w % 2)
        frames = slice((s - 1) * L, (s + 1) * L)
        for column in ("observation.image", "observation.state", "action", "observation.environment_state"):
            np.testing.assert_array_equal(cut[w][column], source[e][column][frames])


def test_the_value_feature_is_the_segment_with_its_start_held_over_the_reach(play, windows):
    import pyarrow.parquet as pq

    table = pq.read_table(next(windows.glob("data/*/*.parquet")), columns=["episode_index", SEGMENT_STATE])
    value = np.stack(table.column(SEGMENT_STATE).to_numpy(zero_copy_only=False))
    episodes = table.column("episode_index").to_numpy()
    states = dict(read_play_episodes(play))[0]["observation.state"]
    second = value[episodes == 1]  # window of play episode 0, segment 2
    np.testing.assert_array_equal(second[:L], np.repeat(states[2 * L][None], L, axis=0))
    np.testing.assert_array_equal(second[L:], states[2 * L :])
    np.testing.assert_array_equal(segment_state(states, 2, L), second)


def test_the_key_is_the_embedding_of_the_segment_alone(play, windows, pixel_encoder):
    import pyarrow.parquet as pq

    table = pq.read_table(
        next(windows.glob("data/*/*.parquet")), columns=["episode_index", "observation.video_embedding"]
    )
    keys = np.stack(table.column("observation.video_embedding").to_numpy(zero_copy_only=False))
    episodes = table.column("episode_index").to_numpy()
    frames = dict(read_play_episodes(play))[1]["observation.image"]
    for w, s in ((2, 1), (3, 2)):  # play episode 1's windows
        expected = pixel_encoder.encode(frames[s * L : (s + 1) * L])
        np.testing.assert_allclose(keys[episodes == w], np.repeat(expected[None], 2 * L, axis=0), atol=1e-6)
    assert not np.allclose(keys[episodes == 2][0], keys[episodes == 3][0])


def test_labels_say_what_each_segment_did_from_its_own_start(windows):
    meta = json.loads((windows / OUTCOMES_FILE).read_text())
    assert meta["segment_length"] == L and "Evaluation-only" in meta["note"]
    states = np.zeros((60, ENV_STATE_DIM))
    states[:, 7] = 0.10  # the drawer open throughout ...
    states[30:, 7] = 0.01  # ... until segment 1 closes it
    states[45:, 1] = 0.04  # segment 2 pushes the mug 4 cm forward
    per_segment = segment_outcomes(states, L)
    assert [o["close_drawer"] for o in per_segment] == [False, True, False]  # closed already when 2 began
    assert [o["push_cup_forward"] for o in per_segment] == [False, False, True]
    assert (
        json.loads(json.dumps(per_segment)) == per_segment
    )  # plain bools: the labels file takes them as they are


def test_an_existing_output_is_refused_and_a_leftover_partial_is_rebuilt(play, windows, tmp_path):
    stamp = sorted(p.name for p in windows.rglob("*"))
    with pytest.raises(SystemExit, match="exists"):
        main(["--play", str(play), "--out", str(windows)])
    assert sorted(p.name for p in windows.rglob("*")) == stamp
    out = tmp_path / "again"
    (tmp_path / "again.partial").mkdir()
    (tmp_path / "again.partial" / "half_written").write_text("x")
    main(["--play", str(play), "--out", str(out)])
    assert not (tmp_path / "again.partial").exists() and (out / "meta/info.json").is_file()


def test_another_encoder_or_a_foreign_folder_is_refused(play, tmp_path):
    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    other = PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=8, num_frames=4, image_size=16, grid_size=4)
    )
    other_dir = other.save_pretrained(tmp_path / "other")
    with pytest.raises(Exception, match="not the one that embedded"):
        main(["--play", str(play), "--out", str(tmp_path / "w"), "--encoder", str(other_dir)])
    with pytest.raises(SystemExit, match="not a LeRobotDataset root"):
        main(["--play", str(tmp_path), "--out", str(tmp_path / "w2")])
    assert not (tmp_path / "w").exists() and not (tmp_path / "w2").exists()


def test_plan_lookahead_reads_the_segments_plan_against_the_hand(windows):
    """plan_lookahead on a window library (value_key = observation.segment_state): during the reach the point
    Delta frames ahead is the segment's start, and the hand is un-normalised with observation.state's own
    statistics, not the segment state's."""
    import torch
    from conftest import vip_config_for_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_vip.episode_values import OBS_EPISODE_VALUE
    from lerobot_vip.modeling_vip import ViPPolicy
    from lerobot_vip.processor_vip import make_vip_pre_post_processors

    ds = LeRobotDataset("local/vip_tabletop_windows", root=windows)
    config = vip_config_for_dataset(ds, value_key=SEGMENT_STATE, value_points=2 * L, plan_lookahead=(2,))
    policy = ViPPolicy(config, dataset_meta=ds.meta)
    state_stats = {
        k: torch.as_tensor(ds.meta.stats["observation.state"][k], dtype=torch.float32)
        for k in ("mean", "std")
    }
    torch.testing.assert_close(policy.model.plan_lookahead.state_mean, state_stats["mean"])
    assert not torch.allclose(
        torch.as_tensor(ds.meta.stats[SEGMENT_STATE]["mean"], dtype=torch.float32), state_stats["mean"]
    )
    pre, _ = make_vip_pre_post_processors(config, ds.meta.stats, dataset_meta=ds.meta)
    start = int(ds.meta.episodes["dataset_from_index"][1])
    samples = [
        ds[start + t] for t in range(2 * L)
    ]  # window 1 (play episode 0, segment 2), frames 0 .. 2L - 1
    batch = pre(torch.utils.data.default_collate(samples))
    frames = torch.arange(2 * L, dtype=torch.float32)[:, None]
    with torch.no_grad():
        out = policy.model.plan_lookahead(batch[OBS_EPISODE_VALUE], batch["observation.state"], frames)
    plan = torch.stack(
        [s[SEGMENT_STATE] for s in samples]
    )  # (2L, S): the segment's start held over the reach
    hand = torch.stack([s["observation.state"] for s in samples])
    ahead = plan[torch.clamp(torch.arange(2 * L) + 2, max=2 * L - 1)]
    torch.testing.assert_close(out, (ahead - hand) / state_stats["std"], rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(
        ahead[: L - 2], plan[L].expand(L - 2, -1)
    )  # the reach aims at the segment's start


def test_the_plan_spread_probe_reads_each_windows_segment_and_refuses_a_play_library(play, windows, capsys):
    """scripts/positive_plan_spread.py: a window's plan is its segment state after the reach; a play dataset (no
    segment state) is refused with the builder named."""
    from scripts.positive_plan_spread import main as spread
    from scripts.positive_plan_spread import segment_plans

    plans = segment_plans(windows)
    states = dict(read_play_episodes(play))[0]["observation.state"]
    assert sorted(plans) == [0, 1, 2, 3] and plans[1].shape == (L, states.shape[1])
    np.testing.assert_array_equal(plans[1], states[2 * L :])  # window 1: play episode 0's segment 2
    spread([str(windows), "--tasks", "close_drawer"])
    assert "close_drawer" in capsys.readouterr().out
    with pytest.raises(ValueError, match="build_segment_windows"):
        spread([str(play)])


def test_the_plan_tracking_probe_reads_the_windows_plans_and_aggregates_them_as_the_preprocessor_does(
    windows,
):
    """scripts/plan_tracking_probe.py: a window's plan is its whole segment state (reach held, then the segment),
    aggregated per number as the preprocessor aggregates values; the error is the hand minus the plan per step."""
    from scripts.plan_tracking_probe import aggregate_plan, tracking_errors, window_frames

    frames = window_frames(windows)
    assert sorted(frames) == [0, 1, 2, 3] and frames[1].shape == (2 * L, 3)
    np.testing.assert_array_equal(frames[1][:L], np.repeat(frames[1][L : L + 1], L, 0))  # the reach: held
    plans = np.array([[[0.0, 0.0, 1.0]], [[1.0, 10.0, 2.0]], [[5.0, 20.0, 9.0]]])  # (k = 3, 1 frame, x y z)
    np.testing.assert_allclose(aggregate_plan(plans, "mean", None), [[2.0, 10.0, 4.0]])
    np.testing.assert_allclose(
        aggregate_plan(plans, "median", (0,)), [[1.0, 10.0, 4.0]]
    )  # x: median, y z: mean
    np.testing.assert_allclose(aggregate_plan(plans, "median", (0, 1, 2, 3)), [[1.0, 10.0, 2.0]])
    with pytest.raises(ValueError, match="geometric_median"):
        aggregate_plan(plans, "geometric_median", None)
    hand = np.zeros((2, 3, 3))
    hand[:, 2, 0] = [0.01, 0.03]  # the hand 1 and 3 cm right of the plan at step 2
    errors = tracking_errors(hand, np.zeros((2, 3, 3)), {"end": 2})
    assert errors == {"end": [2.0, 0.0, 0.0]}


def test_the_tracking_picture_draws_each_result_and_refuses_what_it_cannot_draw(tmp_path):
    """scripts/plan_tracking_picture.py: one panel per probe result, centred on the task's object; an existing
    picture is not overwritten, and a result without its mean paths is refused."""
    import json

    from PIL import Image

    import scripts.plan_tracking_picture as tracking_picture
    from scripts.plan_tracking_picture import main as picture
    from scripts.plan_tracking_picture import object_xy

    assert object_xy("push_cup_forward", 4) == (0.06, 0.33)
    np.testing.assert_allclose(object_xy("turn_faucet_right", 1), (-0.22, 0.28))  # the lever's tip
    path = np.linspace([0.0, 0.2, 0.1], [0.06, 0.33, 0.05], 2 * L).tolist()
    row = {"success": 0.5, "hand_path_mean": path, "plan_path_mean": path}
    result = {"task": "push_cup_forward", "variant": 4, "k": 60, "value_aggregate": "mean",
              "steps": {"reach end": L}, "conditions": {"oracle_1": row, "oracle_k": row}}  # fmt: skip
    runs = [tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"]
    for run in runs:
        run.write_text(json.dumps(result))
    out = tmp_path / "tracking.png"
    picture([str(out), *map(str, runs)])
    panel, margin = tracking_picture.PANEL, tracking_picture.MARGIN
    assert Image.open(out).size == (
        2 * (panel + margin) + margin,
        2 * (panel + 2 * margin) + 2 * margin,
    )  # 2 x 2
    with pytest.raises(SystemExit, match="exists"):
        picture([str(out), str(runs[0])])
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({**result, "conditions": {"oracle_k": {"success": 0.5}}}))
    with pytest.raises(SystemExit, match="mean paths"):
        picture([str(tmp_path / "other.png"), str(bare)])


def test_the_window_key_probe_embeds_each_windows_segment_in_the_librarys_row_order(
    play, windows, encoder_dir, tmp_path
):
    """scripts/window_key_separability.py: with the encoder that built the library, its keys are the library's
    own (row by row); it writes the separability once and refuses to overwrite it."""
    import pyarrow.parquet as pq

    from lerobot_vip.encoders import load_video_encoder
    from scripts.window_key_separability import main as probe
    from scripts.window_key_separability import window_keys

    table = pq.read_table(
        next(windows.glob("data/*/*.parquet")), columns=["episode_index", "observation.video_embedding"]
    )
    episodes = table.column("episode_index").to_numpy()
    embeddings = np.stack(table.column("observation.video_embedding").to_numpy(zero_copy_only=False))
    stored = np.stack([embeddings[np.flatnonzero(episodes == w)[0]] for w in range(4)])  # (4, D)
    outcomes = load_episode_outcomes(windows)["episodes"]
    keys = window_keys(play, outcomes, load_video_encoder(str(encoder_dir)), L)
    np.testing.assert_allclose(keys, stored, atol=1e-6)
    with pytest.raises(SystemExit, match="not a window"):
        window_keys(
            play, outcomes[:2], load_video_encoder(str(encoder_dir)), L
        )  # play episode 1 is not in it
    with pytest.raises(SystemExit, match="build_segment_windows"):  # a play dataset given as the windows
        window_keys(play, load_episode_outcomes(play)["episodes"], load_video_encoder(str(encoder_dir)), L)
    out = tmp_path / "keys.json"
    args = ["--play", str(play), "--windows", str(windows), "--encoder", str(encoder_dir), "--k", "2"]
    probe([*args, "--json", str(out)])
    result = json.loads(out.read_text())
    assert result["library_size"] == 4 and result["k"] == 2
    assert set(result) >= {"close_drawer", "push_cup_forward", "turn_faucet_right", "mean_pairwise_cosine"}
    with pytest.raises(SystemExit, match="exists"):
        probe([*args, "--json", str(out)])
