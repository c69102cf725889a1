"""dataset_builders.build_play_dataset: TableTop play episodes -> LeRobotDataset, resumable, label-free."""

import argparse
import json

import numpy as np
import pytest

from dataset_builders.build_play_dataset import OUTCOMES_FILE, load_episode_outcomes, main

ARGS = ["--episodes", "3", "--workers", "1", "--image-size", "32", "--seed", "5"]


@pytest.fixture(scope="module")
def built(tmp_path_factory, encoder_dir):
    out = tmp_path_factory.mktemp("play") / "play"
    main(["--out", str(out), *ARGS, "--encoder", str(encoder_dir)])
    return out


def test_dataset_has_lerobot_layout_embedding_and_no_task_labels(built):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/vip_tabletop_play", root=built)
    assert ds.meta.total_episodes == 3 and ds.meta.total_frames == 3 * 60
    assert {
        "observation.image",
        "observation.state",
        "observation.environment_state",
        "action",
        "observation.video_embedding",
    } <= set(ds.meta.features)
    assert set(ds.meta.tasks.index) == {"random play"}  # one constant string: no task label per episode
    item = ds[0]
    assert item["observation.image"].shape == (3, 32, 32)


def test_embedding_matches_embedding_the_stored_frames(built, pixel_encoder):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dataset_builders.embed_dataset import episode_frames
    from lerobot_vip.embedding_library import EmbeddingLibrary

    ds = LeRobotDataset("local/vip_tabletop_play", root=built)
    library = EmbeddingLibrary.from_dataset_root(built, "observation.video_embedding")
    frames = episode_frames(ds, 1, "observation.image", pixel_encoder.config.num_frames)
    np.testing.assert_allclose(library.embeddings[1].numpy(), pixel_encoder.encode(frames), atol=1e-6)


def test_outcomes_are_written_beside_the_data(built):
    outcomes = load_episode_outcomes(built)
    assert [o["seed"] for o in outcomes["episodes"]] == [5, 6, 7]
    assert set(outcomes["base_rates"]) >= {"close_drawer", "push_cup_forward", "turn_faucet_right"}
    assert (built / OUTCOMES_FILE).is_file()


def test_same_seed_same_episode(tmp_path):
    main(["--out", str(tmp_path / "a"), *ARGS, "--keep-staging"])
    a = np.load(tmp_path / "a.staging" / "episode_000001.npz")
    main(["--out", str(tmp_path / "b"), *ARGS, "--keep-staging"])
    b = np.load(tmp_path / "b.staging" / "episode_000001.npz")
    np.testing.assert_array_equal(a["frames"], b["frames"])
    np.testing.assert_array_equal(a["actions"], b["actions"])


def test_killed_build_resumes_and_existing_output_is_kept(tmp_path, monkeypatch):
    import dataset_builders.build_play_dataset as builder

    out = tmp_path / "play"
    real = builder.assemble_dataset
    monkeypatch.setattr(builder, "assemble_dataset", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        main(["--out", str(out), *ARGS])
    staged = sorted((tmp_path / "play.staging").glob("episode_*.npz"))
    assert len(staged) == 3
    staged[0].unlink()  # as if killed before the first episode finished
    mtimes = {p.name: p.stat().st_mtime_ns for p in staged[1:]}
    monkeypatch.setattr(builder, "assemble_dataset", real)
    main(["--out", str(out), *ARGS, "--keep-staging"])
    assert out.is_dir() and len(load_episode_outcomes(out)["episodes"]) == 3
    # the surviving episodes were reused as they were; only the lost one was generated again
    assert {p.name: p.stat().st_mtime_ns for p in staged[1:]} == mtimes
    assert staged[0].is_file()
    with pytest.raises(FileExistsError, match="already exists"):
        main(["--out", str(out), *ARGS])


def test_resume_with_other_settings_is_refused(tmp_path):
    staging = tmp_path / "play.staging"
    staging.mkdir()
    (staging / "build_args.json").write_text(json.dumps({"variant": 2}))
    with pytest.raises(ValueError, match="other settings"):
        main(["--out", str(tmp_path / "play"), *ARGS])


def test_bad_behaviour_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="expert:<task>"):
        main(["--out", str(tmp_path / "x"), *ARGS, "--behaviour", "teleop"])


