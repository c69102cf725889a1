"""The ViP policy pi_phi(a | s, e) (paper III-B): behaviour cloning conditioned on a video embedding.

Training minimises L_pi(phi) = -E_{s, a, x^r ~ D^r} log pi_phi(a | s, f_theta(x^r)); the embedding
e^r = f_theta(x^r) of the whole episode arrives precomputed as ``observation.video_embedding``. At
inference the prompt-video preprocessor (processor_vip.py) writes the k-NN translation of the human
prompt into the same key, so the policy never sees a human embedding.

    camera images (B, 3, H, W) ──> ViPImageEncoder (conv x4, spatial softmax) ──> (B, F) per camera ─┐
    observation.state (B, S) [+ environment_state] [+ t / T] ────────────────────────────────────────┤
      [+ plan_lookahead: (v(t + Delta) - s_t) / sigma_s (B, S) per Delta, ViPPlanLookahead] ─────────┤
    observation.video_embedding e (B, D) ──> dropout (train) ───────────────────────────────────────┤
      (key/value design: observation.episode_value v (B, V) ──> ViPValueEncoder g_psi ──> (B, value_dim) instead)
                                                                                                      v
                                              MLP trunk (hidden_dim x n_hidden_layers, Mish) ──> h (B, H)
                                                                                                      v
          action head: M Gaussians (action_components; M = 1 by default) with weights pi (B, chunk, M),
                       means (B, chunk, M, A) and log_std (B, chunk, M, A) in [min, max]
"""

from __future__ import annotations

import copy
import math
from collections import deque

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from lerobot_vip.checkpoint_encoder import bundle_encoder, bundled_encoder_dir
from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig
from lerobot_vip.episode_values import OBS_EPISODE_VALUE

TIMESTAMP = "timestamp"  # seconds since the episode started (LeRobotDataset frames; the policy's clock)


STALE_ENCODER_COPY = "_encoder_for_bundle"  # f_theta's weights in older checkpoints' model.safetensors


