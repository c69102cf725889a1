"""ViPConfig validation and ViPPolicy forward/backward, inference and save/load (paper III-B)."""

import copy

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig
from lerobot_vip.modeling_vip import ViPPolicy, gaussian_nll, mixture_nll, pick_component

D, S, A, H = 8, 4, 3, 24


def make_config(use_images=True, chunk_size=1, n_action_steps=1, **kwargs) -> ViPConfig:
    """A small config of the network; the paper's design without the clock unless a test asks for them (the
    shipped defaults, key/value with the clock, need a dataset's values and fps: tested where they are built)."""
    kwargs.setdefault("design", "paper")
    kwargs.setdefault("time_input", False)
    inputs = {
        "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(S,)),
        OBS_VIDEO_EMBEDDING: PolicyFeature(type=FeatureType.STATE, shape=(D,)),
    }
    if use_images:
        inputs["observation.image"] = PolicyFeature(type=FeatureType.VISUAL, shape=(3, H, H))
    return ViPConfig(
        device="cpu",
        input_features=inputs,
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(A,))},
        use_images=use_images,
        chunk_size=chunk_size,
        n_action_steps=n_action_steps,
        image_channels=(8, 8, 8, 8),
        hidden_dim=32,
        **kwargs,
    )


def make_batch(b=5, chunk_size=1, use_images=True, seed=0):
    g = torch.Generator().manual_seed(seed)
    batch = {
        "observation.state": torch.randn(b, S, generator=g),
        OBS_VIDEO_EMBEDDING: torch.randn(b, D, generator=g),
        "action": torch.randn(b, chunk_size, A, generator=g)
        if chunk_size > 1
        else torch.randn(b, A, generator=g),
    }
    if chunk_size > 1:
        batch["action_is_pad"] = torch.zeros(b, chunk_size, dtype=torch.bool)
        batch["action_is_pad"][0, -1] = True
    if use_images:
        batch["observation.image"] = torch.rand(b, 3, H, H, generator=g)
    return batch


@pytest.mark.parametrize(("use_images", "chunk_size"), [(True, 1), (False, 1), (True, 4), (False, 4)])
def test_forward_backward_reduces_loss(use_images, chunk_size):
    torch.manual_seed(0)
    policy = ViPPolicy(make_config(use_images, chunk_size, n_action_steps=chunk_size))
    batch = make_batch(chunk_size=chunk_size, use_images=use_images)
    optimizer = torch.optim.Adam(policy.parameters(), lr=3e-3)
    losses = []
    for _ in range(30):
        loss, info = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert all(torch.isfinite(torch.tensor(losses)))
    assert losses[-1] < losses[0] - 0.5, losses
    assert {"nll", "action_mse", "mean_std"} <= set(info)


def test_film_starts_as_the_concatenation_network_and_learns_its_modulation():
    torch.manual_seed(0)
    plain = ViPPolicy(make_config(use_images=False))
    film = ViPPolicy(make_config(use_images=False, film_conditioning=True))
    missing, unexpected = film.load_state_dict(plain.state_dict(), strict=False)
    assert not unexpected and missing and all(key.startswith("model.film.") for key in missing)
    batch = make_batch(use_images=False)
    torch.testing.assert_close(
        film.forward(batch)[0], plain.forward(batch)[0]
    )  # gamma = beta = 0 at the start
    film.forward(batch)[0].backward()
    assert all(layer.weight.grad.abs().sum() > 0 for layer in film.model.film)
    with torch.no_grad():  # a modulation that depends on c changes what the trunk computes
        film.model.film[0].weight.normal_()
    assert not torch.allclose(film.forward(batch)[0], plain.forward(batch)[0])


def test_forward_does_not_mutate_the_batch():
    policy = ViPPolicy(make_config(chunk_size=2, n_action_steps=2))
    batch = make_batch(chunk_size=2)
    before = copy.deepcopy(batch)
    policy.forward(batch)
    policy.select_action({k: v for k, v in batch.items() if k.startswith("observation")})
    assert batch.keys() == before.keys()
    for key in batch:
        assert torch.equal(batch[key], before[key]), key


