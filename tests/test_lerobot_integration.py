"""ViP inside LeRobot: plugin discovery, `lerobot-train --policy.type=vip`, and loading the checkpoint back
through LeRobot's own factories to act on a prompt video."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import SUBPROCESS_ENV as ENV
from conftest import train_tiny_vip

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING


def test_plugin_is_discovered_in_a_fresh_interpreter():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "from lerobot.configs import PreTrainedConfig\n"
        "from lerobot.policies.factory import get_policy_class, make_policy_config\n"
        "assert 'vip' in PreTrainedConfig.get_known_choices()\n"
        "print(get_policy_class('vip').__name__, type(make_policy_config('vip', device='cpu')).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("ViPPolicy ViPConfig")


@pytest.fixture(scope="module")
def trained_checkpoint(tmp_path_factory, tiny_dataset, encoder_dir) -> Path:
    out_dir = tmp_path_factory.mktemp("train") / "run"
    return train_tiny_vip(tiny_dataset.repo_id, tiny_dataset.root, encoder_dir, out_dir, steps=3)


def test_lerobot_train_writes_a_vip_checkpoint_with_its_library(trained_checkpoint, tiny_dataset):
    config = json.loads((trained_checkpoint / "config.json").read_text())
    assert config["type"] == "vip" and config["embedding_dim"] == 8
    pre = json.loads((trained_checkpoint / "policy_preprocessor.json").read_text())
    names = [step.get("registry_name") for step in pre["steps"]]
    assert "vip_prompt_retrieval" in names
    from safetensors.torch import load_file

    state_file = next(trained_checkpoint.glob("policy_preprocessor_step_*_vip_prompt_retrieval.safetensors"))
    state = load_file(state_file)
    assert state["library_embeddings"].shape == (tiny_dataset.meta.total_episodes, 8)


def test_checkpoint_acts_on_a_prompt_through_lerobot_factories(trained_checkpoint, prompt_dir):
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    config = PreTrainedConfig.from_pretrained(trained_checkpoint)
    config.pretrained_path = trained_checkpoint
    config.prompt_set = str(prompt_dir / "prompts.json")  # as `--policy.prompt_set=...` would on lerobot-eval
    policy = get_policy_class(config.type).from_pretrained(trained_checkpoint, config=config)
    pre, post = make_pre_post_processors(config, pretrained_path=str(trained_checkpoint))
    obs = {
        "observation.image": torch.rand(2, 3, 24, 24),
        "observation.state": torch.zeros(2, 4),
        "observation.environment_state": torch.zeros(2, 3),
        "task": ["move_right", "move_down"],
    }
    batch = pre(obs)
    assert batch[OBS_VIDEO_EMBEDDING].shape == (2, 8)
    assert not torch.allclose(batch[OBS_VIDEO_EMBEDDING][0], batch[OBS_VIDEO_EMBEDDING][1])
    policy.reset()
    action = post(policy.select_action(batch))
    assert action.shape == (2, 4) and torch.isfinite(action).all()


def test_value_guidance_reaches_the_saved_preprocessor_as_a_cli_override(trained_checkpoint, prompt_dir):
    """`lerobot-eval --policy.path=CKPT --policy.value_guidance=3`: the override reaches the saved retrieval step,
    which hands over mu + 3 (value - mu) for the same prompt (mu: the library's mean value)."""
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from lerobot_vip.episode_values import OBS_EPISODE_VALUE
    from lerobot_vip.processor_vip import ViPPromptRetrievalStep

    obs = {
        "observation.image": torch.rand(1, 3, 24, 24),
        "observation.state": torch.zeros(1, 4),
        "observation.environment_state": torch.zeros(1, 3),
        "task": ["move_right"],
    }
    handed = {}
    for g in (1.0, 3.0):
        config = PreTrainedConfig.from_pretrained(trained_checkpoint)
        config.pretrained_path = trained_checkpoint
        config.prompt_set = str(prompt_dir / "prompts.json")
        config.value_guidance = g  # as `--policy.value_guidance=g` would on lerobot-eval
        get_policy_class(config.type).from_pretrained(trained_checkpoint, config=config)
        pre, _ = make_pre_post_processors(config, pretrained_path=str(trained_checkpoint))
        (step,) = [s for s in pre.steps if isinstance(s, ViPPromptRetrievalStep)]
        assert step.settings()["value_guidance"] == g
        handed[g] = pre(obs)[OBS_EPISODE_VALUE][0]
        mu = step.library.values.mean(0)
    torch.testing.assert_close(handed[3.0], mu + 3.0 * (handed[1.0] - mu))
    assert not torch.allclose(handed[1.0], handed[3.0])