class ViPPolicy(PreTrainedPolicy):
    """Video-conditioned policy (Chane-Sane, Schmid, Laptev, ICRA 2023), LeRobot interface."""

    config_class = ViPConfig
    name = "vip"

    def __init__(self, config: ViPConfig, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.validate_features()
        config.read_clock_from_dataset(dataset_meta)
        self.config = config
        # plan_lookahead's statistics: from the dataset in training, from the weights when loaded
        plan_stats = None
        if config.plan_lookahead and dataset_meta is not None:
            from lerobot_vip.episode_values import plan_statistics

            plan_stats = plan_statistics(dataset_meta, config.value_points, config.value_key)
        self.model = ViPModel(config, plan_stats)
        # hold_after_plan's zero motion (A,) in normalised action space: from the training statistics here, from
        # a loaded checkpoint's saved postprocessor on first use (lerobot_vip/hold_after_plan.py)
        self._rest_action: Tensor | None = None
        self._loaded_from: str | None = None  # set by from_pretrained
        dataset_stats = kwargs.get("dataset_stats")
        if config.hold_after_plan and dataset_stats and ACTION in dataset_stats:
            self._rest_action = self._zero_motion(dataset_stats[ACTION])
        # theta_ema (ViPConfig.ema_decay): a frozen copy that follows the trained weights; inference runs it
        self.ema_model = copy.deepcopy(self.model).requires_grad_(False) if config.ema_decay > 0 else None
        if self.ema_model is not None:
            self.register_buffer("ema_updates", torch.zeros((), dtype=torch.long))
        # f_theta, loaded once for the checkpoints' copies (checkpoint_encoder.py); held in a dict, since a
        # module attribute would register it as a submodule and put its weights into the policy's own
        self._encoder_for_bundle: dict[str, nn.Module] = {}
        if config.pretrained_path:
            # A loaded checkpoint: lets CLI overrides (--policy.prompt_set=...) reach its saved preprocessor,
            # with the checkpoint's own copy of the encoder in place of the training machine's encoder_path.
            from lerobot_vip.processor_vip import publish_policy_retrieval_settings

            bundled = bundled_encoder_dir(
                config.pretrained_path, getattr(config, "pretrained_revision", None)
            )
            publish_policy_retrieval_settings(config, encoder_path=bundled)
        self.reset()

    def generate_model_card(self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None):
        """LeRobot's model card (``push_model_to_hub``) with ViP's section: the library and how to prompt it."""
        from lerobot_vip.embedding_provenance import read_embedding_record
        from lerobot_vip.publish import TAGS, vip_card_section

        card = super().generate_model_card(
            dataset_repo_id,
            model_type,
            license,
            list(set(tags or []) | set(TAGS)),
            cfg=cfg,
            dataset_meta=dataset_meta,
        )
        record = read_embedding_record(getattr(dataset_meta, "root", None))
        card.text += vip_card_section(
            self.config,
            getattr(dataset_meta, "total_episodes", None),
            record["encoder"]["fingerprint"] if record else None,
        )
        return card

    def _save_pretrained(self, save_directory, state_dict=None) -> None:
        """LeRobot's save (config + weights), plus a copy of the video encoder f_theta (checkpoint_encoder.py)."""
        super()._save_pretrained(save_directory, state_dict=state_dict)
        path = self.config.encoder_path
        if path:
            self._encoder_for_bundle[path] = bundle_encoder(
                path, save_directory, self._encoder_for_bundle.get(path)
            )

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *args, **kwargs):
        """LeRobot's loading; remembers where from, for what the checkpoint saved beside its weights (the
        postprocessor's action statistics that ``hold_after_plan`` reads) when config.pretrained_path is unset."""
        policy = super().from_pretrained(pretrained_name_or_path, *args, **kwargs)
        policy._loaded_from = str(pretrained_name_or_path)
        return policy

    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        """LeRobot's weight loading, less the copy of f_theta that checkpoints written before the bundling fix
        carry inside model.safetensors (``_encoder_for_bundle.*``, also in ``video_encoder/``): dropped, so
        loading them names no unexpected keys."""
        from lerobot.policies.utils import log_model_loading_keys
        from lerobot.utils.device_utils import resolve_safetensors_device
        from safetensors.torch import load_file

        state = load_file(model_file, device=resolve_safetensors_device(map_location))
        state = {key: value for key, value in state.items() if not key.startswith(f"{STALE_ENCODER_COPY}.")}
        missing, unexpected = model.load_state_dict(state, strict=strict)
        log_model_loading_keys(missing, unexpected)
        return model

    def get_optim_params(self) -> dict:
        return self.model.parameters()

    @property
    def acting_model(self) -> ViPModel:
        """The network inference runs: theta_ema when ema_decay > 0, else the trained weights theta."""
        return self.ema_model if self.ema_model is not None else self.model

    @torch.no_grad()
    def _update_ema(self) -> None:
        """theta_ema <- beta_t theta_ema + (1 - beta_t) theta (ViPConfig.ema_decay). Called by every training
        forward, i.e. before that step's optimiser update: theta_ema trails theta by one step."""
        t = int(self.ema_updates)
        beta = min(self.config.ema_decay, (1 + t) / (10 + t))
        for ema, trained in zip(self.ema_model.parameters(), self.model.parameters(), strict=True):
            ema.lerp_(trained, 1.0 - beta)
        for ema, trained in zip(self.ema_model.buffers(), self.model.buffers(), strict=True):
            ema.copy_(trained)
        self.ema_updates += 1

    def reset(self) -> None:
        """Call at every environment reset: drops queued actions."""
        self._action_queue: deque[Tensor] = deque(
            [], maxlen=self.config.n_action_steps * self.config.action_repeat
        )
        self._steps_since_reset = 0  # the clock of ``time_input``

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """(B, chunk_size, A) actions: the mean of the most probable Gaussian (the only one when
        action_components = 1), or a sample of the mixture if ``sample_actions``."""
        self.eval()
        mean, log_std, logits = self.acting_model(batch)  # (B, chunk, M, A) x 2, (B, chunk, M)
        if self.config.sample_actions:
            component = torch.distributions.Categorical(logits=logits).sample()  # (B, chunk)
            mean, log_std = pick_component(mean, component), pick_component(log_std, component)
            return mean + log_std.exp() * torch.randn_like(mean)
        return pick_component(mean, logits.argmax(-1))

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """One action (B, A) per call; a new chunk is predicted when the queue runs out: its first n_action_steps
        actions, each held for ``action_repeat`` calls."""
        self.eval()
        if self.config.time_input and TIMESTAMP not in batch:
            b = next(
                v for k, v in batch.items() if k.startswith("observation.") and isinstance(v, Tensor)
            ).shape[0]
            batch = {**batch, TIMESTAMP: torch.full((b,), self._steps_since_reset / self.config.fps)}
        self._steps_since_reset += 1
        if len(self._action_queue) == 0:
            chunk = self.predict_action_chunk(batch)[:, : self.config.n_action_steps]  # (B, n, A)
            repeat = self.config.action_repeat
            self._action_queue.extend(action for action in chunk.transpose(0, 1) for _ in range(repeat))
        action = self._action_queue.popleft()  # (B, A)
        if self.config.hold_after_plan and self._steps_since_reset > self.config.episode_horizon:
            action = self._held_still(action)  # step t = _steps_since_reset - 1 >= the plan's horizon
        return action

    def _zero_motion(self, action_stats: dict) -> Tensor:
        from lerobot_vip.hold_after_plan import normalised_zero_action

        return normalised_zero_action(action_stats, self.config.normalization_mapping["ACTION"])

    def _held_still(self, action: Tensor) -> Tensor:
        """``action`` (B, A) with the dimensions ``hold_dims`` at zero motion (ViPConfig.hold_after_plan)."""
        if self._rest_action is None:
            source = self.config.pretrained_path or self._loaded_from
            if not source:
                raise ValueError(
                    "ViPConfig.hold_after_plan needs the action statistics: make the policy from a dataset "
                    "(lerobot-train does) or load it from a checkpoint (--policy.path=...)."
                )
            from lerobot_vip.hold_after_plan import saved_action_statistics

            stats = saved_action_statistics(source, getattr(self.config, "pretrained_revision", None))
            self._rest_action = self._zero_motion(stats)
        dims = list(self.config.hold_dims)  # checked against the action's size by ViPConfig.validate_features
        held = action.clone()
        held[..., dims] = self._rest_action.to(action)[dims]
        return held

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """Negative log-likelihood of the dataset's action chunk under pi(. | s, e); padded steps are masked."""
        if self.ema_model is not None and self.training and torch.is_grad_enabled():
            self._update_ema()
        mean, log_std, logits = self.model(batch)  # (B, chunk, M, A) x 2, (B, chunk, M)
        target = batch[ACTION]
        if target.ndim == 2:  # chunk_size == 1 and no time axis
            target = target[:, None]
        per_step = mixture_nll(target, mean, log_std, logits)  # (B, chunk): of the full action vector
        valid = torch.ones(per_step.shape, dtype=per_step.dtype, device=per_step.device)
        if "action_is_pad" in batch:
            valid = (~batch["action_is_pad"]).to(per_step.dtype).reshape(per_step.shape)
        loss = (per_step * valid).sum() / valid.sum().clamp(min=1)
        with torch.no_grad():
            chosen = pick_component(mean, logits.argmax(-1))  # what inference executes
            mse = (((target - chosen) ** 2).mean(-1) * valid).sum() / valid.sum().clamp(min=1)
        return loss, {"nll": loss.item(), "action_mse": mse.item(), "mean_std": log_std.exp().mean().item()}


