"""Generated human videos (issue 4): outcome checks, determinism, splits, storage, and the SSv2 reader."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from dataset_builders.human_videos import outcomes, styles
from dataset_builders.human_videos.classes import CLASS_NAMES, CLASS_SPECS
from dataset_builders.human_videos.generate import ClipRequest, generate_clip, run_attempt
from dataset_builders.human_videos.splits import BuildConfig, plan_jobs
from lerobot_vip.human_video_dataset import (
    ROBOT_TASK_CLASSES,
    SSV2_CLASS_IDS,
    VideoDecodeError,
    canonical_class_name,
    load_human_videos,
    load_ssv2,
    push_to_hub,
)

SMALL = {"num_frames": 4, "size": 32}


# ---------------------------------------------------------------- generator


def test_classes_cover_the_robot_tasks_and_their_opposites():
    assert len(CLASS_NAMES) >= 12
    assert {
        "Closing something",
        "Moving something away from the camera",
        "Pushing something from left to right",
    } <= set(CLASS_NAMES)
    assert set(ROBOT_TASK_CLASSES.values()) <= set(CLASS_NAMES)
    assert [
        SSV2_CLASS_IDS[ROBOT_TASK_CLASSES[t]]
        for t in ("close_drawer", "push_cup_forward", "turn_faucet_right")
    ] == [
        5,
        41,
        93,
    ]
    assert (
        canonical_class_name("Moving something from left to right") == "Pushing something from left to right"
    )


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_outcome_check_holds_on_seeded_samples(name):
    """The accepted attempt, re-simulated, shows the labelled outcome in the physical state."""
    spec = CLASS_SPECS[name]
    clip = generate_clip(ClipRequest(name, seed=11, **SMALL))
    assert clip.frames.shape == (4, 32, 32, 3) and clip.frames.dtype == np.uint8
    staged, roll, out = run_attempt(
        spec, np.random.default_rng([11, clip.attempt]), ClipRequest(name, 11, **SMALL)
    )
    assert out.ok, out
    m = out.metrics
    if staged.target.kind == "free":
        disp = np.array(m["disp"])
        if spec.action == "push":
            assert m["along"] >= outcomes.PUSH_MIN
        elif spec.action == "lift":
            assert (
                disp[2] > outcomes.LIFT_MIN if not spec.params["pretend"] else abs(disp[2]) < outcomes.STILL
            )
        elif spec.params["depth"][0] < 0:
            assert not roll.touched and np.linalg.norm(disp[:2]) < outcomes.STILL
        else:
            assert roll.touched
    elif spec.action == "articulate":
        moved = abs(m["q_end"] - m["q_start"])
        assert moved < 0.05 if spec.params["pretend"] else moved > 0.04
        if spec.params["goal"] == "closed" and not spec.params["pretend"]:
            assert abs(m["q_end"]) < outcomes.HINGE_CLOSED
    else:  # a tap turned in the labelled direction
        assert (m["q_end"] - m["q_start"]) * staged.q_sign >= outcomes.TAP_TURN


def test_rejected_attempts_fail_their_check():
    """An attempt whose outcome contradicts the label is never kept: a pushed object checked as pretended."""
    name = "Moving something away from the camera"
    clip = generate_clip(ClipRequest(name, seed=3, **SMALL))
    staged, roll, _ = run_attempt(
        CLASS_SPECS[name], np.random.default_rng([3, clip.attempt]), ClipRequest(name, 3, **SMALL)
    )
    pretend = CLASS_SPECS["Pretending to pick something up"]
    assert not outcomes.check(pretend, staged.model, roll, staged.target, staged.distractors).ok


def test_same_seed_same_clip():
    a = generate_clip(ClipRequest("Opening something", seed=5, **SMALL))
    b = generate_clip(ClipRequest("Opening something", seed=5, **SMALL))
    c = generate_clip(ClipRequest("Opening something", seed=6, **SMALL))
    np.testing.assert_array_equal(a.frames, b.frames)
    assert a.params == b.params and a.style == b.style
    assert not np.array_equal(a.frames, c.frames)


@pytest.mark.parametrize("seed", [2, 7])
def test_actor_offset_turns_the_persons_directions_away_from_the_cameras(seed):
    """``actor_offset``: "away" is the person's, who stands turned up to ACTOR_OFFSET_MAX degrees from the camera,
    so the pushed object moves along the person's away direction, obliquely for the camera; off, the person's
    frame is the camera's and the clip records no offset."""
    import dataclasses

    from dataset_builders.human_videos.generate import ACTOR_OFFSET_MAX

    name = "Moving something away from the camera"
    request = ClipRequest(name, seed=seed, actor_offset=True, **SMALL)
    clip = generate_clip(request)
    offset = clip.params["actor_offset_deg"]
    assert abs(offset) <= ACTOR_OFFSET_MAX

    def heading(v) -> float:  # degrees of a table-plane direction, 0 = +y, as the camera's azimuth
        return float(np.degrees(np.arctan2(-v[0], v[1])))

    pushed = heading(clip.params["action"]["direction"])
    camera = float(np.degrees(clip.params["camera"]["azimuth"]))
    turned = (pushed - camera - offset + 180) % 360 - 180  # the push's direction in the person's frame
    assert abs(turned) <= 12.5  # the class's +-12 degree spread around the person's away
    plain = generate_clip(dataclasses.replace(request, actor_offset=False))
    assert "actor_offset_deg" not in plain.params
    along_camera = (heading(plain.params["action"]["direction"]) - float(np.degrees(plain.params["camera"]["azimuth"]))
                    + 180) % 360 - 180  # fmt: skip
    assert abs(along_camera) <= 12.5


