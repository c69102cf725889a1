"""Configuration of the ViP policy (paper III-B, III-C), registered in LeRobot as ``--policy.type=vip``.

Symbols of the paper and their fields:

| paper                         | here                                                        |
|-------------------------------|-------------------------------------------------------------|
| f_theta (video encoder)       | ``encoder_path`` (a saved :class:`VideoEncoder`)            |
| e^r = f_theta(x^r) per episode| dataset feature ``observation.video_embedding`` (D,)        |
| D^e (library of e^r_i)        | built from the training dataset, saved in the preprocessor  |
| d (similarity)                | ``similarity`` ("cosine")                                   |
| k (nearest neighbours)        | ``knn_k`` ("3%" of the library, or a count "10")           |
| x^h (human prompt video)      | ``prompt_video`` or ``prompt_set`` (task name -> video)     |
| pi_phi(a | s, e)              | :class:`ViPPolicy` (Gaussian / mixture head, -log-lik. loss)|
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim.optimizers import AdamWConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_vip.embedding_library import DEFAULT_KNN_K, SIMILARITIES, KnnK
from lerobot_vip.episode_values import (
    BY_DIMS_AGGREGATES,
    DESIGNS,
    VALUE_AGGREGATES,
    VALUE_REPRESENTATIONS,
    VALUE_SMOOTHING_SPACES,
    check_runup_progress,
    check_value_guidance,
)
from lerobot_vip.knn_index import INDEX_KINDS

OBS_VIDEO_EMBEDDING = "observation.video_embedding"
# "dvd": the pair discriminator ranks the library; "none": no translation, the policy is conditioned on the
# prompt's own embedding e^h (the paper's "Human video as input" baseline, out of the training distribution)
POLICY_SIMILARITIES = (*SIMILARITIES, "dvd", "none")


@PreTrainedConfig.register_subclass("vip")
@dataclass
class ViPConfig(PreTrainedConfig):
    """ViP: a behaviour-cloning policy conditioned on a video embedding, prompted by human videos.

    Args:
        n_obs_steps: observation steps given to the policy; ViP uses the current step only.
        chunk_size: actions predicted per forward pass (1 = one action per step, as in the paper).
        n_action_steps: actions executed from each predicted chunk before predicting again
            (<= chunk_size).
        action_repeat: inference only: each executed action is held for this many environment steps before the
            next one (1 = every step, the default). TableTop's random play holds one end-effector velocity for
            each 20-step segment (``envs/tabletop/behaviours.py``), so 20 queries the policy where play's
            segments start (steps 0, 20, 40) and holds its answer, as play did, instead of re-deciding the
            direction at every step.
        hold_after_plan: inference only (needs ``time_input``): from step ``episode_horizon`` on (the longest
            training episode, frames) the action dimensions ``hold_dims`` are commanded 0, the rest (TableTop's
            gripper) as the policy predicts them. A policy trained on 40-frame segment windows
            (``dataset_builders/build_segment_windows.py``) has a 40-step plan and a 60-step evaluation
            episode; past its clock it keeps moving and pushes the mug on sideways (docs/policy_ceiling.md,
            "k, and the end of the plan"). No effect where the training episodes are as long as the evaluation's.
        hold_dims: the action dimensions that are velocities, held at 0 by ``hold_after_plan`` (TableTop: the
            end effector's dx, dy, dz; the zero is read through the action's normalisation).
        use_images: use the dataset's camera features through an image encoder trained end to end
            (paper, TableTop). False gives the state-only policy.
        use_env_state: also feed ``observation.environment_state`` when the dataset has it (a privileged
            simulator state; off by default so results stay comparable to image-based ViP).
        image_channels: channels of the convolutional image encoder's layers (stride 2 in all but the last).
        image_feature_dim: size of each camera's feature after the image encoder.
        image_shift: training-time random-shift augmentation (DrQ): images are padded by this many pixels
            (edge replicated) and randomly cropped back; 0 turns it off.
        hidden_dim / n_hidden_layers: the MLP trunk over [image features, state, embedding].
        film_conditioning: also modulate every trunk layer by the conditioning (FiLM, Perez et al. 2018, as
            RT-1 and BC-Z condition on their task): h <- h (1 + gamma_l(c)) + beta_l(c) after each LayerNorm,
            gamma_l, beta_l linear in c (the embedding, or the value code) and zero-initialised, so training
            starts from the concatenation-only network; the conditioning stays concatenated to the input too.
        embedding_dropout: dropout on the video embedding during training (robustness to translated
            embeddings, which are means of k neighbours and so lie off the training points).
        log_std_min / log_std_max: bounds on the Gaussian head's log standard deviation.
        action_components: M, the Gaussians of the action head: 1 (default) is one Gaussian; M > 1 a mixture
            with learned weights (robomimic's GMM head), whose most probable component's mean is executed,
            so the policy can commit to one of several actions where one Gaussian would average them.
        sample_actions: sample a ~ pi(.|s, e) at inference instead of taking the mean.
        embedding_dim: D; 0 means "read it from the dataset's observation.video_embedding feature".
        time_input: also feed the policy the time since the episode started, t / episode_horizon (its
            own clock: the dataset's ``timestamp`` in training, the count of ``select_action`` calls since
            ``reset()`` at inference). Play is a sequence of timed segments, so a reactive policy that
            does not know t cannot tell which part of the conditioned episode it is in.
        fps / episode_horizon: frames per second and the longest episode (frames) of the training
            dataset, for the clock; 0 = read them from the dataset when the policy is made.
        knn_k: k of the k-NN translation: a share "3%" of the library (the default, measured:
            ``embedding_library.DEFAULT_KNN_K``; the paper: 1% TableTop, 0.5% Kitchen), a fraction "0.03" or
            a count "10".
        similarity: d in the k-NN search ("cosine" as in the paper, or "dot"), or "dvd": the DVD-style pair
            discriminator of ``dvd_path`` scores the prompt against every library episode's backbone features
            (precomputed when the processors are built, saved with the library) and the top k by logit are
            averaged (issue 10; the paper's "ViP (DVD similarity)" row). "none" skips the translation: the policy
            is handed the prompt's own embedding e^h = f_theta(x^h) (the paper's "Human video as input" baseline;
            paper design only).
        dvd_path: a ``train_encoder`` output folder holding ``dvd/`` (the discriminator) and
            ``backbone_cosine/`` (its feature encoder f^b); with it the library also stores f^b(x^r_i).
        index: how the library is searched: "auto" (exact up to 200k episodes, a FAISS IVF index above),
            "exact", "faiss_flat", "faiss_ivf" or "faiss_ivf_sq8" (``knn_index.py``); the index is built
            with the library, calibrated for this k, and saved in the checkpoint's preprocessor state.
        encoder_path: directory or Hub id of the video encoder f_theta used to embed prompt videos. It
            must be the encoder that embedded the training dataset.
        prompt_video: one prompt video (file, .npy or frame folder) used for every episode and task.
        prompt_set: JSON file mapping task names to prompt videos (a path or a list of paths, relative to
            the JSON file); the env's task name picks the prompt at evaluation time.
        prompt_index: which video to use when a prompt-set entry lists several.
        design: "key_value" (default: retrieval matches keys e^r, the policy is conditioned on g_psi(v^r), a
            code of the retrieved episodes' own robot trajectory learned with the policy;
            ``lerobot_vip/episode_values.py``) or "paper" (the paper's design: the policy is conditioned on
            e^r itself, the mean of the retrieved keys).
        value_key: the per-frame dataset feature whose trajectory is v^r (key/value design): the robot's own
            ``observation.state`` (default), or ``observation.environment_state``, the simulator's object
            poses: a privileged value (no real robot has it) that serves as an upper reference only. Several
            features joined by "+" are concatenated frame by frame (``observation.state+observation.environment_state``:
            the plan and what it did to the scene).
        value_points: frames of the episode's ``value_key`` trajectory in v^r (key/value design; 2 = first
            and last frame, i.e. what changed).
        value_representation: what v^r holds (key/value design): "trajectory" (default: ``value_points``
            resampled frames, a time-indexed plan), "occupancy" (order-free: where the hand went and which way
            it moved there, on ``occupancy_grid``; ``episode_values.occupancy_flow``) or "trajectory+occupancy"
            (the two side by side). The mean of k trajectories that make the same move at different times or from
            different sides points nowhere in particular; the mean of k occupancy-and-flow maps is the map of
            their pooled frames (docs/policy_ceiling.md, "An order-free value").
        occupancy_grid: cells per axis of the occupancy grid over the first len(grid) dimensions of
            ``value_key`` (TableTop: x, y, z of the end effector), spanning the library's 1st-99th percentile.
        value_dim: size of the value code g_psi(v^r) fed to the trunk (key/value design).
        value_aggregate: how the k retrieved values combine: "mean" (default, the paper's aggregate applied
            to values), "medoid" (the retrieved episode nearest the mean key) or "mode" (the mean of the half
            of the k values nearest their value-space medoid) or "median" (per number, the median of the k
            values, for the state dimensions ``value_median_dims``: robust to the few plans far from the rest) or
            "trimmed_mean" (per number, the mean of the middle half of the k values) or "geometric_median" (the
            k whole values weighted by Weiszfeld's 1 / distance to their geometric median over the numbers of
            ``value_median_dims``: robust like the median, and a weighted mean of whole plans) or "code_mean"
            (each value encoded by g_psi, the k codes averaged) (key/value design).
        value_median_dims: for value_aggregate="median" on a trajectory value, the state dimensions whose plan
            numbers take the median; every other number takes the mean. Default (0, 1, 2): TableTop's hand x, y, z,
            the gripper (bimodal in play, -1 or 1) by its mean; list every dimension for the median of every number.
            For "geometric_median", the dimensions whose numbers the distances are measured over (the weights then
            average every number). Inference only.
        value_guidance: g, inference only (key/value design): the aggregated value moved away from the library's
            mean value mu, mu + g (value - mu), as classifier-free guidance does; at translation precision p the
            retrieved mean is about p positives + (1 - p) library, so g > 1 lets a partly right retrieval act like a
            right one, and amplifies the k values' noise (docs/policy_ceiling.md, "Value guidance against partial
            precision"). 1 (default) = the aggregate itself.
        value_runup: d, inference only (key/value design, a trajectory value in the state's units): the aggregated
            plan's start moved d back along its own direction on ``value_runup_dims``, its end kept
            (``episode_values.run_up_plan``). The plans of k positives start where the object was met, so a
            policy that follows the aggregate ends its reach on the object instead of before it; TableTop: metres.
            0 (default) = off (docs/policy_ceiling.md, "A run-up before the plan").
        value_runup_dims: the state dimensions value_runup moves the plan on; default (0, 1), the hand's x, y.
        value_runup_progress: how much each point of the plan moves back, by its progress along the plan:
            "time" (default; evenly in time after the held start, the rule the 3 cm were chosen with) or
            "projection" (its projection on the plan's direction; session 46's goal measurement), equal for a
            straight plan at constant speed (docs/policy_ceiling.md, "The run-up's two rules").
        knn_smoothing: training on kNN-smoothed embeddings: the probability that a training sample's e^r is
            replaced by the mean of its episode's k nearest library neighbours (what retrieval hands over).
        value_smoothing: training on means of values (key/value design): the probability that a training
            sample's value v^r is replaced by the mean of the values of its episode's k nearest library episodes
            in value space (itself included; k = knn_k on the library). Retrieval hands the policy the mean of k
            values; trained on single values only, the policy meets means for the first time at test. Label-free:
            v^r is the robot's own trajectory.
        value_smoothing_space: where value_smoothing finds an episode's k neighbours: "value" (the default: the
            standardised trajectories themselves) or "scene_change" (a named variant: the episodes whose recorded
            object poses changed most alike, ``observation.environment_state`` at the last frame minus the first,
            in its own units; a mean of such neighbours is what retrieval at precision 1 hands over. No task
            label, but it reads the simulator's object poses, which a real robot would need an object tracker for).
        scene_change_dims: which dimensions of ``observation.environment_state`` the scene change compares (empty:
            all); TableTop: (0, 1, 2, 7, 8), the mug's position, the drawer and the faucet, not the mug's quaternion.
        plan_lookahead: frames Delta (key/value design, value_key in the state's units: observation.state, or a
            segment library's observation.segment_state): for each, the policy is
            also handed where the conditioned plan puts the hand Delta frames from now, relative to where it is:
            (v(t + Delta) - s_t) / sigma_s, v the aggregated value un-standardised to the state's units and
            interpolated in time, s_t the state, sigma_s its dataset std. Following the plan becomes an input
            instead of something the trunk must learn from a flat code (issue 9). Empty (default): off.
        plan_lookahead_until: with plan_lookahead, the frame from which its inputs are zero: the policy is told
            where the plan goes only before it (a segment window's reach, 20 frames: the hand led to where the plan
            starts), and acts on the plan's code alone after it. None (default): over the whole episode.
        ema_decay: an exponential moving average of the weights (Polyak averaging, as diffusion policies keep):
            0 turns it off; with beta = ema_decay > 0 every training step sets theta_ema <- beta_t theta_ema +
            (1 - beta_t) theta, beta_t = min(beta, (1 + t) / (10 + t)) (the usual warm-up), and inference runs
            theta_ema. The learning rate is constant, so the last iterate carries the noise of its last steps.
    """

    # Inputs / outputs
    n_obs_steps: int = 1
    chunk_size: int = 1
    n_action_steps: int = 1
    action_repeat: int = 1
    hold_after_plan: bool = False
    hold_dims: tuple[int, ...] = (0, 1, 2)

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MEAN_STD,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )

    # Architecture
    use_images: bool = True
    use_env_state: bool = False
    image_channels: tuple[int, ...] = (16, 32, 32, 32)
    image_feature_dim: int = 64
    image_shift: int = 0
    hidden_dim: int = 256
    n_hidden_layers: int = 3
    film_conditioning: bool = False
    embedding_dropout: float = 0.0
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    action_components: int = 1
    sample_actions: bool = False
    embedding_dim: int = 0
    time_input: bool = True  # measured better with the key/value design (docs/policy_ceiling.md, r5 on)
    fps: int = 0
    episode_horizon: int = 0

    # Retrieval (prompt-video preprocessor)
    knn_k: str = DEFAULT_KNN_K
    similarity: str = "cosine"
    dvd_path: str | None = None
    index: str = "auto"
    encoder_path: str | None = None
    prompt_video: str | None = None
    prompt_set: str | None = None
    prompt_index: int = 0

    # Library design (issue 9)
    # key_value is the default since two paired demo seeds (docs/results/benchmark_demo*): ViP (Oracle) 35 vs 20%,
    # ours 14 / 12 vs 5 / 3% (wild / workspace) against the paper's design; --policy.design=paper is the paper's
    design: str = "key_value"
    value_key: str = OBS_STATE
    value_points: int = 13
    value_representation: str = "trajectory"
    occupancy_grid: tuple[int, ...] = (8, 8, 2)
    value_dim: int = 64
    value_aggregate: str = "mean"
    value_guidance: float = 1.0
    value_median_dims: tuple[int, ...] = (0, 1, 2)
    value_runup: float = 0.0
    value_runup_dims: tuple[int, ...] = (0, 1)
    value_runup_progress: str = "time"
    knn_smoothing: float = 0.0
    value_smoothing: float = 0.0
    value_smoothing_space: str = "value"
    scene_change_dims: tuple[int, ...] = ()
    plan_lookahead: tuple[int, ...] = ()
    plan_lookahead_until: int | None = None
    ema_decay: float = 0.0

    # Training presets
    optimizer_lr: float = 3e-4
    optimizer_weight_decay: float = 1e-6
    optimizer_grad_clip_norm: float = 10.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.chunk_size < 1:
            raise ValueError(f"ViPConfig.chunk_size must be >= 1, got {self.chunk_size}.")
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(
                f"ViPConfig.n_action_steps must be in [1, chunk_size={self.chunk_size}], got {self.n_action_steps}."
            )
        if self.action_repeat < 1:
            raise ValueError(
                f"ViPConfig.action_repeat must be >= 1 (1 = a new action every step), got {self.action_repeat}."
            )
        if self.hold_after_plan and (not self.time_input or len(self.hold_dims) == 0):
            raise ValueError(
                "ViPConfig.hold_after_plan holds the action dimensions hold_dims at 0 once the clock passes the "
                f"training horizon: it needs time_input=True and at least one dimension (got time_input="
                f"{self.time_input}, hold_dims={list(self.hold_dims)})."
            )
        if self.n_obs_steps != 1:
            raise ValueError(
                f"ViPConfig.n_obs_steps must be 1 (the policy sees the current step), got {self.n_obs_steps}."
            )
        if self.similarity not in POLICY_SIMILARITIES:
            raise ValueError(
                f"ViPConfig.similarity={self.similarity!r} is not supported; choose one of {POLICY_SIMILARITIES}."
            )
        if self.similarity == "dvd" and not self.dvd_path:
            raise ValueError(
                "ViPConfig.similarity='dvd' needs the discriminator: --policy.dvd_path=<train_encoder output folder "
                "with dvd/ and backbone_cosine/>."
            )
        KnnK.parse(self.knn_k)  # raises with the accepted forms
        if self.index not in INDEX_KINDS:
            raise ValueError(
                f"ViPConfig.index={self.index!r} is not a library index; choose one of {INDEX_KINDS}."
            )
        if self.prompt_video and self.prompt_set:
            raise ValueError("Set either ViPConfig.prompt_video or ViPConfig.prompt_set, not both.")
        if self.prompt_index < 0:
            raise ValueError(f"ViPConfig.prompt_index must be >= 0, got {self.prompt_index}.")
        if not self.log_std_min < self.log_std_max:
            raise ValueError(
                f"ViPConfig.log_std_min ({self.log_std_min}) must be below log_std_max ({self.log_std_max})."
            )
        if self.action_components < 1:
            raise ValueError(
                f"ViPConfig.action_components must be >= 1 (1 = one Gaussian), got {self.action_components}."
            )
        if not 0.0 <= self.embedding_dropout < 1.0:
            raise ValueError(f"ViPConfig.embedding_dropout must be in [0, 1), got {self.embedding_dropout}.")
        if self.design not in DESIGNS:
            raise ValueError(f"ViPConfig.design={self.design!r} is not supported; choose one of {DESIGNS}.")
        if self.value_aggregate not in VALUE_AGGREGATES:
            raise ValueError(
                f"ViPConfig.value_aggregate={self.value_aggregate!r} is not supported; choose one of {VALUE_AGGREGATES}."
            )
        check_value_guidance(self.value_guidance, "ViPConfig")
        if self.value_guidance != 1.0 and self.value_aggregate == "code_mean":
            raise ValueError(
                "ViPConfig.value_guidance != 1 needs one aggregated value: value_aggregate='code_mean' hands the k "
                "values over separately; use another value_aggregate or value_guidance=1."
            )
        for name in ("knn_smoothing", "value_smoothing"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(
                    f"ViPConfig.{name} must be a probability in [0, 1], got {getattr(self, name)}."
                )
        if not self.value_runup >= 0:
            raise ValueError(
                f"ViPConfig.value_runup must be >= 0 (a distance; 0 = off), got {self.value_runup}."
            )
        check_runup_progress(self.value_runup_progress, "ViPConfig.value_runup_progress")
        if self.value_runup and (
            self.design != "key_value"
            or self.value_representation != "trajectory"
            or self.value_aggregate == "code_mean"
            or not self.value_runup_dims
        ):
            raise ValueError(
                "ViPConfig.value_runup moves an aggregated plan: it needs design='key_value', "
                "value_representation='trajectory', an aggregate other than 'code_mean' and value_runup_dims "
                f"(got design={self.design!r}, value_representation={self.value_representation!r}, "
                f"value_aggregate={self.value_aggregate!r}, value_runup_dims={list(self.value_runup_dims)})."
            )
        if self.value_points < 2 or self.value_dim < 1:
            raise ValueError(
                f"ViPConfig.value_points must be >= 2 and value_dim >= 1, got {self.value_points} and {self.value_dim}."
            )
        if self.value_representation not in VALUE_REPRESENTATIONS:
            raise ValueError(
                f"ViPConfig.value_representation={self.value_representation!r} is not supported; choose one of "
                f"{VALUE_REPRESENTATIONS}."
            )
        if "occupancy" in self.value_representation and (
            len(self.occupancy_grid) == 0 or min(self.occupancy_grid) < 1
        ):
            raise ValueError(
                f"ViPConfig.occupancy_grid must give >= 1 cells per axis, got {list(self.occupancy_grid)}."
            )
        if self.value_smoothing_space not in VALUE_SMOOTHING_SPACES:
            raise ValueError(
                f"ViPConfig.value_smoothing_space={self.value_smoothing_space!r} is not supported; choose one of "
                f"{VALUE_SMOOTHING_SPACES}."
            )
        if not 0.0 <= self.ema_decay < 1.0:
            raise ValueError(
                f"ViPConfig.ema_decay must be in [0, 1) (0 = no moving average of the weights), got {self.ema_decay}."
            )
        if self.plan_lookahead:
            if any(delta < 1 for delta in self.plan_lookahead):
                raise ValueError(
                    f"ViPConfig.plan_lookahead lists frames ahead, each >= 1; got {list(self.plan_lookahead)}."
                )
            if (
                self.design != "key_value"
                or "+" in self.value_key
                or not self.time_input
                or self.value_representation != "trajectory"
            ):
                raise ValueError(
                    "ViPConfig.plan_lookahead reads the plan at t + Delta in the state's units: it needs "
                    f"design='key_value', one state-shaped value_key ('{OBS_STATE}', or a segment library's "
                    "'observation.segment_state'), time_input=True and "
                    f"value_representation='trajectory' (got design={self.design!r}, value_key={self.value_key!r}, "
                    f"time_input={self.time_input}, value_representation={self.value_representation!r})."
                )
        if self.plan_lookahead_until is not None and (
            not self.plan_lookahead or self.plan_lookahead_until < 1
        ):
            raise ValueError(
                f"ViPConfig.plan_lookahead_until={self.plan_lookahead_until} is the frame from which plan_lookahead's "
                f"inputs are zero: give a frame >= 1 together with plan_lookahead (got {list(self.plan_lookahead)})."
            )
        if self.image_shift < 0:
            raise ValueError(f"ViPConfig.image_shift must be >= 0 pixels, got {self.image_shift}.")
        if len(self.image_channels) == 0:
            raise ValueError("ViPConfig.image_channels must list at least one layer width.")

    @property
    def knn(self) -> KnnK:
        return KnnK.parse(self.knn_k)

    # --- LeRobot hooks ---------------------------------------------------------------------------------
    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int] | None:
        # chunk_size 1 (the paper's, the default): no delta query, so LeRobotDataset reads the frame's own
        # action with its row, (A,) instead of (1, A) (the model adds the chunk axis; offset 0 is never padded,
        # so the loss is the same). LeRobot's delta query costs ~3/4 of a sample's loading time (8 -> 2 ms a
        # sample on the 10,000-episode play library): on 2 cores its data worker took a core from the update
        # (lerobot-train 1.2x faster without it; docs/policy_ceiling.md, "Training speed").
        return None if self.chunk_size == 1 else list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> None:
        return None

    @property
    def video_embedding_feature(self):
        return (self.input_features or {}).get(OBS_VIDEO_EMBEDDING)

    def validate_features(self) -> None:
        features = self.input_features or {}
        if OBS_VIDEO_EMBEDDING not in features:
            raise ValueError(
                f"The ViP policy needs the per-episode video embedding '{OBS_VIDEO_EMBEDDING}' among its inputs, "
                f"but the dataset provides {sorted(features)}. Embed the dataset's episodes first: "
                "python -m dataset_builders.embed_dataset --repo-id ... --encoder ..."
            )
        dim = features[OBS_VIDEO_EMBEDDING].shape[-1]
        if self.embedding_dim == 0:
            self.embedding_dim = int(dim)
        elif self.embedding_dim != dim:
            raise ValueError(
                f"ViPConfig.embedding_dim={self.embedding_dim} but the dataset's '{OBS_VIDEO_EMBEDDING}' has dimension "
                f"{dim}; drop --policy.embedding_dim or re-embed the dataset with a {self.embedding_dim}-d encoder."
            )
        if self.use_images and not self.image_features and OBS_STATE not in features:
            raise ValueError(
                "The ViP policy has neither camera features nor 'observation.state' to observe the robot; "
                f"the dataset provides {sorted(features)}."
            )
        if (
            not self.use_images
            and OBS_STATE not in features
            and not (self.use_env_state and OBS_ENV_STATE in features)
        ):
            raise ValueError(
                "ViPConfig.use_images=False (state-only policy) needs 'observation.state' (or "
                "'observation.environment_state' with use_env_state=True) in the dataset."
            )
        action = (self.output_features or {}).get(ACTION)
        action_dim = int(action.shape[-1]) if action is not None else None
        if self.hold_after_plan and action_dim and not all(0 <= d < action_dim for d in self.hold_dims):
            raise ValueError(
                f"ViPConfig.hold_dims={list(self.hold_dims)} names dimensions outside the {action_dim}-d action; "
                f"give indices in [0, {action_dim}) (TableTop: 0, 1, 2 = dx, dy, dz)."
            )
        missing = [key for key in self.value_keys if key not in features]
        if self.design == "key_value" and missing:
            raise ValueError(
                f"ViPConfig.design='key_value' reads each episode's value from its '{self.value_key}' trajectory "
                f"(--policy.value_key), but the dataset does not provide {missing} ({sorted(features)})."
            )
        value_size = sum(int(features[k].shape[-1]) for k in self.value_keys if k in features)
        # state dimensions named per plan point must exist: the median's, the run-up's (TableTop's hint in brackets)
        for name, used, hint in (
            ("value_median_dims", self.value_aggregate in BY_DIMS_AGGREGATES, "0, 1, 2 = the hand's x, y, z"),
            ("value_runup_dims", bool(self.value_runup), "0, 1 = the hand's x, y"),
        ):
            dims = getattr(self, name)
            if used and self.value_frame_dim and not all(0 <= d < self.value_frame_dim for d in dims):
                raise ValueError(
                    f"ViPConfig.{name}={list(dims)} names dimensions outside the {self.value_frame_dim} numbers per "
                    f"point of '{self.value_key}'; give indices in [0, {self.value_frame_dim}) (TableTop: {hint})."
                )
        if self.plan_lookahead and not missing and OBS_STATE in features:
            state_size = int(features[OBS_STATE].shape[-1])
            if value_size != state_size:
                raise ValueError(
                    f"ViPConfig.plan_lookahead compares the plan with the hand, but '{self.value_key}' has "
                    f"{value_size} dimensions and '{OBS_STATE}' {state_size}: give a value_key in the state's units "
                    f"('{OBS_STATE}' or 'observation.segment_state')."
                )
        if self.design == "key_value" and "occupancy" in self.value_representation and not missing:
            if len(self.occupancy_grid) > value_size:
                raise ValueError(
                    f"ViPConfig.occupancy_grid has {len(self.occupancy_grid)} axes, but '{self.value_key}' has only "
                    f"{value_size} dimensions; give at most {value_size} (TableTop's state: x, y, z, gripper)."
                )
        if self.output_features and ACTION not in self.output_features:
            raise ValueError(f"The ViP policy predicts '{ACTION}', which the dataset does not provide.")

    @property
    def used_image_keys(self) -> list[str]:
        return sorted(self.image_features) if self.use_images else []

    @property
    def used_state_keys(self) -> list[str]:
        """Vector inputs of the trunk besides the embedding, in a fixed order."""
        features = self.input_features or {}
        keys = [OBS_STATE] if OBS_STATE in features else []
        if self.use_env_state and OBS_ENV_STATE in features:
            keys.append(OBS_ENV_STATE)
        return keys

    @property
    def value_frame_dim(self) -> int:
        """S, the numbers per plan point of a trajectory value (the summed size of the ``value_key`` features);
        0 for another value representation or before the features are known."""
        features = self.input_features or {}
        if self.value_representation != "trajectory" or any(k not in features for k in self.value_keys):
            return 0
        return sum(int(features[k].shape[-1]) for k in self.value_keys)

    @property
    def value_keys(self) -> tuple[str, ...]:
        """The per-frame features of ``value_key`` ("a+b" -> ("a", "b")), concatenated in this order."""
        return tuple(self.value_key.split("+"))

    def value_input_dim(self) -> int:
        """V, the size of the raw value v^r (key/value design): value_points x the summed size of the ``value_key``
        features (trajectory), C * (1 + A) for an occupancy grid of C cells over A axes (occupancy), or their sum
        (trajectory+occupancy)."""
        size = 0
        if "trajectory" in self.value_representation:
            size += self.value_points * sum(int(self.input_features[k].shape[-1]) for k in self.value_keys)
        if "occupancy" in self.value_representation:
            size += math.prod(self.occupancy_grid) * (1 + len(self.occupancy_grid))
        return size

    def state_input_dim(self) -> int:
        """Vector inputs of the trunk besides the conditioning: the state keys, the clock, the plan lookaheads."""
        lookahead = (
            len(self.plan_lookahead) * int(self.input_features[OBS_STATE].shape[-1])
            if self.plan_lookahead
            else 0
        )
        return (
            sum(int(self.input_features[k].shape[-1]) for k in self.used_state_keys)
            + int(self.time_input)
            + lookahead
        )

    def read_clock_from_dataset(self, dataset_meta) -> None:
        """fps and episode_horizon from a LeRobotDatasetMetadata (for ``time_input``), where not set."""
        if not self.time_input or (self.fps and self.episode_horizon):
            return
        if dataset_meta is None:
            raise ValueError(
                "ViPConfig.time_input=True needs the dataset's fps and longest episode: make the policy from a "
                "dataset (lerobot-train does) or set --policy.fps and --policy.episode_horizon."
            )
        self.fps = self.fps or int(dataset_meta.fps)
        self.episode_horizon = self.episode_horizon or int(max(dataset_meta.episodes["length"]))