class ViPSpatialSoftmax(nn.Module):
    """Expected (x, y) image coordinates of each feature map: (B, C, H, W) -> (B, 2C)."""

    def forward(self, features: Tensor) -> Tensor:
        b, c, h, w = features.shape
        attention = features.flatten(2).softmax(-1)  # (B, C, H*W)
        ys = torch.linspace(-1, 1, h, device=features.device, dtype=features.dtype)
        xs = torch.linspace(-1, 1, w, device=features.device, dtype=features.dtype)
        grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
        grid = torch.stack([grid_x.reshape(-1), grid_y.reshape(-1)], dim=-1)  # (H*W, 2)
        return (attention @ grid).reshape(b, 2 * c)


class ViPImageEncoder(nn.Module):
    """A small conv net trained end to end with the policy (paper, TableTop): (B, 3, H, W) -> (B, F).

    3x3 convolutions with group norm, stride 2 in every layer but the last (96 px -> 12 px with the
    default four layers: cheap enough to train on a CPU), then spatial-softmax keypoints and global
    average features, projected to F = image_feature_dim.
    """

    def __init__(self, channels: tuple[int, ...], feature_dim: int):
        super().__init__()
        layers: list[nn.Module] = []
        in_ch = 3
        for i, out_ch in enumerate(channels):
            layers += [
                nn.Conv2d(in_ch, out_ch, 3, stride=2 if i < len(channels) - 1 else 1, padding=1),
                nn.GroupNorm(min(8, out_ch), out_ch),
                nn.Mish(),
            ]
            in_ch = out_ch
        self.conv = nn.Sequential(*layers)
        self.keypoints = ViPSpatialSoftmax()
        self.out = nn.Sequential(nn.Linear(3 * in_ch, feature_dim), nn.LayerNorm(feature_dim), nn.Mish())

    def forward(self, images: Tensor) -> Tensor:
        maps = self.conv(images)  # (B, C, H / 2^(L-1), W / 2^(L-1))
        pooled = maps.mean(dim=(2, 3))  # (B, C)
        return self.out(torch.cat([self.keypoints(maps), pooled], dim=-1))