def test_actor_offset_applies_to_the_training_clips_and_a_resume_of_an_older_build_compares_with_its_default(
    tmp_path,
):
    """The build flag reaches the wild train / validation clips only (prompts stay camera-aligned), and a
    build_config.json written before the field existed resumes as actor_offset=False."""
    from dataset_builders import build_human_videos as bhv
    from dataset_builders.human_videos.splits import Job

    config = BuildConfig(clips_per_class=1, val_clips_per_class=1, prompts_per_task=1, num_frames=4, size=32,
                         classes=("Moving something away from the camera",), workspace_prompts=False,
                         actor_offset=True)  # fmt: skip
    train = Job("k", "train", "Moving something away from the camera", 0, seed=3)
    prompt = Job(
        "p", "prompts_wild", "Moving something away from the camera", 0, seed=3, robot_task="push_cup_forward"
    )
    assert "actor_offset_deg" in bhv.make_clip(train, config).params
    assert "actor_offset_deg" not in bhv.make_clip(prompt, config).params

    # a share turns that share of the clips, each by a draw from its own seed (the same clips on every build)
    jobs = [Job(f"k{i}", "train", "Closing something", i, seed=i) for i in range(400)]
    half = [bhv.actor_offset_drawn(j, 0.5) for j in jobs]
    assert 0.4 < np.mean(half) < 0.6 and half == [bhv.actor_offset_drawn(j, 0.5) for j in jobs]
    assert all(bhv.actor_offset_drawn(j, 1.0) for j in jobs) and not any(
        bhv.actor_offset_drawn(j, 0.0) for j in jobs
    )
    with pytest.raises(ValueError, match="actor_offset"):
        BuildConfig(actor_offset=1.5)

    old = BuildConfig(workspace_prompts=False).to_dict()
    del old["actor_offset"]
    (tmp_path / "build_config.json").write_text(json.dumps(old))
    bhv.prepare_out(tmp_path, BuildConfig(workspace_prompts=False), resume=True)  # same settings: no exit
    with pytest.raises(SystemExit, match="actor_offset"):
        bhv.prepare_out(tmp_path, BuildConfig(workspace_prompts=False, actor_offset=0.5), resume=True)


@pytest.mark.parametrize("name", ["Closing something", "Moving something away from the camera"])
def test_family_distractors_come_from_the_other_task_families_and_must_stay_still(name):
    """``family_distractors``: 1-2 objects of task families other than the target's, from the split's shape
    variants, and an attempt in which one of their parts moved is rejected like a moved distractor."""
    import dataclasses

    from dataset_builders.human_videos.generate import FAMILY_GROUPS, _group_of

    request = ClipRequest(name, seed=4, family_distractors=True, **SMALL)
    clip = generate_clip(request)
    family = [d for d in clip.params["distractors"] if d["family"] != "distractor"]
    assert 1 <= len(family) <= 2
    target_group = _group_of(clip.params["family"])
    assert all(_group_of(d["family"]) != target_group for d in family)
    assert all(d["variant"] in styles.style_pool("train").variants[d["family"]] for d in family)
    assert not [d for d in generate_clip(dataclasses.replace(request, family_distractors=False)).params[
        "distractors"] if d["family"] in {f for g in FAMILY_GROUPS.values() for f in g}]  # fmt: skip

    staged, roll, _ = run_attempt(CLASS_SPECS[name], np.random.default_rng([4, clip.attempt]), request)
    facts = (staged.target, staged.distractors, staged.direction, staged.q_sign)
    assert outcomes.check(CLASS_SPECS[name], staged.model, roll, *facts).ok
    articulated = [d for d in staged.distractors if d.joint is not None and d.kind != "free"]
    if articulated:  # its drawer or tap handle nudged: the clip no longer shows one object changing
        nudged = dataclasses.replace(roll, qpos_end=roll.qpos_end.copy())
        nudged.qpos_end[staged.model.joint(articulated[0].joint).qposadr[0]] += 0.05
        result = outcomes.check(CLASS_SPECS[name], staged.model, nudged, *facts)
        assert not result.ok and result.reason == "distractor_moved"