def test_writers_build_the_same_dataset(tmp_path, encoder_dir):
    """The same staged episodes written three ways give the same frames, embeddings, indices, statistics and
    outcomes: LeRobot's recording writer in one process, in two contiguous shards merged with LeRobot's
    aggregate_datasets (--writer lerobot --workers 2), and the direct writer (the default)."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dataset_builders.build_play_dataset import assemble_dataset, stage_episodes

    args = argparse.Namespace(
        variant=1, episodes=16, seed=7, image_size=32, behaviour="random", workers=1, repo_id="local/play",
        encoder=str(encoder_dir), videos=False, writer="lerobot",
    )  # fmt: skip
    staging = tmp_path / "play.staging"
    stage_episodes(args, staging)
    one = assemble_dataset(args, staging, tmp_path / "one")
    args.workers = 2
    two = assemble_dataset(args, staging, tmp_path / "two")
    args.writer = "direct"
    direct = assemble_dataset(args, staging, tmp_path / "direct")
    assert one["episodes"] == two["episodes"] == direct["episodes"]
    assert not (tmp_path / "two.assembling.shards").exists()
    a, b, c = (LeRobotDataset("local/play", root=tmp_path / name) for name in ("one", "two", "direct"))
    assert (a.num_episodes, len(a)) == (b.num_episodes, len(b)) == (c.num_episodes, len(c)) == (16, 16 * 60)
    for i in (0, 479, 480, 959):  # both sides of the shard boundary
        x, y, z = a[i], b[i], c[i]
        for key in ("observation.image", "observation.state", "action", "observation.video_embedding",
                    "episode_index", "frame_index", "index"):  # fmt: skip
            assert torch.equal(x[key], y[key]) and torch.equal(x[key], z[key]), (i, key)
    for feature, stats in a.meta.stats.items():
        for name, value in stats.items():
            np.testing.assert_array_equal(c.meta.stats[feature][name], value, err_msg=f"{feature} {name}")
    assert (tmp_path / "direct" / "meta" / "vip_embedding.json").read_text() == (
        tmp_path / "one" / "meta" / "vip_embedding.json"
    ).read_text()


def test_build_writing_while_simulating_resumes_after_a_kill(tmp_path, monkeypatch):
    """--workers 2 with the direct writer writes while the workers simulate; killed while writing, the rerun
    keeps what was staged and gives the dataset a one-worker build of the same seeds gives."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dataset_builders.direct_episode_writer import DirectEpisodeWriter

    args = ["--episodes", "6", "--image-size", "32", "--seed", "11"]
    real = DirectEpisodeWriter.add_episode
    written = []

    def killed_at_the_third(self, columns, task):
        if len(written) == 2:
            raise KeyboardInterrupt
        written.append(task)
        real(self, columns, task)

    monkeypatch.setattr(DirectEpisodeWriter, "add_episode", killed_at_the_third)
    with pytest.raises(KeyboardInterrupt):
        main(["--out", str(tmp_path / "play"), *args, "--workers", "2"])
    assert not (tmp_path / "play").exists()
    staged = sorted((tmp_path / "play.staging").glob("episode_*.npz"))
    assert len(staged) >= 3  # the writer was at the third episode, so at least three were staged
    mtimes = {p.name: p.stat().st_mtime_ns for p in staged}
    monkeypatch.setattr(DirectEpisodeWriter, "add_episode", real)
    main(["--out", str(tmp_path / "play"), *args, "--workers", "2", "--keep-staging"])
    assert {p.name: p.stat().st_mtime_ns for p in staged} == mtimes  # reused, not simulated again
    main(["--out", str(tmp_path / "sequential"), *args, "--workers", "1"])
    a, b = (
        LeRobotDataset("local/vip_tabletop_play", root=tmp_path / name) for name in ("play", "sequential")
    )
    assert (a.num_episodes, len(a)) == (b.num_episodes, len(b)) == (6, 6 * 60)
    for i in range(0, len(a), 37):
        assert torch.equal(a[i]["observation.image"], b[i]["observation.image"]), i
        assert torch.equal(a[i]["action"], b[i]["action"]), i
    assert (
        load_episode_outcomes(tmp_path / "play")["episodes"]
        == load_episode_outcomes(tmp_path / "sequential")["episodes"]
    )


