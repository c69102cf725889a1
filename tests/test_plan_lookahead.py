"""plan_lookahead (issue 9): the policy is handed where the conditioned plan puts the hand Delta frames ahead."""

import pytest
import torch
from conftest import vip_config_for_dataset

from lerobot_vip.episode_values import OBS_EPISODE_VALUE, plan_statistics
from lerobot_vip.modeling_vip import ViPPlanLookahead, ViPPolicy
from lerobot_vip.processor_vip import make_vip_pre_post_processors


def test_the_plan_is_read_in_the_states_units_and_interpolated_at_t_plus_delta():
    # P = 3 points over frames 0 .. 20 (at frames 0, 10, 20), S = 2
    stats = {
        "value_mean": torch.full((6,), 1.0),
        "value_std": torch.full((6,), 2.0),
        "state_mean": torch.tensor([0.5, -0.5]),
        "state_std": torch.tensor([2.0, 4.0]),
    }
    with pytest.raises(RuntimeError, match="no plan or state statistics"):
        ViPPlanLookahead((5,), points=3, horizon=21, state_dim=2)(
            torch.zeros(1, 6), torch.zeros(1, 2), torch.zeros(1, 1)
        )
    lookahead = ViPPlanLookahead((5,), points=3, horizon=21, state_dim=2, stats=stats)
    raw_plan = torch.tensor([[0.0, 0.0], [10.0, 20.0], [30.0, 60.0]])  # (P, S) in the state's units
    value = ((raw_plan.reshape(-1) - 1.0) / 2.0)[None].repeat(3, 1)  # standardised, (B=3, V)
    hand = torch.tensor([[1.0, 1.0]]).repeat(3, 1)  # raw
    state = (hand - stats["state_mean"]) / stats["state_std"]
    frames = torch.tensor(
        [[5.0], [0.0], [18.0]]
    )  # t + 5 = frame 10 (point 1), 5 (half way), 23 -> 20 (the end)
    expected_points = torch.tensor([[10.0, 20.0], [5.0, 10.0], [30.0, 60.0]])
    out = lookahead(value, state, frames)
    torch.testing.assert_close(out, (expected_points - hand) / stats["state_std"], rtol=1e-5, atol=1e-5)
    # code_mean hands over k values side by side: the mean plan is read
    pair = torch.cat([value, value + 1.0], dim=1)  # (B, 2 V): the second plan is 2 units higher everywhere
    torch.testing.assert_close(
        lookahead(pair, state, frames),
        (expected_points + 1.0 - hand) / stats["state_std"],
        rtol=1e-5,
        atol=1e-5,
    )
    # plan_lookahead_until: the same before that frame, zero from it on (frames 5 and 18 against until = 10)
    until = ViPPlanLookahead((5,), points=3, horizon=21, state_dim=2, stats=stats, until=10)
    limited = until(value, state, frames)
    torch.testing.assert_close(limited[:2], out[:2])
    torch.testing.assert_close(limited[2], torch.zeros(2))
    at = until(value[:1], state[:1], torch.tensor([[10.0 - 1e-4]]))  # t / T * H lands next to frame 10: at it
    torch.testing.assert_close(at, torch.zeros(1, 2))


def test_with_a_point_per_frame_the_lookahead_is_the_episodes_own_state_delta_frames_later(tiny_dataset):
    """Through the real preprocessor (own-episode values, LeRobot's normaliser) and the statistics the policy
    reads from the dataset: with value_points = the episode length, v(t + Delta) is the state at t + Delta."""
    meta = tiny_dataset.meta
    length = int(meta.episodes["length"][0])
    config = vip_config_for_dataset(tiny_dataset, value_points=length, plan_lookahead=(2,))
    assert config.episode_horizon == length
    policy = ViPPolicy(config, dataset_meta=meta)
    stats = plan_statistics(meta, length)
    for name, tensor in stats.items():
        torch.testing.assert_close(getattr(policy.model.plan_lookahead, name), tensor)
    pre, _ = make_vip_pre_post_processors(config, meta.stats, dataset_meta=meta)
    samples = [tiny_dataset[i] for i in range(length)]  # episode 0, frames 0 .. L - 1
    batch = pre(torch.utils.data.default_collate(samples))
    raw = torch.stack([s["observation.state"] for s in samples])  # (L, S)
    frames = torch.arange(length, dtype=torch.float32)[:, None]
    with torch.no_grad():
        out = policy.model.plan_lookahead(batch[OBS_EPISODE_VALUE], batch["observation.state"], frames)
    ahead = raw[torch.clamp(torch.arange(length) + 2, max=length - 1)]
    std = torch.as_tensor(meta.stats["observation.state"]["std"], dtype=torch.float32)
    torch.testing.assert_close(out, (ahead - raw) / std, rtol=1e-4, atol=1e-4)
    # it reaches the network: the same batch with the value of another episode acts differently
    with torch.no_grad():
        batch["timestamp"] = frames[:, 0] / config.fps
        a = policy.model(batch)[0]
        moved = {**batch, OBS_EPISODE_VALUE: batch[OBS_EPISODE_VALUE] + 1.0}
        assert not torch.allclose(a, policy.model(moved)[0])


def test_the_statistics_travel_with_the_checkpoint(tmp_path, tiny_dataset):
    meta = tiny_dataset.meta
    config = vip_config_for_dataset(tiny_dataset, value_points=4, plan_lookahead=(3, 6))
    policy = ViPPolicy(config, dataset_meta=meta)
    policy.save_pretrained(tmp_path)
    loaded = ViPPolicy.from_pretrained(tmp_path)  # no dataset: the buffers come from model.safetensors
    for name in ("value_mean", "value_std", "state_mean", "state_std"):
        torch.testing.assert_close(
            getattr(loaded.model.plan_lookahead, name), getattr(policy.model.plan_lookahead, name)
        )
    assert loaded.model.plan_lookahead.lookahead == (3, 6)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"plan_lookahead": (0,)}, "each >= 1"),
        ({"plan_lookahead": (5,), "design": "paper"}, "design='key_value'"),
        (
            {"plan_lookahead": (5,), "value_key": "observation.state+observation.environment_state"},
            "one state-shaped value_key",
        ),
        (  # 9 numbers a frame against the state's 4: not in the state's units
            {"plan_lookahead": (5,), "value_key": "observation.environment_state"},
            "in the state's units",
        ),
        ({"plan_lookahead": (5,), "time_input": False}, "time_input=True"),
        ({"plan_lookahead_until": 20}, "together with plan_lookahead"),
        ({"plan_lookahead": (5,), "plan_lookahead_until": 0}, "a frame >= 1"),
    ],
)
def test_plan_lookahead_needs_a_state_plan_and_the_clock(tiny_dataset, kwargs, match):
    with pytest.raises(ValueError, match=match):
        vip_config_for_dataset(tiny_dataset, **kwargs)
