"""LeRobot's ``lerobot-dataset-viz`` opens a ViP play dataset (issue 11, item 4): the episode is logged to a
Rerun recording (.rrd, no viewer spawned) that holds the camera, the action and the state for every frame."""

import shutil
import subprocess
import sys
from pathlib import Path


def test_lerobot_dataset_viz_saves_an_episode_of_our_dataset(tmp_path, tiny_dataset):
    import rerun as rr

    viz = Path(sys.executable).with_name("lerobot-dataset-viz")
    assert viz.exists() or shutil.which("lerobot-dataset-viz"), "lerobot-dataset-viz is not installed"
    cmd = [
        str(viz) if viz.exists() else "lerobot-dataset-viz",
        "--repo-id", tiny_dataset.repo_id, "--root", str(tiny_dataset.root), "--episode-index", "1",
        "--save", "1", "--output-dir", str(tmp_path), "--num-workers", "0",
    ]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    rrd = tmp_path / f"{tiny_dataset.repo_id.replace('/', '_')}_episode_1.rrd"
    assert rrd.is_file()
    recording = rr.dataframe.load_recording(str(rrd))
    entities = {c.entity_path for c in recording.schema().component_columns()}
    camera = tiny_dataset.meta.camera_keys[0]
    assert {f"/{camera}", "/action", "/state"} <= entities
    frames = recording.view(index="frame_index", contents="/**").select().read_all().num_rows
    episode = tiny_dataset.meta.episodes[1]
    assert frames == episode["dataset_to_index"] - episode["dataset_from_index"]