def test_loss_is_gaussian_nll_and_masks_padding():
    policy = ViPPolicy(make_config(use_images=False, chunk_size=2, n_action_steps=2))
    batch = make_batch(chunk_size=2, use_images=False)
    mean, log_std, logits = policy.model(batch)
    assert mean.shape == (5, 2, 1, A) and logits.shape == (5, 2, 1)
    nll = gaussian_nll(batch["action"], mean[:, :, 0], log_std[:, :, 0]).sum(-1)  # (B, chunk)
    valid = ~batch["action_is_pad"]
    expected = nll[valid].mean()
    loss, _ = policy.forward(batch)
    torch.testing.assert_close(loss, expected)


def test_a_mixture_head_commits_to_one_of_two_actions_where_one_gaussian_averages_them():
    """The same observation paired with two opposite actions (a fork in play): one Gaussian learns their mean,
    which is neither; M = 2 components learn both and execute one of them."""
    torch.manual_seed(0)
    obs = {
        k: v[:1].expand(64, *v.shape[1:])
        for k, v in make_batch(b=1, use_images=False).items()
        if k != "action"
    }
    fork = torch.tensor([1.0, -0.5, 0.25])
    actions = torch.where(torch.arange(64)[:, None] % 2 == 0, fork, -fork)  # (64, A): +fork, -fork, ...
    executed = {}
    for components in (1, 2):
        policy = ViPPolicy(make_config(use_images=False, action_components=components))
        optimizer = torch.optim.Adam(policy.parameters(), lr=3e-3)
        for _ in range(400):
            loss, _ = policy.forward({**obs, "action": actions})
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        executed[components] = policy.predict_action_chunk({k: v[:1] for k, v in obs.items()})[0, 0]
    assert executed[1].abs().max() < 0.2, executed[1]  # the average of +fork and -fork
    distance = torch.stack([(executed[2] - fork).abs().max(), (executed[2] + fork).abs().max()]).min()
    assert distance < 0.1, executed[2]


def test_the_mixture_nll_is_the_log_of_the_weighted_sum_of_densities():
    g = torch.Generator().manual_seed(3)
    target, mean = torch.randn(2, 1, A, generator=g), torch.randn(2, 1, 3, A, generator=g)
    log_std, logits = 0.3 * torch.randn(2, 1, 3, A, generator=g), torch.randn(2, 1, 3, generator=g)
    weights = logits.softmax(-1)
    density = torch.distributions.Normal(mean, log_std.exp()).log_prob(target[:, :, None]).sum(-1).exp()
    expected = -(weights * density).sum(-1).log()  # (B, chunk)
    torch.testing.assert_close(mixture_nll(target, mean, log_std, logits), expected)


def test_action_components_below_one_is_refused():
    with pytest.raises(ValueError, match="action_components"):
        make_config(action_components=0)


def test_select_action_uses_the_chunk_queue():
    policy = ViPPolicy(make_config(use_images=False, chunk_size=4, n_action_steps=3))
    obs = {k: v for k, v in make_batch(b=2, use_images=False).items() if k != "action"}
    chunk = policy.predict_action_chunk(obs)
    assert chunk.shape == (2, 4, A)
    policy.reset()
    actions = [policy.select_action(obs) for _ in range(3)]
    for i, action in enumerate(actions):
        torch.testing.assert_close(action, chunk[:, i])
    assert len(policy._action_queue) == 0


def test_embedding_changes_the_action():
    policy = ViPPolicy(make_config(use_images=False))
    obs = {k: v for k, v in make_batch(b=1, use_images=False).items() if k != "action"}
    a1 = policy.predict_action_chunk(obs)
    obs2 = dict(obs, **{OBS_VIDEO_EMBEDDING: -obs[OBS_VIDEO_EMBEDDING]})
    assert not torch.allclose(a1, policy.predict_action_chunk(obs2))


