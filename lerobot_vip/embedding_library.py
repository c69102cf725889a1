"""The library of robot embeddings D^e and k-NN translation of a prompt embedding (paper III-C).

D^e = (e^r_i = f_theta(x^r_i))_i holds one embedding per robot training episode. A prompt embedding
e^h (from a human video) is translated to a robot embedding by nearest-neighbour regression:
d_i = d(e^h, e^r_i) for every i, then e^r = mean of the k entries with the highest similarity.

Search is exact by default, in torch, in chunks (no (N, D) temporary beyond one chunk): ~40 ms per query
at N = 10^6 on one core. Larger libraries use an approximate FAISS index (``index=``, see
``knn_index.py``); the k-NN mean is computed the same way from whichever top-k set the search returns.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from lerobot_vip.knn_index import FaissIndex, resolve_index_kind

SIMILARITIES = ("cosine", "dot")
# k of the k-NN translation: 3% of the library, not the paper's 1%. Averaging more retrieved episodes lifts ViP
# (Oracle, k) most (74-78% -> 90-92% at 3.3% of 3000 episodes, 55-59% -> 71-87% at 3.5% of 1000) and the
# prompted success with it; 3% is the largest share at which the rarest paper task (push_cup_forward, ~4% of
# random play) still has k positives in a 1000-episode library, so ViP (Oracle, k) stays defined
# (docs/policy_ceiling.md, "k on 3000 episodes").
DEFAULT_KNN_K = "3%"


@dataclass(frozen=True)
class KnnK:
    """k, as a fraction of the library size (paper: 1% TableTop, 0.5% Kitchen) or as a count."""

    value: float
    is_fraction: bool

    @classmethod
    def parse(cls, spec: str | int | float) -> KnnK:
        """``"1%"`` -> 1% of the library; ``"10"`` or ``10`` -> 10 entries; ``"0.01"`` -> 1%."""
        text = str(spec).strip()
        match = re.fullmatch(r"([0-9]*\.?[0-9]+)\s*%", text)
        try:
            if match:
                k = cls(float(match.group(1)) / 100.0, True)
            elif re.fullmatch(r"[0-9]+", text):
                k = cls(float(int(text)), False)
            else:
                value = float(text)
                k = cls(value, True) if 0 < value < 1 else cls(value, False)
                if not k.is_fraction and value != int(value):
                    raise ValueError
        except ValueError:
            raise ValueError(
                f"knn_k={spec!r} is not a valid k: use a percentage of the library ('1%'), a fraction in (0, 1) "
                "('0.01') or a positive integer count ('10')."
            ) from None
        if k.value <= 0 or (k.is_fraction and k.value > 1):
            raise ValueError(f"knn_k={spec!r} must be > 0 (and a fraction at most 100%); got {k.value}.")
        return k

    def resolve(self, library_size: int) -> int:
        """The number of neighbours for a library of ``library_size``: at least 1, at most the library."""
        k = math.ceil(self.value * library_size) if self.is_fraction else int(self.value)
        return max(1, min(k, library_size))


class EmbeddingLibrary:
    """D^e: N robot embeddings of dimension D, with exact top-k search.

    Args:
        embeddings: (N, D) float tensor, e^r_i in row i (the keys retrieval matches a prompt against).
        episode_index: (N,) int tensor, the dataset episode each row came from.
        similarity: "cosine" (default, the paper's d) or "dot".
        values: optional (N, V) standardised values v^r_i of the key/value design (``episode_values.py``);
            None for the paper's library, whose values are its keys.
        index: how top-k is searched: "exact" (default), "auto" (exact up to ``knn_index.AUTO_EXACT_MAX``
            entries, FAISS IVF above), "faiss_flat", "faiss_ivf", "faiss_ivf_sq8" (``knn_index.py``), or an
            already built :class:`FaissIndex` (a loaded checkpoint's; checked against these keys).
        index_k: the k an IVF index is calibrated for (default 1% of N).
        value_mean, value_std: optional (V,) the standardisation of ``values`` (raw = values * std + mean), which
            ``conditioning`` needs to reshape a plan in its own units (``value_runup``); a checkpoint saved before
            they were kept gets them from its dataset (``attach_value_statistics``).
    """

    def __init__(
        self,
        embeddings: torch.Tensor,
        episode_index: torch.Tensor | None = None,
        similarity: str = "cosine",
        values: torch.Tensor | None = None,
        index: str | FaissIndex = "exact",
        index_k: int | None = None,
        value_mean: torch.Tensor | None = None,
        value_std: torch.Tensor | None = None,
    ):
        if embeddings.ndim != 2 or embeddings.shape[0] == 0:
            raise ValueError(
                f"The embedding library must be a non-empty (N, D) matrix, got shape {tuple(embeddings.shape)}."
            )
        if similarity not in SIMILARITIES:
            raise ValueError(f"similarity={similarity!r} is not supported; choose one of {SIMILARITIES}.")
        self.embeddings = embeddings.float().contiguous()  # (N, D)
        self.episode_index = (
            torch.arange(len(embeddings)) if episode_index is None else episode_index.long().contiguous()
        )
        self.similarity = similarity
        if values is not None and (values.ndim != 2 or values.shape[0] != embeddings.shape[0]):
            raise ValueError(
                f"The library's values must be one row per embedding, (N={embeddings.shape[0]}, V); got shape "
                f"{tuple(values.shape)}."
            )
        self.values = None if values is None else values.float().contiguous()  # (N, V)
        self.value_mean: torch.Tensor | None = None  # (V,), see attach_value_statistics
        self.value_std: torch.Tensor | None = None
        if value_mean is not None or value_std is not None:
            self._set_value_statistics(value_mean, value_std)
        self._row_of_episode: dict[int, int] | None = None  # dataset episode -> row, for rows_of_episodes
        # Search keys: a unit-norm copy for cosine, computed once. A library with an index keeps no copy (the
        # index holds the keys; the rare exact fallback normalises chunk by chunk): 512 B less per entry at D = 128.
        self._keys: torch.Tensor | None = None
        self._index: FaissIndex | None = None
        if isinstance(index, FaissIndex):
            index.check_serves(self.dim, similarity, len(self))
            self._index, self.index_kind = index, index.spec.kind
        else:
            self.index_kind = resolve_index_kind(index, len(self))
            if self.index_kind != "exact":
                self._index = FaissIndex.build(
                    self.embeddings, self.index_kind, similarity, calibration_k=index_k
                )
        if self._index is None or similarity != "cosine":
            self._keys = F.normalize(self.embeddings, dim=-1) if similarity == "cosine" else self.embeddings

    def __len__(self) -> int:
        return self.embeddings.shape[0]

    @property
    def dim(self) -> int:
        return self.embeddings.shape[1]

    def scores(self, query: torch.Tensor) -> torch.Tensor:
        """d(e^h, e^r_i) for every entry: (Q, D) or (D,) -> (Q, N) or (N,)."""
        single = query.ndim == 1
        q = self._prepare(query)
        s = torch.cat([q @ self._search_keys(i, i + 262_144).T for i in range(0, len(self), 262_144)], dim=1)
        return s[0] if single else s

    def topk(
        self, query: torch.Tensor, k: int, chunk_size: int = 262_144
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Indices and scores of the k most similar entries, best first: (Q, k) each (or (k,) for a (D,) query).
        Through the library's index when it has one (approximate), else exact."""
        single = query.ndim == 1
        q = self._prepare(query)  # (Q, D)
        k = max(1, min(int(k), len(self)))
        if self._index is not None:
            best_idx, best_scores = self._indexed_topk(q, k)
            return (best_idx[0], best_scores[0]) if single else (best_idx, best_scores)
        best_idx, best_scores = self._exact_topk(q, k, chunk_size)
        if single:
            return best_idx[0], best_scores[0]
        return best_idx, best_scores

    def _exact_topk(
        self, q: torch.Tensor, k: int, chunk_size: int = 262_144
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Exact top-k of prepared queries (Q, D): indices and scores (Q, k), best first."""
        best_scores, best_idx = None, None
        for start in range(0, len(self), chunk_size):
            s = q @ self._search_keys(start, start + chunk_size).T  # (Q, chunk)
            kk = min(k, s.shape[1])
            cs, ci = torch.topk(s, kk, dim=1)
            ci = ci + start
            if best_scores is None:
                best_scores, best_idx = cs, ci
            else:
                merged_s = torch.cat([best_scores, cs], dim=1)
                merged_i = torch.cat([best_idx, ci], dim=1)
                best_scores, order = torch.topk(merged_s, k, dim=1)
                best_idx = torch.gather(merged_i, 1, order)
        return best_idx, best_scores

    def _indexed_topk(
        self, q: torch.Tensor, k: int, ordered: bool = True
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Top-k of prepared queries (Q, D) through the index (best first unless ``ordered=False``); a query
        whose scanned cells held fewer than k entries is searched exactly instead."""
        idx, scores = self._index.search(q, k, ordered)
        short = (idx < 0).any(dim=1)
        if short.any():
            idx[short], scores[short] = self._exact_topk(q[short], k)
        return idx, scores

    def _search_keys(self, start: int = 0, stop: int | None = None) -> torch.Tensor:
        """Rows ``start:stop`` of the search keys (unit rows for cosine), (M, D)."""
        if self._keys is not None:
            return self._keys[start:stop]
        return F.normalize(self.embeddings[start:stop], dim=-1)

    @property
    def index(self) -> FaissIndex | None:
        """The approximate index (None for exact search)."""
        return self._index

    def topk_set(self, query: torch.Tensor, k: int) -> torch.Tensor:
        """Indices of the k most similar entries in no particular order: (Q, k), or (k,) for a (D,) query.

        The same set as :meth:`topk` (up to ties) but faster for large k: a partial selection
        (``np.argpartition``, O(N)) instead of a sorted top-k; through the index when the library has one.
        """
        single = query.ndim == 1
        q = self._prepare(query)
        k = max(1, min(int(k), len(self)))
        if self._index is not None:
            idx = self._indexed_topk(q, k, ordered=False)[0]
            return idx[0] if single else idx
        scores = (q @ self._keys.T).numpy()  # (Q, N)
        if k < scores.shape[1]:
            idx = np.argpartition(-scores, k - 1, axis=1)[:, :k]
        else:
            idx = np.broadcast_to(np.arange(scores.shape[1]), scores.shape)
        idx = torch.from_numpy(np.ascontiguousarray(idx))
        return idx[0] if single else idx

    def translate(self, query: torch.Tensor, k: int | KnnK) -> torch.Tensor:
        """e^r = (1/k) sum of the top-k library embeddings for e^h: (D,) -> (D,), (Q, D) -> (Q, D)."""
        k_count = k.resolve(len(self)) if isinstance(k, KnnK) else int(k)
        if k_count <= 0:
            raise ValueError(f"k must be positive, got {k_count}.")
        idx = self.topk_set(query, k_count)  # (k,) or (Q, k)
        if idx.ndim == 1:
            return self.embeddings.index_select(0, idx).mean(dim=0)
        return torch.stack([self.embeddings.index_select(0, row).mean(dim=0) for row in idx])

    def neighbourhood_means(self, k: int, batch_size: int = 1024) -> torch.Tensor:
        """(N, D): row i = the mean of the k library entries most similar to entry i (itself included), i.e.
        what retrieval hands over for a prompt that matches episode i exactly. O(N^2 D) in batches."""
        return torch.cat(
            [self.translate(self.embeddings[i : i + batch_size], k) for i in range(0, len(self), batch_size)]
        )

    def value_neighbourhood_means(
        self, k: int, batch_size: int = 1024, space: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(N, V): row i = the mean of the values of the k entries whose values are nearest entry i's (Euclidean
        on the standardised values, itself included): a mean of k values of episodes that moved alike; with
        ``space`` (N, F) in row order the neighbours are the nearest in that space instead (e.g. what the episodes
        did to the scene). Distances in batches of rows, as ``neighbourhood_means`` (a (batch, N) block at a
        time, not N x N)."""
        if self.values is None:
            raise ValueError("value_neighbourhood_means needs a library with values (the key/value design).")
        values = self.values.float()
        points = values if space is None else space.float()
        if len(points) != len(values):
            raise ValueError(
                f"The neighbourhood space has {len(points)} rows for a library of {len(values)}."
            )
        means = []
        for i in range(0, len(values), batch_size):
            nearest = torch.cdist(points[i : i + batch_size], points).topk(k, dim=1, largest=False).indices
            means.append(values[nearest].mean(dim=1))  # (batch, V)
        return torch.cat(means).to(self.values.dtype)

    def with_similarity(self, similarity: str) -> EmbeddingLibrary:
        """The same entries searched with another similarity (an index of the same kind is rebuilt for it)."""
        return EmbeddingLibrary(
            self.embeddings,
            self.episode_index,
            similarity,
            self.values,
            self.index_kind,
            value_mean=self.value_mean,
            value_std=self.value_std,
        )

    def _set_value_statistics(self, mean: torch.Tensor | None, std: torch.Tensor | None) -> None:
        size = None if self.values is None else self.values.shape[1]
        if mean is None or std is None or size is None or mean.shape != (size,) or std.shape != (size,):
            raise ValueError(
                "The library's value statistics must be a mean and a std of one number per value dimension "
                f"({size}), for a library with values; got {None if mean is None else tuple(mean.shape)} and "
                f"{None if std is None else tuple(std.shape)}."
            )
        self.value_mean, self.value_std = mean.float().contiguous(), std.float().contiguous()

    def attach_value_statistics(self, raw_values: torch.Tensor, where: str = "the dataset") -> None:
        """Keep the standardisation of this library's values, recomputed from its raw values (N, V) in row order
        (``episode_values.episode_values_from_dataset_root`` on the training dataset): for a checkpoint saved
        before the statistics were kept. Refused if the raw values do not standardise to this library's values
        (another dataset, or another ``value_points`` / ``value_key``)."""
        from lerobot_vip.episode_values import standardise

        if self.values is None:
            raise ValueError("attach_value_statistics needs a library with values (the key/value design).")
        standardised, mean, std = standardise(raw_values.float())
        if standardised.shape != self.values.shape or not torch.allclose(
            standardised, self.values, atol=1e-4
        ):
            raise ValueError(
                f"The values read from {where} ({tuple(raw_values.shape)}) are not the ones this library holds "
                f"({tuple(self.values.shape)}): pass the checkpoint's own training dataset (and its value_points / "
                "value_key)."
            )
        self._set_value_statistics(mean, std)

    def rows_of_episodes(self, episodes: torch.Tensor) -> torch.Tensor:
        """Library rows of dataset episode indices: (B,) -> (B,); an episode not in the library is an error."""
        if (
            self._row_of_episode is None
        ):  # built once: this runs on every training batch of the key/value design
            self._row_of_episode = {int(e): i for i, e in enumerate(self.episode_index.tolist())}
        lookup = self._row_of_episode
        missing = sorted({int(e) for e in episodes.reshape(-1).tolist()} - set(lookup))
        if missing:
            raise KeyError(
                f"Episodes {missing[:5]} are not in the embedding library ({len(self)} episodes, "
                f"{int(self.episode_index.min())}..{int(self.episode_index.max())}): the library and the training "
                "dataset must be the same."
            )
        return torch.tensor([lookup[int(e)] for e in episodes.reshape(-1).tolist()], dtype=torch.long)

    def conditioning(
        self,
        rows: torch.Tensor,
        value_aggregate: str = "medoid",
        value_guidance: float = 1.0,
        median_dims: tuple[int, ...] | None = None,
        frame_dim: int = 0,
        value_runup: float = 0.0,
        runup_dims: tuple[int, ...] = (0, 1),
        runup_progress: str = "time",
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """What retrieval of ``rows`` (k,) hands the policy: the mean embedding (D,) (the paper's e^r) and, for a
        key/value library, the aggregated value (V,) (``episode_values.aggregate_values``, guided by
        ``value_guidance``; ``median_dims`` / ``frame_dim`` for "median"); else None. ``value_runup`` d > 0
        then moves the aggregated plan's start d back along its direction (``episode_values.run_up_plan`` on
        ``runup_dims`` with ``runup_progress``, in the value's own units: the plan is un-standardised, reshaped to
        (P, ``frame_dim``), moved and standardised again)."""
        rows = torch.as_tensor(rows, dtype=torch.long).reshape(-1)
        embedding = self.embeddings.index_select(0, rows).mean(0)
        if self.values is None:
            return embedding, None
        from lerobot_vip.episode_values import aggregate_values

        value = aggregate_values(
            self.values, self._search_keys(), rows, value_aggregate, value_guidance, median_dims, frame_dim
        )
        if value_runup:
            value = self._run_up(value, value_runup, runup_dims, frame_dim, runup_progress)
        return embedding, value

    def _run_up(
        self, value: torch.Tensor, distance: float, dims: tuple[int, ...], frame_dim: int, progress: str
    ) -> torch.Tensor:
        from lerobot_vip.episode_values import run_up_plan

        if self.value_mean is None:
            raise ValueError(
                "value_runup needs the library's value statistics, which this checkpoint's preprocessor does not "
                "hold (saved before they were kept): evaluate it with eval.policy_ceiling, which reads them from "
                "the training dataset (--dataset), or retrain it."
            )
        if frame_dim <= 0 or value.shape[-1] != self.value_mean.shape[0] or value.shape[-1] % frame_dim:
            raise ValueError(
                f"value_runup reshapes a trajectory value of points x {frame_dim} state numbers; this value has "
                f"{value.shape[-1]} numbers (value_aggregate='code_mean' and non-trajectory values have no plan)."
            )
        raw = (value * self.value_std + self.value_mean).reshape(-1, frame_dim)  # (P, S) in the state's units
        moved = run_up_plan(raw, distance, tuple(dims), progress).reshape(-1)
        return (moved - self.value_mean) / self.value_std

    def _prepare(self, query: torch.Tensor) -> torch.Tensor:
        q = torch.as_tensor(query, dtype=torch.float32)
        q = q[None] if q.ndim == 1 else q
        if q.shape[-1] != self.dim:
            raise ValueError(
                f"Prompt embedding has dimension {q.shape[-1]} but the library holds {self.dim}-dimensional robot "
                "embeddings; use the same encoder for the prompt as for the dataset."
            )
        return F.normalize(q, dim=-1) if self.similarity == "cosine" else q

    # --- building from a LeRobotDataset -----------------------------------------------------------------
    @classmethod
    def from_dataset_root(cls, root: str | Path, key: str, similarity: str = "cosine") -> EmbeddingLibrary:
        """Read one embedding per episode from a LeRobotDataset's data files (v3 layout: data/*/*.parquet).

        The embedding must be constant within each episode (it describes the whole trajectory x^r_i).
        """
        import pyarrow.parquet as pq

        files = sorted(Path(root).glob("data/*/*.parquet"))
        if not files:
            raise FileNotFoundError(f"No data parquet files under '{root}/data': not a LeRobotDataset root.")
        per_episode: dict[int, np.ndarray] = {}
        for file in files:
            schema_names = pq.read_schema(file).names
            if key not in schema_names:
                raise KeyError(
                    f"The dataset at '{root}' has no '{key}' column. Embed its episodes first: "
                    "python -m dataset_builders.embed_dataset --help."
                )
            table = pq.read_table(file, columns=["episode_index", key])
            episodes = table.column("episode_index").to_numpy()
            values = np.stack(table.column(key).to_numpy(zero_copy_only=False)).astype(np.float32)
            for ep in np.unique(episodes):
                rows = values[episodes == ep]
                if np.abs(rows - rows[0]).max() > 1e-5:
                    raise ValueError(
                        f"'{key}' varies within episode {ep} of '{root}'; it must be one embedding per episode "
                        "(the same value on every frame)."
                    )
                per_episode[int(ep)] = rows[0]
        order = sorted(per_episode)
        embeddings = torch.from_numpy(np.stack([per_episode[e] for e in order]))
        return cls(embeddings, torch.tensor(order), similarity=similarity)