def test_frames_change_during_a_clip():
    clip = generate_clip(ClipRequest("Pushing something from left to right", seed=2, **SMALL))
    assert np.abs(clip.frames[-1].astype(int) - clip.frames[0].astype(int)).mean() > 1.0


def test_split_style_pools_are_disjoint():
    train, wild = styles.style_pool("train"), styles.style_pool("prompts_wild")
    for f in (
        "table_textures",
        "wall_textures",
        "hue_bins",
        "hand_looks",
        "sleeves",
        "azimuth_bins",
        "elevation_bins",
    ):
        assert (
            train.__dict__[f] and wild.__dict__[f] and not set(train.__dict__[f]) & set(wild.__dict__[f])
        ), f
    for family in styles.OBJECT_VARIANTS:
        assert not set(train.variants[family]) & set(wild.variants[family])
    rng = np.random.default_rng(0)
    keys = {
        s: {styles.sample_style(rng, s, "movable")["key"] for _ in range(300)} for s in styles.WILD_SPLITS
    }
    assert not keys["train"] & keys["validation"] and not keys["train"] & keys["prompts_wild"]
    assert not keys["validation"] & keys["prompts_wild"]


def test_job_plan_has_prompts_for_every_robot_task():
    jobs = plan_jobs(BuildConfig(clips_per_class=2, val_clips_per_class=1, prompts_per_task=3))
    assert len({j.key for j in jobs}) == len(jobs) and len({j.seed for j in jobs}) == len(jobs)
    for tier in ("prompts_wild", "prompts_workspace"):
        for task in ROBOT_TASK_CLASSES:
            assert sum(j.split == tier and j.robot_task == task for j in jobs) == 3
    assert plan_jobs(BuildConfig(clips_per_class=2)) == plan_jobs(BuildConfig(clips_per_class=2))


def test_workspace_prompts_can_be_filmed_in_one_variant():
    """The demo films its in-workspace prompts in the variant it evaluates (its scene and camera)."""
    from dataset_builders.human_videos.workspace import job_variant

    jobs = plan_jobs(BuildConfig(clips_per_class=1, prompts_per_task=4, workspace_variant=3))
    workspace = [j for j in jobs if j.split == "prompts_workspace"]
    assert workspace and {job_variant(j) for j in workspace} == {3}
    cycled = [
        j
        for j in plan_jobs(BuildConfig(clips_per_class=1, prompts_per_task=4))
        if j.split == "prompts_workspace"
    ]
    assert {job_variant(j) for j in cycled} == {1, 2, 3, 4}
    with pytest.raises(ValueError, match="workspace_variant=5"):
        BuildConfig(workspace_variant=5)


# ---------------------------------------------------------------- builder and reader


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    from dataset_builders.build_human_videos import main

    out = tmp_path_factory.mktemp("hv") / "ds"
    args = [
        "--out",
        str(out),
        "--clips-per-class",
        "1",
        "--val-clips-per-class",
        "1",
        "--prompts-per-task",
        "1",
        "--num-frames",
        "4",
        "--size",
        "32",
        "--workers",
        "2",
        "--no-workspace-prompts",
    ]
    assert main(args) == 0
    return out


def test_agent_agnostic_build_records_it_and_draws_no_hand(built, tmp_path):
    from dataset_builders.build_human_videos import main
    from lerobot_vip.human_video_dataset import read_dataset_info

    args = ["--clips-per-class", "1", "--val-clips-per-class", "1", "--prompts-per-task", "1", "--num-frames", "4",
            "--size", "32", "--workers", "1", "--no-workspace-prompts", "--classes", "Pretending to poke something"]  # fmt: skip
    assert main(["--out", str(tmp_path / "aa"), *args, "--agent-agnostic"]) == 0
    assert read_dataset_info(tmp_path / "aa")["agent_agnostic"] is True
    assert read_dataset_info(built)["agent_agnostic"] is False
    clip = next(iter(load_human_videos(tmp_path / "aa", split="train")))
    frames = clip["frames"].astype(int)
    assert np.abs(frames[1:] - frames[:-1]).mean() < 0.1  # a pretend action without the hand: nothing moves