@pytest.mark.parametrize(
    ("use_images", "chunk_size", "components"), [(True, 1, 1), (False, 3, 1), (False, 2, 3)]
)
def test_save_load_round_trip_is_exact(tmp_path, use_images, chunk_size, components):
    torch.manual_seed(1)
    policy = ViPPolicy(
        make_config(use_images, chunk_size, n_action_steps=chunk_size, action_components=components)
    )
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = ViPPolicy.from_pretrained(tmp_path / "ckpt")
    assert loaded.config.chunk_size == chunk_size and loaded.config.embedding_dim == D
    assert loaded.config.action_components == components
    for (name, p1), (_, p2) in zip(policy.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert torch.equal(p1, p2), name
    obs = {k: v for k, v in make_batch(b=2, use_images=use_images).items() if k != "action"}
    assert torch.equal(policy.predict_action_chunk(obs), loaded.predict_action_chunk(obs))


def test_ema_weights_trail_the_trained_weights_and_are_what_acts_and_what_is_saved(tmp_path):
    torch.manual_seed(2)
    policy = ViPPolicy(make_config(use_images=False, ema_decay=0.9))
    optimizer = torch.optim.SGD(policy.get_optim_params(), lr=0.5)
    assert {id(p) for g in optimizer.param_groups for p in g["params"]} == {
        id(p) for p in policy.model.parameters()
    }
    first = next(policy.model.parameters())
    history = [first.detach().clone()]
    policy.train()
    for step in range(4):
        loss, _ = policy.forward(make_batch(use_images=False, seed=step))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        history.append(first.detach().clone())
    # theta_ema by hand: updated before each step's optimiser update, from the weights of that step
    expected = history[0].clone()
    for t in range(4):
        beta = min(0.9, (1 + t) / (10 + t))
        expected = beta * expected + (1 - beta) * history[t]
    torch.testing.assert_close(next(policy.ema_model.parameters()), expected)
    assert int(policy.ema_updates) == 4 and policy.acting_model is policy.ema_model
    obs = {k: v for k, v in make_batch(b=2, use_images=False).items() if k != "action"}

    def greedy(model):  # what predict_action_chunk executes, from one network
        with torch.no_grad():
            mean, _, logits = model(obs)
        return pick_component(mean, logits.argmax(-1))

    torch.testing.assert_close(policy.predict_action_chunk(obs), greedy(policy.ema_model))
    assert not torch.allclose(greedy(policy.ema_model), greedy(policy.model))
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = ViPPolicy.from_pretrained(tmp_path / "ckpt")
    torch.testing.assert_close(loaded.predict_action_chunk(obs), policy.predict_action_chunk(obs))
    assert ViPPolicy(make_config(use_images=False)).ema_model is None  # off by default
    with pytest.raises(ValueError, match="ema_decay must be in"):
        make_config(use_images=False, ema_decay=1.0)


def test_missing_embedding_feature_says_how_to_embed():
    config = make_config()
    del config.input_features[OBS_VIDEO_EMBEDDING]
    with pytest.raises(ValueError, match="embed_dataset"):
        ViPPolicy(config)


def test_embedding_dim_mismatch_is_rejected():
    with pytest.raises(ValueError, match="embedding_dim=16 .* dimension 8"):
        ViPPolicy(make_config(embedding_dim=16))


def test_inference_embedding_of_wrong_dim_is_rejected():
    policy = ViPPolicy(make_config(use_images=False))
    obs = {"observation.state": torch.zeros(1, S), OBS_VIDEO_EMBEDDING: torch.zeros(1, D + 2)}
    with pytest.raises(ValueError, match="trained on 8-d"):
        policy.select_action(obs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"knn_k": "0"}, "knn_k"),
        ({"knn_k": "-3"}, "knn_k"),
        ({"similarity": "l2"}, "similarity"),
        ({"chunk_size": 2, "n_action_steps": 3}, "n_action_steps"),
        ({"prompt_video": "a.mp4", "prompt_set": "b.json"}, "not both"),
        ({"log_std_min": 1.0, "log_std_max": 0.0}, "log_std_min"),
        ({"embedding_dropout": 1.0}, "embedding_dropout"),
        ({"design": "kv"}, "design='kv'"),
        ({"value_aggregate": "max"}, "value_aggregate"),
        ({"value_guidance": 0.0}, "value_guidance must be > 0"),
        ({"value_guidance": 2.0, "value_aggregate": "code_mean"}, "code_mean"),
        ({"value_points": 1}, "value_points"),
        ({"action_repeat": 0}, "action_repeat"),
    ],
)
def test_config_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_config(**kwargs)


