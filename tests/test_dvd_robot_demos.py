"""The paper's Table I setting: the DVD-style similarity trained on human videos plus labelled robot demos
(lerobot_vip/encoders/train_dvd_robot_demos.py). Not zero-shot, and recorded as such."""

import json

import numpy as np
import pytest


@pytest.fixture(scope="module")
def human_and_demos(tmp_path_factory, pixel_encoder):
    from dataset_builders.build_human_videos import main as build_human
    from dataset_builders.build_play_dataset import main as build_play

    root = tmp_path_factory.mktemp("table1")
    human = root / "human"
    assert build_human(["--out", str(human), "--clips-per-class", "1", "--val-clips-per-class", "1",
                        "--prompts-per-task", "1", "--num-frames", "6", "--size", "32", "--workers", "1",
                        "--no-workspace-prompts"]) == 0  # fmt: skip
    demos = root / "expert_close_drawer"
    build_play(["--out", str(demos), "--episodes", "2", "--workers", "1", "--image-size", "32",
                "--behaviour", "expert:close_drawer"])  # fmt: skip
    encoders = root / "encoders"
    pixel_encoder.save_pretrained(encoders / "backbone_cosine")
    return human, demos, encoders


def test_robot_demos_are_labelled_with_their_tasks_human_class(human_and_demos, pixel_encoder):
    from lerobot_vip.encoders.human_clips import load_human_split, merge_clips
    from lerobot_vip.encoders.train_dvd_robot_demos import robot_demo_clips

    human_dir, demos, _ = human_and_demos
    human = load_human_split(str(human_dir), "train", pixel_encoder, progress=False)
    robot, sources = robot_demo_clips([(demos, "close_drawer")], pixel_encoder)
    both = merge_clips(human, robot)
    closing = next(i for i, n in human.class_names.items() if n == "Closing something")
    assert len(robot) == 2 and sources[0]["episodes"] == 2
    assert (
        both.labels[len(human) :] == closing
    ).all()  # a robot demo of close_drawer pairs with human "Closing"


def test_the_output_is_a_dvd_path_that_says_it_is_not_zero_shot(tmp_path, human_and_demos):
    from lerobot_vip.encoders import load_video_encoder
    from lerobot_vip.encoders.train_dvd_robot_demos import main

    human, demos, encoders = human_and_demos
    out = tmp_path / "dvd_seen"
    argv = ["--encoders", str(encoders), "--human-videos", str(human), "--robot-demos", f"{demos}:close_drawer",
            "--output-dir", str(out), "--setting", "seen_robot_demos", "--steps", "20", "--no-progress"]  # fmt: skip
    metrics = main(argv)
    assert (out / "dvd").is_dir() and not out.with_name("dvd_seen.partial").exists()
    assert metrics["zero_shot"] is False and metrics["robot_demo_clips"] == 2
    assert json.loads((out / "metrics.json").read_text())["setting"] == "seen_robot_demos"
    same = (
        load_video_encoder(out / "backbone_cosine").fingerprint()
        == load_video_encoder(encoders / "backbone_cosine").fingerprint()
    )
    assert same  # the policy's saved library features stay valid with this --policy.dvd_path
    with pytest.raises(FileExistsError, match="already exists"):
        main(argv)
    with pytest.raises(SystemExit):
        main([*argv[:5], f"{demos}:fold_laundry", "--output-dir", str(tmp_path / "x")])
    with pytest.raises(FileNotFoundError, match="not a LeRobotDataset folder"):
        main(
            [
                *argv[:5],
                f"{tmp_path / 'missing'}:close_drawer",
                "--output-dir",
                str(tmp_path / "y"),
                "--no-progress",
            ]
        )
    assert np.isfinite(metrics["dvd_final_pair_accuracy"])