class ViPValueEncoder(nn.Module):
    """g_psi of the key/value design: a standardised episode trajectory v^r (B, V) -> value code (B, value_dim)."""

    def __init__(self, in_dim: int, hidden_dim: int, value_dim: int):
        super().__init__()
        self.in_dim = in_dim
        self.net = nn.Sequential(
            nn.Linear(in_dim, hidden_dim), nn.LayerNorm(hidden_dim), nn.Mish(),
            nn.Linear(hidden_dim, value_dim), nn.LayerNorm(value_dim),
        )  # fmt: skip

    def forward(self, value: Tensor) -> Tensor:
        return self.net(value)


class ViPPlanLookahead(nn.Module):
    """Where the conditioned plan puts the hand Delta frames from now, relative to the hand (``plan_lookahead``).

    v: the aggregated value, standardised (B, V = P * S) or k of them concatenated (B, k * V) (code_mean: their
    mean plan is read); s_t: the normalised state (B, S); t: frames since the episode started (B, 1). The value is
    un-standardised with the library's mean/std, read as P points spread evenly over the episode horizon H (exact
    when every episode is H frames long, as TableTop play is), and interpolated at t + Delta (held at the last point
    past the end):

        out = (v(t + Delta) - s_t) / sigma_s for each Delta -> (B, len(Delta) * S), in the state's normalised units;
        with ``until`` (``plan_lookahead_until``) out = 0 from frame ``until`` on.

    The statistics are buffers, filled from the training dataset (``episode_values.plan_statistics``) and saved
    with the weights; a loaded checkpoint gets them from its model.safetensors.
    """

    def __init__(
        self, lookahead: tuple[int, ...], points: int, horizon: int, state_dim: int, stats=None,
        until: int | None = None,
    ):  # fmt: skip
        super().__init__()
        self.lookahead = tuple(lookahead)
        self.until = until  # from this frame on the output is 0 (plan_lookahead_until; None: never)
        self.points, self.horizon, self.state_dim = points, horizon, state_dim
        value_dim = points * state_dim
        for name, size, fill in (
            ("value_mean", value_dim, 0.0), ("value_std", value_dim, 1.0),
            ("state_mean", state_dim, 0.0), ("state_std", state_dim, 1.0),
        ):  # fmt: skip
            tensor = torch.full((size,), fill) if stats is None else stats[name].float().reshape(-1)
            if tensor.shape != (size,):
                raise ValueError(
                    f"plan_lookahead's {name} has shape {tuple(tensor.shape)}, expected ({size},)."
                )
            self.register_buffer(name, tensor.clone())
        # 1 once real statistics are in (from the dataset, or loaded with a checkpoint's weights)
        self.register_buffer("has_statistics", torch.tensor(stats is not None))

    def forward(self, value: Tensor, state: Tensor, frames: Tensor) -> Tensor:
        if not bool(self.has_statistics):
            raise RuntimeError(
                "plan_lookahead has no plan or state statistics: make the policy from its training dataset "
                "(ViPPolicy(config, dataset_meta=...), as lerobot-train does) or load a trained checkpoint."
            )
        b, v = value.shape[0], self.value_mean.shape[0]
        plan = value.reshape(b, -1, v).mean(1) * self.value_std + self.value_mean  # (B, V), the state's units
        plan = plan.reshape(b, self.points, self.state_dim)  # (B, P, S)
        eps = 1e-8  # LeRobot's normaliser: (x - mean) / (std + eps)
        hand = state * (self.state_std + eps) + self.state_mean  # (B, S), un-normalised
        outputs = []
        for delta in self.lookahead:
            # the plan's point index at frame t + Delta: P points over frames 0 .. H - 1
            u = ((frames.reshape(b) + delta) / max(self.horizon - 1, 1)).clamp(0, 1) * (self.points - 1)
            lower = u.floor().long().clamp(max=self.points - 2)  # (B,)
            w = (u - lower)[:, None]  # (B, 1)
            rows = torch.arange(b, device=value.device)
            point = plan[rows, lower] * (1 - w) + plan[rows, lower + 1] * w  # (B, S)
            outputs.append((point - hand) / (self.state_std + eps))
        out = torch.cat(outputs, dim=-1)
        if self.until is not None:  # only before frame `until` (a window's reach): zero after it
            before = frames.reshape(b, 1) < self.until - 0.5  # frames = t / T * H, a float near an integer
            out = out * before
        return out