def test_built_dataset_loads_with_aligned_labels(built):
    train = load_human_videos(built, split="train")
    assert len(train) == len(CLASS_NAMES) and train.classes == list(CLASS_NAMES)
    for item in train:
        assert item["frames"].shape == (4, 32, 32, 3) and item["frames"].dtype == np.uint8
        assert train.classes[item["label"]] == item["class_name"]
        assert SSV2_CLASS_IDS[item["class_name"]] == item["ssv2_id"]
        assert item["params"]["size"] == 32 and item["outcome"]["reason"] == "ok"
    sub = load_human_videos(
        built, split="train", classes=["Pushing something from right to left", "Closing something"]
    )
    assert sub.classes == ["Pushing something from right to left", "Closing something"]
    assert sorted(sub[i]["class_name"] for i in range(len(sub))) == sorted(sub.classes)
    assert [sub[i]["label"] for i in range(len(sub))] == [
        sub.classes.index(sub[i]["class_name"]) for i in range(len(sub))
    ]
    with pytest.raises(ValueError, match="no split"):
        load_human_videos(built, split="prompts_workspace")


def test_built_splits_never_share_a_style(built):
    records = {s: list(load_human_videos(built, split=s)) for s in ("train", "validation", "prompts_wild")}
    keys = {s: {r["style"]["key"] for r in rs} for s, rs in records.items()}
    assert (
        not keys["train"] & keys["validation"]
        and not (keys["train"] | keys["validation"]) & keys["prompts_wild"]
    )
    for factor in (
        "table_texture",
        "wall_texture",
        "hue_bin",
        "hand_look",
        "sleeve",
        "azimuth_bin",
        "elevation_bin",
    ):
        seen = {r["style"][factor] for s in ("train", "validation") for r in records[s]}
        assert not seen & {r["style"][factor] for r in records["prompts_wild"]}, factor
    prompts = records["prompts_wild"]
    assert {r["robot_task"] for r in prompts} == set(ROBOT_TASK_CLASSES)
    assert all(ROBOT_TASK_CLASSES[r["robot_task"]] == r["class_name"] for r in prompts)
    info = json.loads((built / "human_videos.json").read_text())
    assert info["workspace_in_training"] is False and set(info["outcome_checks"]) == set(CLASS_NAMES)


def test_builder_never_overwrites_and_resumes(built, tmp_path):
    from dataset_builders.build_human_videos import main
    from dataset_builders.human_videos import writer

    small = [
        "--clips-per-class",
        "1",
        "--val-clips-per-class",
        "1",
        "--prompts-per-task",
        "1",
        "--num-frames",
        "4",
        "--size",
        "32",
        "--workers",
        "1",
        "--no-workspace-prompts",
        "--classes",
        "Closing something",
        "Opening something",
    ]
    with pytest.raises(SystemExit):
        main(["--out", str(built), *small])  # exists: refuses without --resume
    with pytest.raises(SystemExit):
        main(["--out", str(built), "--resume", *small])  # other settings: refuses
    out = tmp_path / "resumed"
    # a killed build: the config written, one clip staged, one temporary file of a clip in progress
    from dataset_builders.build_human_videos import config_from_args, parse_args, prepare_out

    config = config_from_args(parse_args(["--out", str(out), *small]))
    prepare_out(out, config, resume=False)
    jobs = plan_jobs(config)
    first = generate_clip(
        ClipRequest(jobs[0].class_name, jobs[0].seed, jobs[0].split, 4, 32, jobs[0].robot_task)
    )
    writer.stage_clip(out, jobs[0], first)
    partial = writer.staged_path(out, jobs[1]).with_suffix(".npz.tmp1")
    partial.write_bytes(b"half a clip")
    assert main(["--out", str(out), "--resume", *small]) == 0
    assert not partial.exists()
    ds = load_human_videos(out, split="train")
    np.testing.assert_array_equal(ds[0]["frames"], first.frames)
    assert main(["--out", str(out), "--resume", *small]) == 0  # complete: nothing to do


def test_push_to_hub_uploads_the_folder(built, monkeypatch):
    calls = {}

    class FakeApi:
        def __init__(self, token=None):
            pass

        def create_repo(self, repo_id, **kw):
            calls["create"] = (repo_id, kw)

        def upload_folder(self, **kw):
            calls["upload"] = kw

    import huggingface_hub

    monkeypatch.setattr(huggingface_hub, "HfApi", FakeApi)
    url = push_to_hub(built, "someone/human-videos")
    assert url.endswith("datasets/someone/human-videos")
    assert calls["create"][1]["repo_type"] == "dataset" and calls["upload"]["folder_path"] == str(built)
    assert "data/*" in calls["upload"]["allow_patterns"]


