"""Pre/post-processors of the ViP policy, with the prompt-video retrieval step (paper III-C).

Preprocessor: rename -> add batch dim -> **ViPPromptRetrievalStep** -> device -> normalise.
Postprocessor: unnormalise -> cpu.

The retrieval step turns a human prompt video x^h into the robot embedding the policy was trained
on: e^h = f_theta(x^h), then e^r = mean of the k library entries most similar to e^h (k-NN
regression over D^e, the per-episode embeddings of the training dataset). It writes e^r into
``observation.video_embedding`` of every observation. The library D^e is the step's state and is
saved with the checkpoint (``policy_preprocessor_step_*_vip_prompt_retrieval.safetensors``), so a
checkpoint published to the Hub carries it; the encoder travels as a reference (path or Hub id).

Normalisation runs after retrieval, so the translated embedding is normalised exactly like the
dataset embeddings were during training.

With ``design="key_value"`` (``episode_values.py``) the library also holds a value v^r per episode (the
episode's own robot trajectory, standardised here): retrieval still ranks episodes by their keys e^r, and the
step writes the aggregated value of the retrieved episodes into ``observation.episode_value`` beside the mean
key. During training it writes each sample's own episode value (looked up by ``episode_index``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import (
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
)
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines
from lerobot.utils.constants import OBS_STATE

from lerobot_vip.configuration_vip import OBS_VIDEO_EMBEDDING, ViPConfig
from lerobot_vip.embedding_library import DEFAULT_KNN_K, EmbeddingLibrary, KnnK
from lerobot_vip.embedding_provenance import check_encoder, read_embedding_record
from lerobot_vip.episode_values import (
    DESIGNS,
    OBS_EPISODE_VALUE,
    VALUE_AGGREGATES,
    VALUE_SMOOTHING_SPACES,
    check_runup_progress,
    check_value_guidance,
    episode_values_from_dataset_root,
    scene_changes_from_dataset_root,
    standardise,
)
from lerobot_vip.knn_index import FaissIndex
from lerobot_vip.prompts import PromptSet, PromptSetError
from lerobot_vip.similarity.dvd import DVDLibraryScorer
from lerobot_vip.video_io import read_prompt_clip

logger = logging.getLogger(__name__)

RETRIEVAL_SETTINGS = (
    "encoder_path",
    "prompt_video",
    "prompt_set",
    "prompt_index",
    "knn_k",
    "similarity",
    "dvd_path",
    "value_aggregate",
    "value_guidance",
    "value_median_dims",
    "value_frame_dim",
    "value_runup",
    "value_runup_dims",
    "value_runup_progress",
)


def _median_dims(settings: dict[str, Any]) -> tuple[int, ...] | None:
    """The settings' value_median_dims as a tuple (a saved step or a CLI override may give a list), or None."""
    dims = settings["value_median_dims"]
    return None if dims is None else tuple(dims)


def _runup(settings: dict[str, Any]) -> tuple[float, tuple[int, ...], str]:
    """The settings' run-up distance, dimensions and progress rule (a step saved before they existed has none:
    0, (0, 1), "time")."""
    return (
        float(settings.get("value_runup") or 0.0),
        tuple(settings.get("value_runup_dims") or (0, 1)),
        str(settings.get("value_runup_progress") or "time"),
    )


# Retrieval settings of the most recently loaded ViPPolicy checkpoint in this process. `lerobot-eval
# --policy.path=... --policy.prompt_set=...` builds the policy from the CLI-overridden config, then loads the
# saved preprocessor, whose step config was frozen at training time and which LeRobot builds without the
# policy's config. The first step built after a policy is loaded (its own preprocessor, in every LeRobot
# loading path) takes these and keeps them; they are then cleared, so a pipeline loaded later without a policy
# never inherits another checkpoint's prompt or encoder, and loading another checkpoint changes neither the
# first step's settings nor its translations.
_LAST_LOADED_POLICY_SETTINGS: dict[str, Any] = {}


def publish_policy_retrieval_settings(config: ViPConfig, encoder_path: str | None = None) -> None:
    """Called by ViPPolicy.__init__ for a loaded checkpoint: hand its prompt/encoder settings to the next
    retrieval step built in this process (its saved preprocessor); ``encoder_path``, the checkpoint's own copy
    of f_theta when it has one, replaces the config's."""
    _LAST_LOADED_POLICY_SETTINGS.clear()
    _LAST_LOADED_POLICY_SETTINGS.update({name: getattr(config, name) for name in RETRIEVAL_SETTINGS})
    if encoder_path:
        _LAST_LOADED_POLICY_SETTINGS["encoder_path"] = encoder_path