class ViPModel(nn.Module):
    """The network behind :class:`ViPPolicy`: inputs dict -> a mixture of M = action_components Gaussians,
    (mean, log_std, logits): (B, chunk, M, A), (B, chunk, M, A), (B, chunk, M) (logits all 0 when M = 1)."""

    def __init__(self, config: ViPConfig, plan_stats: dict[str, Tensor] | None = None):
        super().__init__()
        self.config = config
        self.image_keys = config.used_image_keys
        self.state_keys = config.used_state_keys
        self.action_dim = int(config.action_feature.shape[-1])
        self.image_encoders = nn.ModuleDict(
            {
                key.replace(".", "_"): ViPImageEncoder(tuple(config.image_channels), config.image_feature_dim)
                for key in self.image_keys
            }
        )
        self.key_value = config.design == "key_value"
        # g_psi: the value code of the key/value design, learned with the policy (episode_values.py)
        self.value_encoder = (
            ViPValueEncoder(config.value_input_dim(), config.hidden_dim, config.value_dim)
            if self.key_value
            else None
        )
        # the plan's next points relative to the hand (plan_lookahead; statistics from the training dataset)
        self.plan_lookahead = (
            ViPPlanLookahead(
                tuple(config.plan_lookahead),
                config.value_points,
                config.episode_horizon,
                int(config.input_features[OBS_STATE].shape[-1]),
                plan_stats,
                until=config.plan_lookahead_until,
            )
            if config.plan_lookahead
            else None
        )
        conditioning_dim = config.value_dim if self.key_value else config.embedding_dim
        in_dim = len(self.image_keys) * config.image_feature_dim + config.state_input_dim() + conditioning_dim
        layers: list[nn.Module] = []
        for _ in range(config.n_hidden_layers):
            layers += [nn.Linear(in_dim, config.hidden_dim), nn.LayerNorm(config.hidden_dim), nn.Mish()]
            in_dim = config.hidden_dim
        self.trunk = nn.Sequential(*layers)
        # FiLM (film_conditioning): per trunk layer l, (gamma_l, beta_l) = W_l c, zero-initialised
        self.film = (
            nn.ModuleList(
                nn.Linear(conditioning_dim, 2 * config.hidden_dim) for _ in range(config.n_hidden_layers)
            )
            if config.film_conditioning
            else None
        )
        for film in self.film or []:
            nn.init.zeros_(film.weight)
            nn.init.zeros_(film.bias)
        self.embedding_dropout = nn.Dropout(config.embedding_dropout)
        self.components = config.action_components
        out_dim = config.chunk_size * self.components * self.action_dim
        self.mean_head = nn.Linear(in_dim, out_dim)
        self.log_std_head = nn.Linear(in_dim, out_dim)
        # the mixture weights pi (robomimic's GMM head); absent for one Gaussian, so such checkpoints keep
        # their weights' names and shapes
        self.logit_head = (
            nn.Linear(in_dim, config.chunk_size * self.components) if self.components > 1 else None
        )
        # Start at sigma = 1 (log_std = 0) in normalised action space: the squashed range below maps
        # x -> lo + (hi - lo) * (tanh(x) + 1) / 2, so x0 = atanh(-2 lo / (hi - lo) - 1).
        nn.init.zeros_(self.log_std_head.weight)
        lo, hi = config.log_std_min, config.log_std_max
        x0 = math.atanh(min(max(-2 * lo / (hi - lo) - 1, -0.999), 0.999))
        nn.init.constant_(self.log_std_head.bias, x0)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, Tensor]:
        conditioning = self._value_code(batch) if self.key_value else self._embedding(batch)
        parts = [self._last_step(batch[key]) for key in self.state_keys]
        # t / T (B, 1); plan_lookahead needs the clock (its config refuses time_input=False)
        phase = self._phase(batch) if self.config.time_input else None
        if phase is not None:
            parts.append(phase)
        if self.plan_lookahead is not None:
            frames = phase * self.config.episode_horizon  # (B, 1) frames since the start
            parts.append(
                self.plan_lookahead(
                    self._last_step(batch[OBS_EPISODE_VALUE]), self._last_step(batch[OBS_STATE]), frames
                )
            )
        for key in self.image_keys:
            images = self._last_step(batch[key], image=True)
            if self.training and self.config.image_shift > 0:
                images = random_shift(images, self.config.image_shift)
            parts.append(self.image_encoders[key.replace(".", "_")](images))
        conditioning = self.embedding_dropout(conditioning)
        parts.append(conditioning)
        h = self._trunk(torch.cat(parts, dim=-1), conditioning)
        b, chunk, m = h.shape[0], self.config.chunk_size, self.components
        mean = self.mean_head(h).view(b, chunk, m, self.action_dim)
        log_std = self.log_std_head(h).view(b, chunk, m, self.action_dim)
        # Soft clamp keeps gradients alive at the bounds (as in SAC/TD-MPC implementations).
        lo, hi = self.config.log_std_min, self.config.log_std_max
        log_std = lo + 0.5 * (hi - lo) * (torch.tanh(log_std) + 1)
        logits = (
            self.logit_head(h).view(b, chunk, m)
            if self.logit_head is not None
            else mean.new_zeros(b, chunk, 1)
        )
        return mean, log_std, logits

    def _trunk(self, x: Tensor, conditioning: Tensor) -> Tensor:
        """The MLP trunk (B, in) -> (B, hidden); with FiLM each layer's normalised features are modulated by the
        conditioning c (B, C): h (1 + gamma_l(c)) + beta_l(c), before the activation."""
        if self.film is None:
            return self.trunk(x)
        modules = list(self.trunk)
        for linear, norm, activation, film in zip(
            modules[0::3], modules[1::3], modules[2::3], self.film, strict=True
        ):
            gamma, beta = film(conditioning).chunk(2, dim=-1)  # (B, hidden) each
            x = activation(norm(linear(x)) * (1 + gamma) + beta)
        return x

    def _value_code(self, batch: dict[str, Tensor]) -> Tensor:
        """g_psi(v^r) (B, value_dim) of the key/value design."""
        if OBS_EPISODE_VALUE not in batch:
            raise KeyError(
                f"This ViP policy uses the key/value design but the batch has no '{OBS_EPISODE_VALUE}': run it "
                "through its saved preprocessor, which writes the retrieved episodes' value."
            )
        value = self._last_step(batch[OBS_EPISODE_VALUE])
        v = self.value_encoder.in_dim
        if value.shape[-1] % v != 0:
            raise ValueError(
                f"'{OBS_EPISODE_VALUE}' has dimension {value.shape[-1]} but this policy was trained on "
                f"{v}-d values (its value_representation's size, ViPConfig.value_input_dim), or k of them "
                "concatenated (code_mean)."
            )
        # (B, k * V) from the code_mean aggregate: k values, each encoded, the codes averaged; k = 1 otherwise
        codes = self.value_encoder(value.reshape(value.shape[0], -1, v))  # (B, k, value_dim)
        return codes.mean(1)

    def _embedding(self, batch: dict[str, Tensor]) -> Tensor:
        """e^r (B, D) of the paper's design."""
        if OBS_VIDEO_EMBEDDING not in batch:
            raise KeyError(
                f"The batch has no '{OBS_VIDEO_EMBEDDING}'. At inference the ViP preprocessor writes it from the "
                "prompt video: load the policy's saved preprocessor, and give it a prompt (--policy.prompt_video or "
                "--policy.prompt_set) or an observation that already carries an embedding."
            )
        embedding = batch[OBS_VIDEO_EMBEDDING]
        if embedding.ndim == 3:  # (B, 1, D) when an observation time axis is present
            embedding = embedding[:, -1]
        if embedding.shape[-1] != self.config.embedding_dim:
            raise ValueError(
                f"'{OBS_VIDEO_EMBEDDING}' has dimension {embedding.shape[-1]} but this policy was trained on "
                f"{self.config.embedding_dim}-d embeddings; use the encoder the training dataset was embedded with."
            )
        return embedding

    def _phase(self, batch: dict[str, Tensor]) -> Tensor:
        """t / episode_horizon (B, 1), t in frames since the episode started, from the batch's timestamp (s)."""
        if TIMESTAMP not in batch:
            raise KeyError(
                f"ViPConfig.time_input=True but the batch has no '{TIMESTAMP}': training batches carry the "
                "dataset's; at inference ViPPolicy.select_action adds its own clock."
            )
        t = torch.as_tensor(batch[TIMESTAMP], dtype=torch.float32).reshape(-1, 1)
        return torch.round(t * self.config.fps) / self.config.episode_horizon

    @staticmethod
    def _last_step(x: Tensor, image: bool = False) -> Tensor:
        """Drop an observation time axis if present: (B, T, ...) -> (B, ...)."""
        if (image and x.ndim == 5) or (not image and x.ndim == 3):
            return x[:, -1]
        return x


