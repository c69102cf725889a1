"""Artifacts that travel (issue 11, item 4): a dataset records which encoder embedded it, training and
retrieval refuse another encoder, and a checkpoint carries its encoder, so it runs where the training
machine's encoder path does not exist."""

import logging
import shutil
from pathlib import Path

import pytest
import torch

from dataset_builders.embed_dataset import embed_dataset
from lerobot_vip.checkpoint_encoder import BUNDLED_ENCODER_DIR
from lerobot_vip.embedding_provenance import EncoderMismatchError, read_embedding_record


@pytest.fixture(scope="module")
def embedded(tmp_path_factory, pixel_encoder, dataset_builder, encoder_dir):
    """The tiny dataset, embedded by embed_dataset (so it carries meta/vip_embedding.json)."""
    root = tmp_path_factory.mktemp("hub")
    plain = dataset_builder(root / "plain", pixel_encoder, n_episodes=4, length=8, with_embedding=False)
    return embed_dataset(
        plain, pixel_encoder, "observation.image", root / "embedded", encoder_source=str(encoder_dir)
    )


@pytest.fixture(scope="module")
def other_encoder_dir(tmp_path_factory):
    from conftest import EMBED_DIM

    from lerobot_vip.encoders import PixelStatsEncoder, PixelStatsEncoderConfig

    other = PixelStatsEncoder(
        PixelStatsEncoderConfig(embedding_dim=EMBED_DIM, num_frames=6, image_size=16, grid_size=2)
    )
    return other.save_pretrained(tmp_path_factory.mktemp("other") / "encoder")


def test_an_embedded_dataset_records_its_encoder(embedded, pixel_encoder, encoder_dir):
    record = read_embedding_record(embedded.root)
    assert record["encoder"]["fingerprint"] == pixel_encoder.fingerprint()
    assert record["encoder"]["source"] == str(encoder_dir)
    assert (
        record["embedding_dim"] == pixel_encoder.embedding_dim and record["camera_key"] == "observation.image"
    )


def test_training_with_another_encoder_is_refused(embedded, other_encoder_dir, encoder_dir):
    from conftest import vip_config_for_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from lerobot_vip.processor_vip import ViPPromptRetrievalStep, make_vip_pre_post_processors

    meta = LeRobotDatasetMetadata(embedded.repo_id, root=embedded.root)
    with pytest.raises(EncoderMismatchError, match="is not the one that embedded the dataset"):
        make_vip_pre_post_processors(
            vip_config_for_dataset(embedded, encoder_path=str(other_encoder_dir)), dataset_meta=meta
        )
    pre, _ = make_vip_pre_post_processors(
        vip_config_for_dataset(embedded, encoder_path=str(encoder_dir)), dataset_meta=meta
    )
    step = next(s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep))
    assert step.library_encoder == read_embedding_record(embedded.root)["encoder"]["fingerprint"]
    # The fingerprint travels with the processor state: prompts encoded by another encoder are refused too.
    reloaded = ViPPromptRetrievalStep(embedding_dim=step.embedding_dim, knn_k="2", use_policy_settings=False)
    reloaded.load_state_dict(step.state_dict())
    with pytest.raises(EncoderMismatchError, match="this policy's embedding library"):
        reloaded._get_encoder(str(other_encoder_dir))


def test_a_checkpoint_carries_its_encoder_and_runs_without_the_training_path(
    tmp_path, embedded, pixel_encoder, encoder_dir, prompt_dir
):
    from conftest import train_tiny_vip
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    encoder_copy = pixel_encoder.save_pretrained(tmp_path / "training_machine_encoder")
    checkpoint = train_tiny_vip(embedded.repo_id, embedded.root, encoder_copy, tmp_path / "train", steps=2)
    bundled = checkpoint / BUNDLED_ENCODER_DIR
    assert (bundled / "config.json").is_file()
    shutil.rmtree(encoder_copy)  # the training machine's path is gone, as on a fresh machine

    config = PreTrainedConfig.from_pretrained(checkpoint)
    config.pretrained_path = checkpoint
    config.prompt_video = str(prompt_dir / "right.npy")
    policy = get_policy_class("vip").from_pretrained(checkpoint, config=config)
    pre, _ = make_pre_post_processors(config, pretrained_path=str(checkpoint))
    obs = {
        "observation.image": torch.rand(1, 3, 24, 24),
        "observation.state": torch.zeros(1, 4),
        "observation.environment_state": torch.zeros(1, 3),
    }
    batch = pre(obs)  # encodes the prompt with the bundled copy: the original path no longer exists
    assert batch["observation.video_embedding"].shape == (1, pixel_encoder.embedding_dim)
    assert torch.isfinite(policy.select_action(batch)).all()
    assert policy.config.encoder_path == str(encoder_copy)  # the config still says where it came from