def test_the_writer_learns_of_a_failed_or_finished_simulation(tmp_path):
    """BackgroundSimulation.wait: a staged episode returns at once; a simulation that failed is raised with its
    cause; one that ended without the episode names the missing file (the writer never waits forever)."""
    import threading

    from dataset_builders.build_play_dataset import BackgroundSimulation

    staged = tmp_path / "episode_000000.npz"
    staged.write_bytes(b"")
    simulation = BackgroundSimulation(argparse.Namespace(workers=2), todo=[])
    simulation.thread = threading.Thread(target=lambda: None)
    simulation.thread.start()
    simulation.thread.join()
    simulation.wait(staged)
    with pytest.raises(FileNotFoundError, match="episode_000001.npz' was never staged"):
        simulation.wait(tmp_path / "episode_000001.npz")
    simulation.error = OSError("EGL context lost")
    with pytest.raises(RuntimeError, match="stopped before staging 'episode_000001.npz'") as raised:
        simulation.wait(tmp_path / "episode_000001.npz")
    assert isinstance(raised.value.__cause__, OSError)


def test_videos_need_lerobots_writer(tmp_path):
    with pytest.raises(SystemExit):
        main(["--out", str(tmp_path / "v"), *ARGS, "--videos", "--writer", "direct"])


def test_agent_agnostic_build_is_the_same_episodes_without_the_robot(tmp_path):
    from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

    main(["--out", str(tmp_path / "a"), *ARGS, "--keep-staging"])
    main(["--out", str(tmp_path / "aa"), *ARGS, "--keep-staging", "--agent-agnostic"])
    normal = np.load(tmp_path / "a.staging" / "episode_000001.npz")
    agnostic = np.load(tmp_path / "aa.staging" / "episode_000001.npz")
    for key in ("actions", "agent_pos", "environment_state"):  # the same episode
        np.testing.assert_array_equal(normal[key], agnostic[key])
    assert not np.array_equal(normal["frames"], agnostic["frames"])
    env = TableTopEnv(image_size=(32, 32))
    try:
        env.reset(seed=6)  # episode 1 of --seed 5: its first frame, rendered without the robot
        np.testing.assert_array_equal(agnostic["frames"][0], env.render_agent_agnostic())
    finally:
        env.close()
    assert load_episode_outcomes(tmp_path / "aa")["agent_agnostic"] is True
    assert load_episode_outcomes(tmp_path / "a")["agent_agnostic"] is False


def test_a_one_worker_build_exits_without_egl_teardown_noise(tmp_path):
    """The in-process env closes its renderer: no 'Exception ignored' tracebacks at interpreter exit."""
    import subprocess
    import sys

    from conftest import SUBPROCESS_ENV

    cmd = [sys.executable, "-m", "dataset_builders.build_play_dataset", "--out", str(tmp_path / "play"),
           "--episodes", "1", "--workers", "1", "--image-size", "24"]  # fmt: skip
    result = subprocess.run(cmd, capture_output=True, text=True, env=SUBPROCESS_ENV, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Exception ignored" not in result.stderr, result.stderr[-2000:]