@ProcessorStepRegistry.register(name="vip_prompt_retrieval")
@dataclass
class ViPPromptRetrievalStep(ProcessorStep):
    """Write the k-NN robot embedding e^r for the prompt video into every observation.

    - An observation that already has ``observation.video_embedding`` passes through unchanged (training
      batches, oracle or robot-video prompts); with the key/value design a training batch also gets each
      sample's own episode value (by ``episode_index``), unless it carries ``observation.episode_value``.
    - Otherwise the prompt comes from ``prompt_set`` (looked up by the transition's ``task``) or
      ``prompt_video``; it is encoded once and its translation cached per video file.

    Attributes:
        embedding_dim: D, the policy's embedding size (checked against library and encoder).
        knn_k: "3%" (fraction of the library; the default), "0.03" or a count "10".
        similarity: "cosine" or "dot" (k-NN over the library's keys), "dvd" (``dvd_path``'s discriminator
            ranks the library by its saved backbone features ``dvd_features``), or "none" (no translation: the
            prompt's own embedding e^h, the paper's "Human video as input" baseline).
        dvd_path: train_encoder output folder with ``dvd/`` and ``backbone_cosine/`` (see ViPConfig).
        index: library search, "auto" / "exact" / a FAISS kind (``knn_index.INDEX_KINDS``); a built index is
            saved in the step's state and reloaded as it is.
        encoder_path: directory or Hub id of f_theta; loaded on first use.
        prompt_video / prompt_set / prompt_index: where x^h comes from (see lerobot_vip.prompts).
        use_policy_settings: when built, copy the retrieval settings of the ViPPolicy checkpoint loaded last
            in this process (so CLI overrides of a loaded checkpoint reach its saved step); the copy is the
            step's own, later loads do not change it. ``make_vip_pre_post_processors`` builds steps that
            take their settings from the config they are given instead.
        design: "paper" (the policy gets the mean key) or "key_value" (it also gets an aggregated value).
        value_aggregate: "medoid", "mean", "mode", "median", "trimmed_mean", "geometric_median" or "code_mean"
            (``episode_values.VALUE_AGGREGATES``), key/value design only.
        value_median_dims, value_frame_dim: for "median", the state dimensions whose plan numbers take the median
            (the rest the mean; for "geometric_median", the numbers its distances are measured over) and S, the
            numbers per plan point (``ViPConfig.value_median_dims``, ``ViPConfig.value_frame_dim``); None / 0:
            every number.
        value_guidance: g, the aggregated value moved away from the library's mean value mu, mu + g (value - mu)
            (``episode_values.guide_value``; 1 = the aggregate itself), key/value design only.
        value_runup, value_runup_dims: d (the value's units, metres in TableTop) and the dimensions it acts on:
            the aggregated plan's start moved d back along its own direction (``episode_values.run_up_plan``;
            0 = off), needing the library's value statistics (saved with the library since they were kept).
        value_runup_progress: how far along the plan each point counts for the run-up, "time" or "projection"
            (``episode_values.RUN_UP_PROGRESS``).
        knn_smoothing: training only (batches with ``episode_index``): the probability that a sample's e^r is
            replaced by the mean of its episode's k nearest library neighbours, what retrieval hands over.
        value_smoothing: training only, key/value design: the probability that a sample's value v^r is replaced
            by the mean of its episode's k nearest library values (Euclidean on the standardised values).
        value_smoothing_space: "value" or "scene_change" (the neighbours by ``scene_changes``; ViPConfig).
        scene_changes: (N, E) object-pose changes in library row order, training only (not saved).
        library: D^e (and the values), built from the training dataset; saved as the step's state.
    """

    embedding_dim: int = 0
    knn_k: str = DEFAULT_KNN_K
    similarity: str = "cosine"
    dvd_path: str | None = None
    index: str = "auto"
    encoder_path: str | None = None
    prompt_video: str | None = None
    prompt_set: str | None = None
    prompt_index: int = 0
    use_policy_settings: bool = True
    design: str = "paper"
    value_aggregate: str = "medoid"
    value_guidance: float = 1.0
    # None / 0 (every number's median) is also what a step saved before these settings existed loads with
    value_median_dims: tuple[int, ...] | None = None
    value_frame_dim: int = 0
    value_runup: float = 0.0
    value_runup_dims: tuple[int, ...] = (0, 1)
    value_runup_progress: str = "time"
    knn_smoothing: float = 0.0
    value_smoothing: float = 0.0
    value_smoothing_space: str = "value"
    library: EmbeddingLibrary | None = field(default=None, repr=False)
    scene_changes: torch.Tensor | None = field(default=None, repr=False)
    # (N, R) backbone features f^b(x^r_i) in library row order, for similarity="dvd", and the fingerprint of the
    # feature encoder that computed them (VideoEncoder.fingerprint)
    dvd_features: torch.Tensor | None = field(default=None, repr=False)
    dvd_features_encoder: str | None = field(default=None, repr=False)
    # fingerprint of f_theta, the encoder that embedded the library (the dataset's meta/vip_embedding.json):
    # the prompt encoder must match it (lerobot_vip/embedding_provenance.py)
    library_encoder: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._dvd: tuple[str, Any, Any] | None = None  # (dvd_path, feature encoder, DVDLibraryScorer)
        self._encoder = None
        self._encoder_loaded_from: str | None = None
        self._cache: dict[tuple, dict[str, torch.Tensor]] = {}
        self._neighbourhood_means: torch.Tensor | None = None  # (N, D), for knn_smoothing
        self._value_neighbourhood_means: torch.Tensor | None = None  # (N, V), for value_smoothing
        self._policy_settings = dict(_LAST_LOADED_POLICY_SETTINGS) if self.use_policy_settings else {}
        if self.use_policy_settings:
            _LAST_LOADED_POLICY_SETTINGS.clear()  # taken by this step only
        KnnK.parse(self.knn_k)
        for name in ("knn_smoothing", "value_smoothing"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {getattr(self, name)}.")
        if self.design not in DESIGNS:
            raise ValueError(f"ViPPromptRetrievalStep.design={self.design!r}: choose one of {DESIGNS}.")
        if self.value_aggregate not in VALUE_AGGREGATES:
            raise ValueError(
                f"ViPPromptRetrievalStep.value_aggregate={self.value_aggregate!r}: choose one of {VALUE_AGGREGATES}."
            )
        check_value_guidance(self.value_guidance, "ViPPromptRetrievalStep")
        if not self.value_runup >= 0:
            raise ValueError(
                f"ViPPromptRetrievalStep.value_runup must be >= 0 (a distance; 0 = off), got {self.value_runup}."
            )
        check_runup_progress(self.value_runup_progress, "ViPPromptRetrievalStep.value_runup_progress")
        if self.value_smoothing_space not in VALUE_SMOOTHING_SPACES:
            raise ValueError(
                f"ViPPromptRetrievalStep.value_smoothing_space={self.value_smoothing_space!r}: choose one of "
                f"{VALUE_SMOOTHING_SPACES}."
            )
        if self.library is not None:
            self._check_library_dim(self.library)

    # --- settings -------------------------------------------------------------------------------------
    def settings(self) -> dict[str, Any]:
        own = {name: getattr(self, name) for name in RETRIEVAL_SETTINGS}
        own.update({k: v for k, v in self._policy_settings.items() if v is not None})
        return own

    # --- ProcessorStep API ----------------------------------------------------------------------------
    def __call__(self, transition: EnvTransition) -> EnvTransition:
        observation = transition.get(TransitionKey.OBSERVATION)
        if observation is None:
            return transition
        if OBS_VIDEO_EMBEDDING in observation:
            transition = _batched_embedding(transition, observation)
            if self.knn_smoothing > 0 and "episode_index" in (
                transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
            ):
                transition = self._smoothed_training_embeddings(transition)
            if self.design == "key_value" and OBS_EPISODE_VALUE not in observation:
                transition = self._with_own_episode_values(transition)
            return transition
        batch_size = _batch_size(observation)
        complementary = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
        tasks = complementary.get("task")
        if isinstance(tasks, str) or tasks is None:
            tasks = [tasks] * batch_size
        if len(tasks) != batch_size:
            raise ValueError(f"Got {len(tasks)} task names for a batch of {batch_size} observations.")
        conditionings = [self.conditioning_for_task(task) for task in tasks]
        observation = dict(observation)
        for name in conditionings[0]:
            observation[name] = torch.stack([c[name] for c in conditionings])  # (B, D) / (B, V)
        new_transition = dict(transition)
        new_transition[TransitionKey.OBSERVATION] = observation
        return new_transition

    def embedding_for_task(self, task: str | None) -> torch.Tensor:
        """e^r (D,) for the prompt of ``task`` (or the single prompt video)."""
        return self.conditioning_for_task(task)[OBS_VIDEO_EMBEDDING]

    def conditioning_for_task(self, task: str | None) -> dict[str, torch.Tensor]:
        """What the policy gets for the prompt of ``task``: {e^r (D,)[, value (V,)]}, cached per prompt video."""
        s = self.settings()
        video_path = self._prompt_path(task, s)
        key = (
            str(video_path),
            s["knn_k"],
            s["similarity"],
            s["encoder_path"],
            s["value_aggregate"],
            s["value_guidance"],
            _median_dims(s),
            _runup(s),
            s["dvd_path"],
        )
        if key not in self._cache:
            self._cache[key] = self.translate_video(video_path, s)
        return self._cache[key]

    def translate_video(
        self, video_path: str | Path, s: dict[str, Any] | None = None
    ) -> dict[str, torch.Tensor]:
        """Encode a prompt video and return what its k-NN retrieval in the library hands the policy."""
        s = s or self.settings()
        if s["similarity"] == "none":  # "Human video as input": e^h itself, no library
            if self.design != "paper":
                raise ValueError(
                    "similarity='none' (the prompt's own embedding as the conditioning) works with the paper design "
                    f"only: this checkpoint's design is {self.design!r}, whose policy needs a retrieved episode's value."
                )
            encoder = self._get_encoder(s["encoder_path"])
            logger.info("ViP: prompt %s -> its own embedding (no translation)", video_path)
            return {OBS_VIDEO_EMBEDDING: torch.from_numpy(_encode_prompt(encoder, video_path))}
        return self.conditioning_for_rows(self.retrieve_rows(video_path, s), s)

    def retrieve_rows(self, video_path: str | Path, s: dict[str, Any] | None = None) -> torch.Tensor:
        """The (k,) library rows a prompt video retrieves: the top k by d(f_theta(x^h), e^r_i), or by the DVD
        discriminator's logit on backbone features for similarity="dvd"."""
        s = s or self.settings()
        library = self._require_library(s["similarity"])
        k = KnnK.parse(s["knn_k"]).resolve(len(library))
        if s["similarity"] == "dvd":
            features_encoder, scorer = self._get_dvd(s["dvd_path"])
            features = torch.from_numpy(_encode_prompt(features_encoder, video_path))  # f^b(x^h) (R,)
            logger.info("ViP: prompt %s -> DVD top %d of %d library episodes", video_path, k, len(library))
            return scorer.top_k(features, k)
        if s["similarity"] == "none":
            raise ValueError(
                "similarity='none' retrieves nothing: the prompt's own embedding is the conditioning."
            )
        encoder = self._get_encoder(s["encoder_path"])
        prompt_embedding = torch.from_numpy(_encode_prompt(encoder, video_path))
        logger.info("ViP: prompt %s -> k-NN mean of %d / %d library embeddings", video_path, k, len(library))
        return library.topk_set(prompt_embedding, k)

    def conditioning_for_rows(
        self, rows: torch.Tensor, s: dict[str, Any] | None = None
    ) -> dict[str, torch.Tensor]:
        """What retrieving the library ``rows`` (k,) hands the policy (retrieval and the oracle conditions alike)."""
        s = s or self.settings()
        library = self._require_library(s["similarity"])
        runup, runup_dims, runup_progress = _runup(s)
        embedding, value = library.conditioning(
            rows,
            s["value_aggregate"],
            s["value_guidance"],
            _median_dims(s),
            int(s["value_frame_dim"] or 0),
            runup,
            runup_dims,
            runup_progress,
        )
        if self.design == "key_value":
            if value is None:
                raise ValueError(
                    "This ViP preprocessor uses the key/value design but its library holds no values: build it from "
                    "the training dataset with design='key_value' (make_vip_pre_post_processors does)."
                )
            return {OBS_VIDEO_EMBEDDING: embedding, OBS_EPISODE_VALUE: value}
        return {OBS_VIDEO_EMBEDDING: embedding}

    def _smoothed_training_embeddings(self, transition: EnvTransition) -> EnvTransition:
        """knn_smoothing: each sample's e^r, with probability knn_smoothing, becomes the mean of its episode's k
        nearest library neighbours (k = knn_k on the library)."""
        library = self._require_library(self.similarity)
        if self._neighbourhood_means is None:
            k = KnnK.parse(self.knn_k).resolve(len(library))
            self._neighbourhood_means = library.neighbourhood_means(k)
        observation = dict(transition[TransitionKey.OBSERVATION])
        embedding = observation[OBS_VIDEO_EMBEDDING]  # (B, D)
        rows = library.rows_of_episodes(
            torch.as_tensor(transition[TransitionKey.COMPLEMENTARY_DATA]["episode_index"])
        )
        smoothed = self._neighbourhood_means.index_select(0, rows).to(embedding.device, embedding.dtype)
        replace = torch.rand(len(rows), device=embedding.device) < self.knn_smoothing  # (B,)
        observation[OBS_VIDEO_EMBEDDING] = torch.where(replace[:, None], smoothed, embedding)
        return {**transition, TransitionKey.OBSERVATION: observation}

    def _with_own_episode_values(self, transition: EnvTransition) -> EnvTransition:
        """Training batches of the key/value design: each sample's own episode value v^r, by ``episode_index``."""
        complementary = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
        episodes = complementary.get("episode_index")
        if episodes is None:
            raise KeyError(
                f"The key/value design needs '{OBS_EPISODE_VALUE}' or the batch's 'episode_index' to look it up; a "
                "batch that carries its own embedding (an oracle) must carry its value too."
            )
        library = self._require_library(self.similarity)
        if library.values is None:
            raise ValueError("The key/value design's library holds no values (see conditioning_for_rows).")
        rows = library.rows_of_episodes(torch.as_tensor(episodes))
        values = library.values.index_select(0, rows)  # (B, V)
        if self.value_smoothing > 0:  # training on means of values, as retrieval hands them over
            if self._value_neighbourhood_means is None:
                k = KnnK.parse(self.knn_k).resolve(len(library))
                if self.value_smoothing_space == "scene_change" and self.scene_changes is None:
                    raise ValueError(
                        "value_smoothing_space='scene_change' needs the training dataset's scene changes: build the "
                        "preprocessor with make_vip_pre_post_processors and the dataset's metadata."
                    )
                space = self.scene_changes if self.value_smoothing_space == "scene_change" else None
                self._value_neighbourhood_means = library.value_neighbourhood_means(k, space=space)
            smoothed = self._value_neighbourhood_means.index_select(0, rows)
            replace = torch.rand(len(rows)) < self.value_smoothing  # (B,)
            values = torch.where(replace[:, None], smoothed, values)
        observation = dict(transition[TransitionKey.OBSERVATION])
        embedding = observation[OBS_VIDEO_EMBEDDING]
        observation[OBS_EPISODE_VALUE] = (
            values.to(embedding.device) if isinstance(embedding, torch.Tensor) else values
        )
        return {**transition, TransitionKey.OBSERVATION: observation}

    def get_config(self) -> dict[str, Any]:
        return {
            "embedding_dim": self.embedding_dim,
            "knn_k": self.knn_k,
            "similarity": self.similarity,
            "dvd_path": self.dvd_path,
            "index": self.index,
            "encoder_path": self.encoder_path,
            "prompt_video": self.prompt_video,
            "prompt_set": self.prompt_set,
            "prompt_index": self.prompt_index,
            "use_policy_settings": self.use_policy_settings,
            "design": self.design,
            "value_aggregate": self.value_aggregate,
            "value_guidance": self.value_guidance,
            "value_median_dims": None if self.value_median_dims is None else list(self.value_median_dims),
            "value_frame_dim": self.value_frame_dim,
            "value_runup": self.value_runup,
            "value_runup_dims": list(self.value_runup_dims),
            "value_runup_progress": self.value_runup_progress,
            "knn_smoothing": self.knn_smoothing,
            "value_smoothing": self.value_smoothing,
            "value_smoothing_space": self.value_smoothing_space,
        }

    def state_dict(self) -> dict[str, torch.Tensor]:
        if self.library is None:
            return {}
        state = {
            "library_embeddings": self.library.embeddings,
            "library_episode_index": self.library.episode_index,
        }
        if self.library.values is not None:
            state["library_values"] = self.library.values
        if self.library.value_mean is not None:
            state["library_value_mean"] = self.library.value_mean
            state["library_value_std"] = self.library.value_std
        if self.library.index is not None:
            state.update(self.library.index.to_state())
        if self.dvd_features is not None:
            state["library_dvd_features"] = self.dvd_features
            if self.dvd_features_encoder:
                state["library_dvd_features_encoder"] = _text_tensor(self.dvd_features_encoder)
        if self.library_encoder:
            state["library_encoder_fingerprint"] = _text_tensor(self.library_encoder)
        return state

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        if "library_embeddings" not in state:
            self.library = None
            return
        saved_index = FaissIndex.from_state(state) if "library_index" in state else None
        library = EmbeddingLibrary(
            state["library_embeddings"],
            state.get("library_episode_index"),
            similarity=search_similarity(self.similarity),
            values=state.get("library_values"),
            index=saved_index or self.index,
            index_k=KnnK.parse(self.knn_k).resolve(len(state["library_embeddings"])),
            value_mean=state.get("library_value_mean"),
            value_std=state.get("library_value_std"),
        )
        self._check_library_dim(library)
        self.library = library
        self.dvd_features = state.get("library_dvd_features")
        self.dvd_features_encoder = _tensor_text(state.get("library_dvd_features_encoder"))
        self.library_encoder = _tensor_text(state.get("library_encoder_fingerprint"))
        self._dvd = None
        self._cache.clear()

    def reset(self) -> None:
        """Kept between episodes on purpose: the translation of a prompt does not change."""

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        obs = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        obs.setdefault(
            OBS_VIDEO_EMBEDDING, PolicyFeature(type=FeatureType.STATE, shape=(self.embedding_dim,))
        )
        if self.design == "key_value" and self.library is not None and self.library.values is not None:
            obs.setdefault(
                OBS_EPISODE_VALUE,
                PolicyFeature(type=FeatureType.STATE, shape=(self.library.values.shape[1],)),
            )
        return {**features, PipelineFeatureType.OBSERVATION: obs}

    # --- helpers --------------------------------------------------------------------------------------
    def _prompt_path(self, task: str | None, s: dict[str, Any]) -> Path:
        if s["prompt_set"]:
            if task is None:
                raise PromptSetError(
                    "A prompt set is configured but the observation carries no 'task' name to look it up; "
                    "pass the task (lerobot-eval does this from the env) or use --policy.prompt_video."
                )
            return PromptSet.from_json(s["prompt_set"]).video_for(task, int(s["prompt_index"]))
        if s["prompt_video"]:
            return Path(s["prompt_video"]).expanduser()
        raise ValueError(
            f"The observation has no '{OBS_VIDEO_EMBEDDING}' and no prompt is configured. Pass a human prompt video "
            "(--policy.prompt_video=PATH) or a prompt set mapping task names to videos (--policy.prompt_set=JSON)."
        )

    def _require_library(self, similarity: str) -> EmbeddingLibrary:
        if self.library is None or len(self.library) == 0:
            raise ValueError(
                "The ViP preprocessor has no embedding library: build the processors with the training dataset's "
                "metadata (lerobot-train does this) or load a checkpoint trained with lerobot_vip."
            )
        # "dvd": the discriminator ranks the rows; "none": nothing is searched. The keys' own search is unused.
        if similarity in ("dvd", "none"):
            return self.library
        if self.library.similarity != similarity:
            self.library = self.library.with_similarity(similarity)
        return self.library

    def _get_dvd(self, dvd_path: str | None):
        """(feature encoder f^b, DVDLibraryScorer over the library's saved features) for ``dvd_path``."""
        if self._dvd is None or self._dvd[0] != dvd_path:
            if self.dvd_features is None:
                raise ValueError(
                    "similarity='dvd' needs the library's backbone features, which this checkpoint does not hold: "
                    "train it with --policy.dvd_path=<train_encoder output> (the features are computed then)."
                )
            features_encoder, dvd = load_dvd(dvd_path)
            if self.dvd_features_encoder and features_encoder.fingerprint() != self.dvd_features_encoder:
                raise ValueError(
                    f"The library's DVD features were computed by another feature encoder than '{dvd_path}/backbone_cosine' "
                    "(its weights differ): use the --policy.dvd_path the policy was trained with."
                )
            self._dvd = (dvd_path, features_encoder, DVDLibraryScorer(dvd, self.dvd_features))
        return self._dvd[1], self._dvd[2]

    def _get_encoder(self, encoder_path: str | None):
        from lerobot_vip.encoders import load_video_encoder

        if not encoder_path:
            raise ValueError(
                "No video encoder configured to embed the prompt video: pass --policy.encoder_path=DIR_OR_HUB_ID, "
                "the encoder that embedded the training dataset."
            )
        if self._encoder is None or self._encoder_loaded_from != encoder_path:
            encoder = load_video_encoder(encoder_path, expected_dim=self.embedding_dim or None)
            check_encoder(self.library_encoder, encoder, str(encoder_path), "this policy's embedding library")
            self._encoder = encoder
            self._encoder_loaded_from = encoder_path
        return self._encoder

    def _check_library_dim(self, library: EmbeddingLibrary) -> None:
        if self.embedding_dim and library.dim != self.embedding_dim:
            raise ValueError(
                f"The embedding library holds {library.dim}-d embeddings but the policy uses {self.embedding_dim}-d "
                "ones; the library and the policy must come from the same dataset."
            )


def _text_tensor(text: str) -> torch.Tensor:
    """A string as a uint8 tensor (processor state holds tensors only)."""
    return torch.from_numpy(np.frombuffer(text.encode(), dtype=np.uint8).copy())


def _tensor_text(tensor: torch.Tensor | None) -> str | None:
    return bytes(tensor.numpy().tobytes()).decode() if tensor is not None else None


def _batched_embedding(transition: EnvTransition, observation: dict[str, Any]) -> EnvTransition:
    """An observation that carries its own e^r (oracle or robot-video prompts): pass it through, batched
    like the rest. LeRobot's batch step adds the batch axis to states and images only, so a single
    sample's (D,) embedding arrives unbatched; it becomes (1, D) when the state is batched."""
    embedding = observation[OBS_VIDEO_EMBEDDING]
    if not isinstance(embedding, torch.Tensor):
        embedding = torch.as_tensor(embedding, dtype=torch.float32)
    state = observation.get(OBS_STATE)
    if embedding.ndim == 1 and (state is None or (isinstance(state, torch.Tensor) and state.ndim >= 2)):
        embedding = embedding.unsqueeze(0)
    if embedding is observation[OBS_VIDEO_EMBEDDING]:
        return transition
    new_transition = dict(transition)
    new_transition[TransitionKey.OBSERVATION] = {**observation, OBS_VIDEO_EMBEDDING: embedding}
    return new_transition


def search_similarity(similarity: str) -> str:
    """The similarity of the library's own key search: "dvd" ranks with the discriminator and "none" does not
    search; both keep cosine keys (used by knn_smoothing and the medoid)."""
    return "cosine" if similarity in ("dvd", "none") else similarity


def _encode_prompt(encoder, video_path: str | Path):
    """f(x^h) of a prompt video, read as ``encoder`` samples it: (D,) float32."""
    c = encoder.config
    frames = read_prompt_clip(video_path, c.num_frames, c.image_size, c.min_frames)  # (T, H, W, 3) sampled
    return encoder.encode(frames, source=f"prompt video '{video_path}'")


def load_dvd(dvd_path: str | None):
    """(feature encoder, DVDSimilarity) of a train_encoder output folder (``dvd/`` and ``backbone_cosine/``)."""
    from lerobot_vip.encoders import load_video_encoder
    from lerobot_vip.similarity.dvd import DVDSimilarity

    if not dvd_path:
        raise ValueError("similarity='dvd' needs --policy.dvd_path=<train_encoder output folder>.")
    root = Path(dvd_path).expanduser()
    features_encoder = load_video_encoder(root / "backbone_cosine")
    return features_encoder, DVDSimilarity.from_pretrained(root / "dvd", features_encoder.embedding_dim)


def dvd_library_features(
    dataset_meta: Any, dvd_path: str, library: EmbeddingLibrary
) -> tuple[torch.Tensor, str]:
    """f^b(x^r_i) (N, R) of every library episode, in library row order, read from the dataset's first camera,
    and the fingerprint of the feature encoder that computed them."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_vip.episode_video import compute_episode_embeddings

    features_encoder, _ = load_dvd(dvd_path)
    dataset = LeRobotDataset(dataset_meta.repo_id, root=dataset_meta.root)
    camera_key = dataset.meta.camera_keys[0]
    episodes = [int(e) for e in library.episode_index.tolist()]
    features = compute_episode_embeddings(dataset, features_encoder, camera_key, episodes)
    return torch.from_numpy(features), features_encoder.fingerprint()


def _batch_size(observation: dict[str, Any]) -> int:
    for value in observation.values():
        if isinstance(value, torch.Tensor) and value.ndim >= 1:
            return int(value.shape[0])
    raise ValueError(f"Cannot infer the batch size from observation keys {sorted(observation)}.")


def build_library_from_dataset_meta(
    dataset_meta: Any,
    similarity: str = "cosine",
    value_points: int | None = None,
    value_key: str = OBS_STATE,
    index: str = "exact",
    knn_k: str = DEFAULT_KNN_K,
    value_representation: str = "trajectory",
    occupancy_grid: tuple[int, ...] = (),
) -> EmbeddingLibrary:
    """D^e from a LeRobotDatasetMetadata (its local root holds the data files); with ``value_points`` also the
    key/value design's standardised values v^r (``episode_values.py``), aligned row by row; searched through
    ``index`` (calibrated for ``knn_k``)."""
    if OBS_VIDEO_EMBEDDING not in dataset_meta.features:
        raise KeyError(
            f"The dataset '{dataset_meta.repo_id}' has no '{OBS_VIDEO_EMBEDDING}' feature. Embed its episodes first: "
            "python -m dataset_builders.embed_dataset --help."
        )
    library = EmbeddingLibrary.from_dataset_root(
        dataset_meta.root, OBS_VIDEO_EMBEDDING, similarity=similarity
    )
    standardised = None
    if value_points is not None:
        episodes, values = episode_values_from_dataset_root(
            dataset_meta.root, value_representation, value_points, value_key, tuple(occupancy_grid)
        )
        if not torch.equal(episodes, library.episode_index):
            raise ValueError(
                f"The dataset at '{dataset_meta.root}' has embeddings for episodes that differ from its state "
                "columns'; re-embed it (python -m dataset_builders.embed_dataset)."
            )
        standardised, value_mean, value_std = standardise(values)
    else:
        value_mean = value_std = None
    k = KnnK.parse(knn_k).resolve(len(library))
    return EmbeddingLibrary(
        library.embeddings,
        library.episode_index,
        similarity,
        standardised,
        index,
        k,
        value_mean=value_mean,
        value_std=value_std,
    )


def library_encoder_fingerprint(dataset_meta: Any, encoder_path: str | None) -> str | None:
    """The fingerprint of the encoder that embedded the dataset (its meta/vip_embedding.json; None for a dataset
    embedded elsewhere), after checking that ``encoder_path``, the prompt encoder, is that encoder."""
    record = read_embedding_record(getattr(dataset_meta, "root", None))
    if record is None:
        return None
    fingerprint = record["encoder"]["fingerprint"]
    if encoder_path:
        from lerobot_vip.encoders import load_video_encoder

        library = f"the dataset '{dataset_meta.root}' (embedded with '{record['encoder']['source']}')"
        check_encoder(fingerprint, load_video_encoder(encoder_path), str(encoder_path), library)
    return fingerprint


def make_vip_pre_post_processors(
    config: ViPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    dataset_meta: Any | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """ViP's pipelines. The library D^e comes from ``dataset_meta`` (or the metadata ``make_policy`` left on
    the config as ``_runtime_dataset_meta`` during ``lerobot-train``)."""
    dataset_meta = (
        dataset_meta if dataset_meta is not None else getattr(config, "_runtime_dataset_meta", None)
    )
    library, dvd_features, dvd_features_encoder, library_encoder = None, None, None, None
    scene_changes = None  # (N, E), training only, value_smoothing_space="scene_change"
    if dataset_meta is not None:
        value_points = config.value_points if config.design == "key_value" else None
        library = build_library_from_dataset_meta(
            dataset_meta,
            search_similarity(config.similarity),
            value_points,
            config.value_key,
            config.index,
            config.knn_k,
            config.value_representation,
            tuple(config.occupancy_grid),
        )
        logger.info("ViP: embedding library of %d episodes (D=%d)", len(library), library.dim)
        if config.dvd_path:
            dvd_features, dvd_features_encoder = dvd_library_features(dataset_meta, config.dvd_path, library)
        library_encoder = library_encoder_fingerprint(dataset_meta, config.encoder_path)
        if config.value_smoothing > 0 and config.value_smoothing_space == "scene_change":
            episodes, scene_changes = scene_changes_from_dataset_root(
                dataset_meta.root, tuple(config.scene_change_dims)
            )
            if not torch.equal(episodes, library.episode_index):
                raise ValueError(
                    f"The dataset at '{dataset_meta.root}' has object states for other episodes than its embeddings."
                )
    retrieval = ViPPromptRetrievalStep(
        embedding_dim=config.embedding_dim,
        knn_k=config.knn_k,
        similarity=config.similarity,
        dvd_path=config.dvd_path,
        index=config.index,
        encoder_path=config.encoder_path,
        prompt_video=config.prompt_video,
        prompt_set=config.prompt_set,
        prompt_index=config.prompt_index,
        design=config.design,
        value_aggregate=config.value_aggregate,
        value_guidance=config.value_guidance,
        value_median_dims=tuple(config.value_median_dims),
        value_frame_dim=config.value_frame_dim,
        value_runup=config.value_runup,
        value_runup_dims=tuple(config.value_runup_dims),
        value_runup_progress=config.value_runup_progress,
        knn_smoothing=config.knn_smoothing,
        value_smoothing=config.value_smoothing,
        value_smoothing_space=config.value_smoothing_space,
        scene_changes=scene_changes,
        library=library,
        dvd_features=dvd_features,
        dvd_features_encoder=dvd_features_encoder,
        library_encoder=library_encoder,
    )
    retrieval._policy_settings = {}  # built from `config` itself: no settings of a previously loaded checkpoint
    s = make_default_policy_processor_steps(config, dataset_stats)
    return make_policy_processor_pipelines(
        input_steps=[s.rename_observations, s.add_batch_dim, retrieval, s.to_device, s.normalize],
        output_steps=[s.unnormalize, s.to_cpu],
    )