# ---------------------------------------------------------------- real SSv2 layout


def _write_webm(path: Path, value: int, n: int = 6, size: int = 32) -> None:
    import av

    with av.open(str(path), "w", format="webm") as out:
        stream = out.add_stream("libvpx", rate=12)
        stream.width = stream.height = size
        stream.pix_fmt = "yuv420p"
        for _ in range(n):
            frame = av.VideoFrame.from_ndarray(np.full((size, size, 3), value, np.uint8), format="rgb24")
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)


@pytest.fixture
def ssv2_root(tmp_path) -> Path:
    """A tiny SSv2 download: 3 good videos whose grey level encodes their class, one missing video, one
    record with an unknown template, one corrupt file and one record of a class nobody asks for."""
    root = tmp_path / "ssv2"
    (root / "labels").mkdir(parents=True)
    vids = root / "20bn-something-something-v2"
    vids.mkdir()
    labels = {
        "Closing something": "5",
        "Opening something": "46",
        "Pushing something from left to right": "93",
    }
    (root / "labels" / "labels.json").write_text(json.dumps(labels))
    grey = {
        "Closing [something]": 40,
        "Opening [something]": 140,
        "Pushing [something] from left to right": 220,
    }
    records = [
        ("101", "Closing [something]"),
        ("102", "Opening [something]"),
        ("103", "Closing [something]"),
        ("104", "Opening [something]"),
        ("105", "Juggling [something]"),
        ("106", "Closing [something]"),
        ("107", "Pushing [something] from left to right"),
    ]
    for vid, template in records:
        if vid not in ("104", "106"):
            if template in grey:
                _write_webm(vids / f"{vid}.webm", grey[template])
    (vids / "106.webm").write_bytes(b"\x1a\x45\xdf\xa3 this is not a video")
    split = [
        {"id": v, "label": t.replace("[", "").replace("]", ""), "template": t, "placeholders": ["x"]}
        for v, t in records
    ]
    (root / "labels" / "train.json").write_text(json.dumps(split))
    (root / "labels" / "validation.json").write_text(json.dumps(split[:2]))
    return root


def test_ssv2_reader_skips_bad_records_with_counted_warnings(ssv2_root):
    with pytest.warns(UserWarning, match="skipped 2 records"):
        ds = load_ssv2(ssv2_root, classes=["Closing something", "Opening something"], split="train")
    assert ds.skipped == {"missing_video": 1, "unknown_label": 1}
    assert ds.skipped_ids == {"missing_video": ["104"], "unknown_label": ["105"]}
    assert [r["video_id"] for r in ds.records] == ["101", "102", "103", "106"]  # 107: class not asked for
    with pytest.warns(UserWarning, match="corrupt video 106"):
        items = list(ds)
    assert [i["video_id"] for i in items] == ["101", "102", "103"] and ds.skipped["corrupt_video"] == 1
    for item in items:  # frames and labels from the same record: the grey level encodes the class
        assert item["frames"].dtype == np.uint8 and item["frames"].ndim == 4 and item["frames"].shape[-1] == 3
        expected = {"Closing something": 40, "Opening something": 140}[ds.classes[item["label"]]]
        assert abs(float(item["frames"].mean()) - expected) < 12
    assert ds[3]["video_id"] == "101"  # the corrupt item is replaced by the next decodable one, label and all


def test_ssv2_reader_raise_mode_and_options(ssv2_root):
    with pytest.raises(ValueError, match="105"):
        load_ssv2(ssv2_root, classes=["Closing something"], split="train", on_error="raise")
    with pytest.raises(ValueError, match="not in"):
        load_ssv2(ssv2_root, classes=["Folding something"], split="validation")
    ds = load_ssv2(
        ssv2_root,
        classes=["Moving something from left to right"],
        split="validation",
        on_error="raise",
        num_frames=3,
        size=(16, 24),
    )
    assert len(ds) == 0 and ds.classes == ["Pushing something from left to right"]
    ds = load_ssv2(
        ssv2_root,
        classes=["Opening something", "Closing something"],
        split="validation",
        on_error="raise",
        num_frames=3,
        size=(16, 24),
    )
    assert [ds[i]["label"] for i in range(2)] == [1, 0] and ds[0]["frames"].shape == (3, 16, 24, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        strict = load_ssv2(ssv2_root, classes=["Closing something"], split="train", on_error="skip")
    strict.on_error = "raise"
    with pytest.raises(VideoDecodeError, match="106"):
        list(strict)