def test_later_checkpoints_keep_the_encoder_out_of_the_policy_weights(tmp_path, embedded, encoder_dir):
    """Every checkpoint after the first once carried f_theta's weights inside model.safetensors too (the
    bundling cache was a registered submodule), and loading them warned of unexpected keys."""
    from conftest import train_tiny_vip
    from lerobot.policies.factory import get_policy_class
    from safetensors import safe_open

    checkpoint = train_tiny_vip(embedded.repo_id, embedded.root, encoder_dir, tmp_path / "train", steps=2)
    policy = get_policy_class("vip").from_pretrained(checkpoint)
    for name in ("first", "second"):
        policy.save_pretrained(tmp_path / name)
        with safe_open(tmp_path / name / "model.safetensors", "pt") as weights:
            assert {key.split(".")[0] for key in weights.keys()} == {"model"}
        assert (tmp_path / name / BUNDLED_ENCODER_DIR / "config.json").is_file()


def test_an_older_checkpoint_with_the_encoder_in_its_weights_loads_without_unexpected_keys(
    tmp_path, embedded, encoder_dir, caplog
):
    from conftest import train_tiny_vip
    from lerobot.policies.factory import get_policy_class
    from safetensors.torch import load_file, save_file

    from lerobot_vip.modeling_vip import STALE_ENCODER_COPY

    checkpoint = train_tiny_vip(embedded.repo_id, embedded.root, encoder_dir, tmp_path / "train", steps=2)
    weights = load_file(checkpoint / "model.safetensors")
    stale = {**weights, f"{STALE_ENCODER_COPY}.projection.net.0.weight": torch.ones(2, 3)}
    save_file(stale, checkpoint / "model.safetensors")
    with caplog.at_level(logging.WARNING):
        policy = get_policy_class("vip").from_pretrained(checkpoint)
    assert "Unexpected key" not in caplog.text
    for key, value in policy.state_dict().items():
        torch.testing.assert_close(value, weights[key])


# --- the Hub push and load paths, against a local stand-in of the Hub API ------------------------------------
class LocalHub:
    """The Hub API surface the push paths use (create_repo, upload_folder, upload_file, tags, card validation),
    writing each commit into huggingface_hub's cache layout under ``cache``. Loads then go through
    huggingface_hub's own download code in offline mode (HF_HUB_OFFLINE=1), served from that cache: no network
    on either side."""

    def __init__(self, cache):
        self.cache = cache
        self.commits = 0

    def repo(self, repo_id, repo_type=None):
        return self.cache / f"{repo_type or 'model'}s--{repo_id.replace('/', '--')}"

    def _url(self, repo_id, repo_type=None):
        from huggingface_hub import RepoUrl

        prefix = "" if (repo_type or "model") == "model" else f"{repo_type}s/"
        return RepoUrl(f"https://huggingface.co/{prefix}{repo_id}")

    def create_repo(self, repo_id, *args, repo_type=None, **kwargs):
        (self.repo(repo_id, repo_type) / "refs").mkdir(parents=True, exist_ok=True)
        return self._url(repo_id, repo_type)

    def _commit(self, repo_id, repo_type, revision, files):
        """A new snapshot = the branch's last one + ``files`` {path in repo: local file}."""
        from types import SimpleNamespace

        repo = self.repo(repo_id, repo_type)
        branch = repo / "refs" / (revision or "main")
        self.commits += 1
        new = repo / "snapshots" / f"{self.commits:040x}"
        if branch.is_file():
            shutil.copytree(repo / "snapshots" / branch.read_text(), new)
        for name, src in files.items():
            (new / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, new / name)
        new.mkdir(parents=True, exist_ok=True)
        branch.write_text(new.name)
        return SimpleNamespace(repo_url=self._url(repo_id, repo_type), oid=new.name)

    def upload_folder(self, *, repo_id, folder_path, repo_type=None, revision=None, allow_patterns=None,
                      ignore_patterns=None, **kwargs):  # fmt: skip
        from huggingface_hub.utils import filter_repo_objects

        root = Path(folder_path)
        names = [p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()]
        ignore = [f"{p}*" if str(p).endswith("/") else p for p in ([ignore_patterns] if isinstance(ignore_patterns, str) else ignore_patterns or [])]  # fmt: skip
        kept = filter_repo_objects(names, allow_patterns=allow_patterns, ignore_patterns=ignore)
        return self._commit(repo_id, repo_type, revision, {n: root / n for n in kept})

    def upload_file(self, *, path_or_fileobj, path_in_repo, repo_id, repo_type=None, revision=None, **kwargs):
        return self._commit(repo_id, repo_type, revision, {path_in_repo: path_or_fileobj}).repo_url

    def create_tag(self, repo_id, *, tag, revision=None, repo_type=None, **kwargs):
        refs = self.repo(repo_id, repo_type) / "refs"
        (refs / tag).write_text((refs / (revision or "main")).read_text())

    def delete_tag(self, repo_id, *, tag, repo_type=None, **kwargs):
        (self.repo(repo_id, repo_type) / "refs" / tag).unlink(missing_ok=True)

    def list_repo_refs(self, repo_id, *, repo_type=None, **kwargs):
        from types import SimpleNamespace

        names = [p.name for p in (self.repo(repo_id, repo_type) / "refs").iterdir()]
        refs = [SimpleNamespace(name=n) for n in names if n != "main"]
        return SimpleNamespace(branches=[SimpleNamespace(name="main")], tags=refs)

    def snapshot_download(self, repo_id, *, repo_type=None, revision=None, local_dir=None, allow_patterns=None,
                          ignore_patterns=None, **kwargs):  # fmt: skip
        """LeRobot's dataset download: a snapshot's files (filtered) into ``local_dir``, or the snapshot itself."""
        from huggingface_hub.utils import filter_repo_objects

        repo = self.repo(repo_id, repo_type)
        snapshot = repo / "snapshots" / (repo / "refs" / (revision or "main")).read_text()
        if local_dir is None:
            return str(snapshot)
        names = [p.relative_to(snapshot).as_posix() for p in snapshot.rglob("*") if p.is_file()]
        for name in filter_repo_objects(
            names, allow_patterns=allow_patterns, ignore_patterns=ignore_patterns
        ):
            (Path(local_dir) / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(snapshot / name, Path(local_dir) / name)
        return str(local_dir)


@pytest.fixture
def local_hub(tmp_path, monkeypatch):
    import huggingface_hub
    from huggingface_hub import constants, repocard

    hub = LocalHub(tmp_path / "hub_cache")
    from lerobot.datasets import dataset_metadata, lerobot_dataset

    for module in (dataset_metadata, lerobot_dataset):  # LeRobot's dataset download; policies and encoders
        monkeypatch.setattr(
            module, "snapshot_download", hub.snapshot_download
        )  # use huggingface_hub's, offline
    for name in ("create_repo", "upload_folder", "upload_file", "create_tag", "delete_tag", "list_repo_refs"):
        monkeypatch.setattr(
            huggingface_hub.HfApi, name, getattr(hub, name).__func__.__get__(hub), raising=True
        )
    monkeypatch.setattr(repocard, "upload_file", hub.upload_file)
    monkeypatch.setattr(repocard.RepoCard, "validate", lambda self, repo_type=None: None)  # a POST to the Hub
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(hub.cache))
    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setenv("HF_HUB_CACHE", str(hub.cache))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    return hub