def test_time_input_clock_counts_select_action_calls_since_reset():
    policy = ViPPolicy(make_config(use_images=False, time_input=True, fps=10, episode_horizon=20))
    obs = {k: v for k, v in make_batch(b=2, use_images=False).items() if k != "action"}
    actions = [policy.select_action(obs) for _ in range(3)]
    for t, action in enumerate(actions):  # the same as a training batch at that timestamp
        expected = policy.predict_action_chunk({**obs, "timestamp": torch.full((2,), t / 10)})[:, 0]
        torch.testing.assert_close(action, expected)
    assert not torch.allclose(actions[0], actions[2])  # the clock reaches the network
    policy.reset()
    torch.testing.assert_close(policy.select_action(obs), actions[0])


def test_action_repeat_holds_each_action_and_queries_the_policy_at_the_held_steps_clock():
    """action_repeat = 3 with the clock on: the policy is asked at steps 0 and 3 (timestamps 0 and 0.3) and each
    answer is returned for three calls, as play holds one velocity through a segment."""
    config = make_config(use_images=False, time_input=True, fps=10, episode_horizon=20, action_repeat=3)
    policy = ViPPolicy(config)
    obs = {k: v for k, v in make_batch(b=2, use_images=False).items() if k != "action"}
    policy.reset()
    actions = [policy.select_action(obs) for _ in range(6)]
    for t in (0, 3):
        expected = policy.predict_action_chunk({**obs, "timestamp": torch.full((2,), t / 10)})[:, 0]
        for action in actions[t : t + 3]:
            torch.testing.assert_close(action, expected)
    assert not torch.allclose(actions[0], actions[3])  # a new query at step 3, not one action for ever


def test_hold_after_plan_commands_zero_motion_past_the_training_horizon(tmp_path):
    """hold_after_plan with a 3-step training horizon: steps 0-2 are the policy's own answers; from step 3 on the
    held dimensions unnormalise (LeRobot's own unnormaliser, MIN_MAX with asymmetric ranges) to zero motion and
    the others stay the policy's. A loaded checkpoint reads the same zero from its saved postprocessor."""
    from lerobot.configs.types import NormalizationMode
    from lerobot.processor import (
        PolicyProcessorPipeline,
        UnnormalizerProcessorStep,
        policy_action_to_transition,
        transition_to_policy_action,
    )

    stats = {"action": {"min": torch.tensor([-1.0, -0.2, -2.0]), "max": torch.tensor([3.0, 0.6, 2.0])}}
    unnormalise = UnnormalizerProcessorStep(
        features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(A,))},
        norm_map={FeatureType.ACTION: NormalizationMode.MIN_MAX},
        stats=stats,
    )
    config = make_config(
        use_images=False, time_input=True, fps=10, episode_horizon=3, hold_after_plan=True, hold_dims=(0, 1)
    )
    policy = ViPPolicy(config, dataset_stats=stats)
    obs = {k: v for k, v in make_batch(b=2, use_images=False).items() if k != "action"}

    def check(policy):
        policy.reset()
        actions = [policy.select_action(obs) for _ in range(5)]
        for t, action in enumerate(actions):
            own = policy.predict_action_chunk({**obs, "timestamp": torch.full((2,), t / 10)})[:, 0]
            if t < 3:
                torch.testing.assert_close(action, own)
                continue
            motion = unnormalise._normalize_action(action, inverse=True)
            torch.testing.assert_close(motion[:, :2], torch.zeros(2, 2), atol=1e-6, rtol=0)
            torch.testing.assert_close(action[:, 2], own[:, 2])
        assert not torch.allclose(
            unnormalise._normalize_action(actions[0], inverse=True)[:, :2], torch.zeros(2, 2)
        )

    check(policy)
    policy.save_pretrained(tmp_path)
    PolicyProcessorPipeline(
        steps=[unnormalise],
        name="policy_postprocessor",
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    ).save_pretrained(tmp_path)
    check(ViPPolicy.from_pretrained(tmp_path))
    with pytest.raises(ValueError, match="hold_after_plan .* needs time_input=True"):
        make_config(use_images=False, hold_after_plan=True)
    no_statistics = ViPPolicy(make_config(use_images=False, time_input=True, fps=10, episode_horizon=1,
                                          hold_after_plan=True))  # fmt: skip
    no_statistics.reset()
    no_statistics.select_action(obs)
    with pytest.raises(ValueError, match="hold_after_plan needs the action statistics"):
        no_statistics.select_action(obs)