def random_shift(images: Tensor, pad: int) -> Tensor:
    """DrQ's augmentation: (B, C, H, W) padded by ``pad`` pixels (edge replicated), each image cropped back
    to H x W at its own random offset in [0, 2 pad]."""
    b, _, h, w = images.shape
    padded = nn.functional.pad(images, (pad, pad, pad, pad), mode="replicate")
    dy = torch.randint(0, 2 * pad + 1, (b,), device=images.device)
    dx = torch.randint(0, 2 * pad + 1, (b,), device=images.device)
    rows = (dy[:, None] + torch.arange(h, device=images.device)[None])[:, None, :, None]  # (B, 1, H, 1)
    cols = (dx[:, None] + torch.arange(w, device=images.device)[None])[:, None, None, :]  # (B, 1, 1, W)
    batch_index = torch.arange(b, device=images.device)[:, None, None, None]
    crops = padded.permute(0, 2, 3, 1)[batch_index, rows, cols].squeeze(1)  # (B, H, W, C)
    return crops.permute(
        0, 3, 1, 2
    ).contiguous()  # channels first in memory too: convolutions are slow otherwise


def gaussian_nll(target: Tensor, mean: Tensor, log_std: Tensor) -> Tensor:
    """Elementwise -log N(target | mean, exp(log_std)^2)."""
    return 0.5 * ((target - mean) / log_std.exp()) ** 2 + log_std + 0.5 * math.log(2 * math.pi)


def mixture_nll(target: Tensor, mean: Tensor, log_std: Tensor, logits: Tensor) -> Tensor:
    """-log sum_m pi_m N(target | mean_m, diag exp(log_std_m)^2) per step: target (B, chunk, A), mean and
    log_std (B, chunk, M, A), logits (B, chunk, M) -> (B, chunk). M = 1 is the Gaussian's summed NLL."""
    log_likelihood = -gaussian_nll(target[:, :, None], mean, log_std).sum(-1)  # (B, chunk, M)
    return -torch.logsumexp(logits.log_softmax(-1) + log_likelihood, dim=-1)


def pick_component(x: Tensor, component: Tensor) -> Tensor:
    """x (B, chunk, M, A) at the mixture component (B, chunk) of each step -> (B, chunk, A)."""
    index = component[..., None, None].expand(*component.shape, 1, x.shape[-1])
    return x.gather(2, index).squeeze(2)