def test_dataset_encoder_and_policy_round_trip_through_the_hub(
    tmp_path, local_hub, embedded, pixel_encoder, prompt_dir
):
    """Push all three, then use them by Hub id only: the dataset loads with its records, the encoder loads,
    and lerobot-eval's loading path (policy, processors, bundled encoder) acts on a prompt."""
    import subprocess
    import sys

    from conftest import SUBPROCESS_ENV, train_tiny_vip
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_vip.encoders import load_video_encoder
    from lerobot_vip.publish import push_dataset, push_encoder, push_policy

    push_dataset(embedded.root, "me/vip_play")
    card = max((local_hub.repo("me/vip_play", "dataset") / "snapshots").glob("*/README.md")).read_text()
    assert "fingerprint" in card and "Learning Video-Conditioned Policies" in card
    pulled = LeRobotDataset("me/vip_play", root=tmp_path / "pulled")  # downloads from the stand-in
    assert pulled.meta.total_episodes == embedded.meta.total_episodes
    assert read_embedding_record(pulled.root) == read_embedding_record(embedded.root)

    encoder_dir = pixel_encoder.save_pretrained(tmp_path / "encoder")
    push_encoder(encoder_dir, "me/vip_encoder")
    assert load_video_encoder("me/vip_encoder").fingerprint() == pixel_encoder.fingerprint()

    checkpoint = train_tiny_vip(embedded.repo_id, embedded.root, encoder_dir, tmp_path / "train", steps=2)
    push_policy(checkpoint, "me/vip_policy")
    snapshot = max((local_hub.repo("me/vip_policy") / "snapshots").iterdir())
    assert (snapshot / BUNDLED_ENCODER_DIR / "model.safetensors").exists() or (
        snapshot / BUNDLED_ENCODER_DIR / "config.json"
    ).exists()
    assert "## ViP: video-conditioned policy" in (snapshot / "README.md").read_text()
    shutil.rmtree(encoder_dir)  # a fresh machine: only the Hub id

    code = f"""
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.utils.import_utils import register_third_party_plugins
register_third_party_plugins()
config = PreTrainedConfig.from_pretrained("me/vip_policy")
config.pretrained_path = "me/vip_policy"
config.prompt_video = "{prompt_dir / "right.npy"}"
policy = get_policy_class(config.type).from_pretrained("me/vip_policy", config=config)
pre, post = make_pre_post_processors(config, pretrained_path="me/vip_policy")
batch = pre({{"observation.image": torch.rand(1, 3, 24, 24), "observation.state": torch.zeros(1, 4),
             "observation.environment_state": torch.zeros(1, 3)}})
print("ACTION", tuple(post(policy.select_action(batch)).shape))
"""
    env = {**SUBPROCESS_ENV, "HF_HUB_CACHE": str(local_hub.cache), "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert "ACTION (1, 4)" in result.stdout, result.stdout[-2000:] + result.stderr[-3000:]