def test_time_input_needs_the_dataset_clock():
    with pytest.raises(ValueError, match="time_input=True needs the dataset's fps"):
        ViPPolicy(make_config(use_images=False, time_input=True))
    policy = ViPPolicy(make_config(use_images=False, time_input=True, fps=10, episode_horizon=20))
    batch = make_batch(use_images=False)
    with pytest.raises(KeyError, match="no 'timestamp'"):
        policy.forward(batch)


def test_key_value_policy_is_conditioned_on_the_value_not_the_embedding():
    config = make_config(use_images=False, design="key_value", value_points=3)
    policy = ViPPolicy(config)
    obs = {k: v for k, v in make_batch(b=2, use_images=False).items() if k != "action"}
    with pytest.raises(KeyError, match="observation.episode_value"):
        policy.predict_action_chunk(obs)
    value = torch.randn(2, 3 * S)
    a1 = policy.predict_action_chunk({**obs, "observation.episode_value": value})
    other_embedding = {
        **obs,
        OBS_VIDEO_EMBEDDING: -obs[OBS_VIDEO_EMBEDDING],
        "observation.episode_value": value,
    }
    torch.testing.assert_close(a1, policy.predict_action_chunk(other_embedding))
    assert not torch.allclose(a1, policy.predict_action_chunk({**obs, "observation.episode_value": -value}))
    with pytest.raises(ValueError, match="trained on 12-d values"):
        policy.predict_action_chunk({**obs, "observation.episode_value": torch.zeros(2, 5)})


def test_code_mean_value_is_k_values_each_encoded_and_the_codes_averaged():
    policy = ViPPolicy(make_config(use_images=False, design="key_value", value_points=3))
    model = policy.model
    values = torch.randn(2, 4, 3 * S)  # (B, k, V): k = 4 retrieved values per sample
    with torch.no_grad():
        by_set = model._value_code({"observation.episode_value": values.flatten(1)})  # (B, k * V)
        expected = torch.stack([model.value_encoder(values[i]).mean(0) for i in range(2)])
        one = model._value_code({"observation.episode_value": values[:, 0]})  # (B, V): one value, as trained
    torch.testing.assert_close(by_set, expected)
    torch.testing.assert_close(one, model.value_encoder(values[:, 0]))
    # the mean after g_psi is not g_psi of the mean (g_psi is not linear)
    assert not torch.allclose(by_set, model.value_encoder(values.mean(1)), atol=1e-3)


def test_key_value_value_key_must_be_a_dataset_feature():
    with pytest.raises(ValueError, match="'observation.environment_state' trajectory"):
        ViPPolicy(
            make_config(use_images=False, design="key_value", value_key="observation.environment_state")
        )


def test_a_value_key_may_join_features_frame_by_frame():
    config = make_config(
        use_images=False, design="key_value", value_key=f"observation.state+{OBS_VIDEO_EMBEDDING}"
    )
    assert config.value_keys == ("observation.state", OBS_VIDEO_EMBEDDING)
    assert config.value_input_dim() == config.value_points * (S + D)
    assert ViPPolicy(config).model.value_encoder.in_dim == config.value_points * (S + D)
    with pytest.raises(ValueError, match=r"does not provide \['observation.bogus'\]"):
        ViPPolicy(
            make_config(use_images=False, design="key_value", value_key="observation.state+observation.bogus")
        )


def test_an_occupancy_value_sizes_the_value_encoder_and_is_validated():
    config = make_config(
        use_images=False, design="key_value", value_representation="occupancy", occupancy_grid=(4, 3)
    )
    assert config.value_input_dim() == 12 * 3  # 12 cells: one occupancy and two flow numbers each
    policy = ViPPolicy(config)
    assert policy.model.value_encoder.in_dim == 36
    obs = {k: v for k, v in make_batch(b=2, use_images=False).items() if k != "action"}
    assert policy.predict_action_chunk({**obs, "observation.episode_value": torch.randn(2, 36)}).shape[0] == 2
    both = make_config(
        use_images=False,
        design="key_value",
        value_representation="trajectory+occupancy",
        occupancy_grid=(4, 3),
    )
    assert both.value_input_dim() == both.value_points * S + 36
    with pytest.raises(ValueError, match="value_representation='heatmap' is not supported"):
        make_config(use_images=False, design="key_value", value_representation="heatmap")
    with pytest.raises(ValueError, match="occupancy_grid must give >= 1 cells per axis"):
        make_config(
            use_images=False, design="key_value", value_representation="occupancy", occupancy_grid=(4, 0)
        )
    with pytest.raises(ValueError, match=f"has only {S} dimensions"):
        make_config(
            use_images=False,
            design="key_value",
            value_representation="occupancy",
            occupancy_grid=(2,) * (S + 1),
        ).validate_features()
    with pytest.raises(ValueError, match="value_representation='trajectory'"):
        make_config(
            use_images=False,
            design="key_value",
            time_input=True,
            value_representation="occupancy",
            plan_lookahead=(5,),
            fps=10,
            episode_horizon=20,
        )


def test_random_shift_crops_a_padded_copy_at_each_images_own_offset():
    from lerobot_vip.modeling_vip import random_shift

    torch.manual_seed(0)
    images = torch.rand(6, 3, 10, 12)
    shifted = random_shift(images, 2)
    assert shifted.shape == images.shape
    padded = torch.nn.functional.pad(images, (2, 2, 2, 2), mode="replicate")
    for i in range(6):  # every output is some 10 x 12 window of its own padded image
        windows = [padded[i, :, y : y + 10, x : x + 12] for y in range(5) for x in range(5)]
        assert any(torch.equal(shifted[i], win) for win in windows)
    assert not torch.equal(shifted, images)  # 6 images, 25 offsets each: not all at the centre


def test_one_step_chunks_are_loaded_without_lerobots_delta_query(tiny_dataset):
    """chunk_size 1 asks LeRobot for no action deltas (the faster loading path): the frame's own action comes
    with its row, (A,) instead of (1, A) and without ``action_is_pad``, and the loss is the same."""
    from conftest import vip_config_for_dataset
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from torch.utils.data import default_collate

    config = vip_config_for_dataset(tiny_dataset, design="paper", time_input=False)
    assert config.chunk_size == 1 and resolve_delta_timestamps(config, tiny_dataset.meta) is None
    chunked = make_config(chunk_size=4, n_action_steps=4)
    assert resolve_delta_timestamps(chunked, tiny_dataset.meta)["action"] == [
        i / tiny_dataset.meta.fps for i in range(4)
    ]

    root, repo_id = tiny_dataset.root, tiny_dataset.repo_id
    plain = LeRobotDataset(repo_id, root=root)  # what lerobot-train builds for chunk_size 1 now
    queried = LeRobotDataset(repo_id, root=root, delta_timestamps={"action": [0.0]})  # what it built before
    rows = list(range(0, len(plain), 3))
    a_dim = plain.meta.features["action"]["shape"][0]
    plain_batch = default_collate([plain[i] for i in rows])
    queried_batch = default_collate([queried[i] for i in rows])
    assert plain_batch["action"].shape == (len(rows), a_dim)
    assert queried_batch["action"].shape == (len(rows), 1, a_dim) and "action_is_pad" not in plain_batch
    torch.testing.assert_close(plain_batch["action"], queried_batch["action"][:, 0], rtol=0, atol=0)
    torch.manual_seed(0)
    policy = ViPPolicy(config)
    assert torch.equal(policy.forward(plain_batch)[0], policy.forward(queried_batch)[0])
