"""Values of the key/value library (issue 9): what the policy is conditioned on, apart from what retrieval matches.

The paper's library uses one vector per robot episode x^r for both jobs: the key that a human prompt is matched
against and the value the policy is conditioned on are both e^r = f_theta(x^r). The key/value design
(``--policy.design=key_value``) keeps f_theta(x^r) as the key and conditions the policy on a value
g_psi(v^r) instead, where

    v^r = the episode's own robot trajectory (``observation.state``: end-effector xyz and gripper in
          TableTop), resampled to ``points`` evenly spaced frames and flattened: (points * S,)
          (``--policy.value_key`` may name another per-frame feature; ``observation.environment_state``,
          the simulator's object poses, is privileged and serves only as an upper reference)

or, with ``--policy.value_representation=occupancy``, an order-free summary of the same trajectory (where the
hand went and which way it moved there, ``occupancy_flow``), whose mean over k episodes is again such a summary
instead of the blur of k paths taken at different times and places (``trajectory+occupancy``: both side by side);

and g_psi is a small network trained end to end with the policy (``modeling_vip.ViPValueEncoder``), as latent
plans are learned from play. Zero-shot still holds: v^r is read from the unlabelled play data, and g_psi never
sees a task label or a human video.

At inference the prompt retrieves the top-k episodes by key; the values of those k are combined by
``VALUE_AGGREGATES``:

    "medoid": the value of the retrieved episode whose key is nearest the mean of the k keys (one real
              episode, so always executable; the k neighbours still vote through the mean key);
    "mean":   the mean of the k values (the paper's aggregate applied to values).
    "mode":   the mean of the half of the k values nearest their value-space medoid: when the retrieved
              plans fall into two groups (say, the same push made in the second or the third play segment),
              the plan of the larger group instead of the blur between the two.
    "median": per number, the median of the k (for the state dimensions ``value_median_dims``, the mean for the
              rest): a few plans far from the rest cannot drag it, but the median of each point may come from a
              different plan, so the median path need not be one any plan resembles.
    "trimmed_mean": per number, the mean of the middle half of the k.
    "geometric_median": the point of value space with the least summed distance to the k values (Weiszfeld's
              iteration, over the numbers of ``value_median_dims``), written as a weighted mean of the k whole
              values, weights 1 / distance: robust to the far few like the median, and a weighted mean of whole
              plans, so a mean of straight pushes stays a straight push; the same weights average every number.
    "code_mean": the mean taken after g_psi instead of before, mean_i g_psi(v_i): the k values are handed over
              as they are, concatenated (k * V,), and the policy encodes each and averages the codes (one
              episode's code is what training conditions on; g_psi of a mean of k disagreeing trajectories is
              the code of a path no episode took).

``--policy.value_guidance=g`` (inference only) then moves the aggregate away from the library's mean value mu:
mu + g (aggregate - mu) (``guide_value``), as classifier-free guidance does in conditioning space.

``--policy.value_runup=d`` (inference only, a trajectory value in metres) finally moves the aggregated plan's
start d back along its own direction (``run_up_plan``): the k plans of a task start where the object was met (a
play segment that turned the faucet mostly began at the lever), so a policy that follows the aggregate ends its
reach on the object, not before it, and pushes it too little or from the wrong side; with the run-up the reach
ends short of it and the push passes through it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

OBS_EPISODE_VALUE = "observation.episode_value"
OBS_STATE = "observation.state"  # lerobot.utils.constants.OBS_STATE
VALUE_AGGREGATES = ("medoid", "mean", "mode", "median", "trimmed_mean", "geometric_median", "code_mean")
# the aggregates that read ViPConfig.value_median_dims (the state dimensions they are robust over)
BY_DIMS_AGGREGATES = ("median", "geometric_median")
DESIGNS = ("paper", "key_value")
VALUE_SMOOTHING_SPACES = ("value", "scene_change")
VALUE_REPRESENTATIONS = ("trajectory", "occupancy", "trajectory+occupancy")


def resample_trajectory(states: np.ndarray, points: int) -> np.ndarray:
    """(L, S) frames -> (points, S) at evenly spaced times from the first to the last frame (linear interp.)."""
    states = np.asarray(states, dtype=np.float32)
    if states.ndim != 2 or len(states) == 0:
        raise ValueError(f"An episode trajectory must be (frames, S) with frames >= 1, got {states.shape}.")
    if points < 2:
        raise ValueError(f"value_points must be >= 2 (start and end of the episode), got {points}.")
    src = np.arange(len(states), dtype=np.float64)
    dst = np.linspace(0.0, len(states) - 1, points)
    return np.stack([np.interp(dst, src, states[:, j]) for j in range(states.shape[1])], axis=1).astype(
        np.float32
    )


def episode_frames_from_dataset_root(
    root: str | Path, key: str = "observation.state"
) -> tuple[torch.Tensor, list[np.ndarray]]:
    """Every episode's frames of ``key`` in a LeRobotDataset (v3 layout): episode_index (N,) and N arrays (L_i, S).
    ``key`` may join several per-frame features with "+"; their frames are concatenated (S = the summed sizes)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted(Path(root).glob("data/*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"No data parquet files under '{root}/data': not a LeRobotDataset root.")
    keys = key.split("+")
    tables = []
    for file in files:
        missing = [k for k in keys if k not in pq.read_schema(file).names]
        if missing:
            raise KeyError(
                f"The dataset at '{root}' has no {missing} column, which the key/value design reads its values "
                "from; use --policy.design=paper for a dataset without robot states."
            )
        tables.append(pq.read_table(file, columns=["episode_index", "frame_index", *keys]))
    table = pa.concat_tables(tables)
    episodes = table.column("episode_index").to_numpy()
    frames = table.column("frame_index").to_numpy()
    states = np.concatenate(
        [np.stack(table.column(k).to_numpy(zero_copy_only=False)).astype(np.float32) for k in keys], axis=1
    )  # (frames, S): the features side by side
    order = np.lexsort((frames, episodes))
    episodes, states = episodes[order], states[order]
    ids, starts = np.unique(episodes, return_index=True)
    bounds = list(starts[1:]) + [len(episodes)]
    per_episode = [states[a:b] for a, b in zip(starts, bounds, strict=True)]
    return torch.from_numpy(ids.astype(np.int64)), per_episode


def episode_trajectories_from_dataset_root(
    root: str | Path, points: int, key: str = "observation.state"
) -> tuple[torch.Tensor, torch.Tensor]:
    """v^r for every episode of a LeRobotDataset (v3 layout): episode_index (N,) and raw values (N, points * S).
    ``key`` may join several per-frame features with "+"; their frames are concatenated (S = the summed sizes)."""
    ids, per_episode = episode_frames_from_dataset_root(root, key)
    return ids, trajectory_values(per_episode, points)


def trajectory_values(per_episode: list[np.ndarray], points: int) -> torch.Tensor:
    """N episodes' frames (L_i, S) -> (N, points * S): each resampled to ``points`` frames and flattened."""
    return torch.from_numpy(np.stack([resample_trajectory(f, points).reshape(-1) for f in per_episode]))


def occupancy_bounds(
    frames: list[np.ndarray], axes: int, quantile: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """The grid's extent per axis: the ``quantile`` and 1 - ``quantile`` of the first ``axes`` dimensions over every
    frame of the library, (axes,) each. Read from the dataset itself, so training and evaluation on the same
    library build the same grid without storing it."""
    positions = np.concatenate([f[:, :axes] for f in frames]).astype(np.float64)  # (sum L_i, axes)
    low, high = np.quantile(positions, quantile, axis=0), np.quantile(positions, 1.0 - quantile, axis=0)
    if np.any(high <= low):
        raise ValueError(
            f"The library's positions do not spread along every axis of the occupancy grid (low {low}, high {high}): "
            "use fewer axes in --policy.occupancy_grid."
        )
    return low, high


def occupancy_flow(
    frames: np.ndarray, grid: tuple[int, ...], low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """Where the hand went and which way it moved there, with the order of the visits forgotten.

    frames: (L, S), whose first A = len(grid) dimensions are a position p_t (TableTop: the end effector's xyz).
    Cells c on a grid of G_1 x ... x G_A centres spanning [low, high] per axis (cell width w_a); each frame is
    spread over the cells by a Gaussian kernel of one cell width, k_tc = softmax_c(-|(p_t - c) / w|^2 / 2). Then

        occupancy O_c = mean_t k_tc               (C,): the share of the episode spent near c (sums to 1)
        flow     F_ca = sum_t k_tc dp_ta / (L w_a) (C, A): the mean displacement per frame made near c, in cells

    with dp_t = p_{t+1} - p_t (0 at the last frame). Returns (C * (1 + A),): O, then F row by row. Both are linear
    in the frames' kernel weights, so the mean over k episodes is the occupancy and flow of their pooled frames:
    the same kind of object as one episode's, wherever and whenever in the episode each of them made its move."""
    axes = len(grid)
    positions = np.asarray(frames, dtype=np.float64)[:, :axes]  # (L, A)
    centres_per_axis = [
        np.linspace(low[a], high[a], grid[a]) if grid[a] > 1 else np.array([(low[a] + high[a]) / 2])
        for a in range(axes)
    ]
    width = np.array(
        [(high[a] - low[a]) / max(grid[a] - 1, 1) for a in range(axes)], dtype=np.float64
    )  # (A,)
    centres = np.stack(np.meshgrid(*centres_per_axis, indexing="ij"), -1).reshape(-1, axes)  # (C, A)
    logits = -0.5 * (((positions[:, None, :] - centres[None]) / width) ** 2).sum(-1)  # (L, C)
    kernel = np.exp(logits - logits.max(1, keepdims=True))
    kernel /= kernel.sum(1, keepdims=True)  # (L, C), each frame's weights sum to 1
    steps = np.diff(positions, axis=0, append=positions[-1:]) / width  # (L, A), in cells
    occupancy = kernel.mean(0)  # (C,)
    flow = kernel.T @ steps / len(positions)  # (C, A)
    return np.concatenate([occupancy, flow.reshape(-1)]).astype(np.float32)


def episode_occupancy_from_dataset_root(
    root: str | Path, grid: tuple[int, ...], key: str = "observation.state"
) -> tuple[torch.Tensor, torch.Tensor]:
    """``occupancy_flow`` of every episode of a LeRobotDataset, on one grid spanning the library's positions:
    episode_index (N,) and raw values (N, C * (1 + A))."""
    ids, per_episode = episode_frames_from_dataset_root(root, key)
    return ids, occupancy_values(per_episode, tuple(grid), key)


def occupancy_values(per_episode: list[np.ndarray], grid: tuple[int, ...], key: str) -> torch.Tensor:
    """N episodes' frames (L_i, S) -> (N, C * (1 + A)): ``occupancy_flow`` on one grid spanning all their
    positions (``key`` names the feature in errors)."""
    if len(grid) == 0 or min(grid) < 1 or len(grid) > per_episode[0].shape[1]:
        raise ValueError(
            f"occupancy_grid {list(grid)} must give >= 1 cells along each of 1..{per_episode[0].shape[1]} axes "
            f"(the first dimensions of '{key}')."
        )
    low, high = occupancy_bounds(per_episode, len(grid))
    return torch.from_numpy(np.stack([occupancy_flow(f, grid, low, high) for f in per_episode]))


def episode_values_from_dataset_root(
    root: str | Path,
    representation: str,
    points: int,
    key: str = "observation.state",
    grid: tuple[int, ...] = (),
) -> tuple[torch.Tensor, torch.Tensor]:
    """The raw values v^r of every episode in the chosen ``representation`` (``VALUE_REPRESENTATIONS``):
    "trajectory" (``points`` resampled frames), "occupancy" (``occupancy_flow`` on ``grid``) or both side by side,
    "trajectory+occupancy" ((N, points * S + C * (1 + A)): the plan in time and the map without it)."""
    if representation not in VALUE_REPRESENTATIONS:
        raise ValueError(
            f"value_representation={representation!r} is not supported; choose one of {VALUE_REPRESENTATIONS}."
        )
    ids, per_episode = episode_frames_from_dataset_root(root, key)  # read once for either part
    parts = []
    if "trajectory" in representation:
        parts.append(trajectory_values(per_episode, points))
    if "occupancy" in representation:
        parts.append(occupancy_values(per_episode, tuple(grid), key))
    return ids, torch.cat(parts, dim=1)


def scene_changes_from_dataset_root(
    root: str | Path, dims: tuple[int, ...] = (), key: str = "observation.environment_state"
) -> tuple[torch.Tensor, torch.Tensor]:
    """What each episode did to the scene, for value_smoothing_space="scene_change": episode_index (N,) and the
    change of the recorded object poses, last frame minus first, in their own units (m, rad), (N, E) or
    (N, len(dims)) for the chosen ``dims`` of ``key``."""
    episodes, ends = episode_trajectories_from_dataset_root(root, 2, key)  # (N, 2 * E): first and last frame
    first, last = ends.reshape(len(ends), 2, -1).unbind(1)
    changes = last - first
    if dims:
        if max(dims) >= changes.shape[1] or min(dims) < 0:
            raise ValueError(
                f"scene_change_dims {list(dims)} do not index the {changes.shape[1]} values of '{key}'."
            )
        changes = changes[:, list(dims)]
    return episodes, changes


def standardise(values: torch.Tensor, eps: float = 1e-6) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-dimension zero mean, unit std over the library: (N, V) -> standardised (N, V), mean (V,), std (V,).
    The retrieval step owns this normalisation (the values are no dataset feature LeRobot's normaliser knows)."""
    mean = values.mean(0)
    std = values.std(0).clamp(min=eps) if len(values) > 1 else torch.ones_like(mean)
    return (values - mean) / std, mean, std


def plan_statistics(dataset_meta, points: int, key: str = OBS_STATE) -> dict[str, torch.Tensor]:
    """What ``plan_lookahead`` needs to read a standardised value in the state's units, from the training dataset:
    the library's value mean and std (V,) (as ``standardise`` computes them for the library's ``key`` values) and
    the dataset's ``observation.state`` statistics mean and std (S,) (those LeRobot's normaliser applies to the
    state the plan is compared with; ``key`` must be in the state's units, e.g. a segment library's
    ``observation.segment_state``)."""
    _, values = episode_trajectories_from_dataset_root(dataset_meta.root, points, key)
    _, value_mean, value_std = standardise(values)
    stats = (dataset_meta.stats or {}).get(OBS_STATE)
    if stats is None or "mean" not in stats or "std" not in stats:
        raise KeyError(
            f"The dataset at '{dataset_meta.root}' has no mean/std statistics of '{OBS_STATE}' in meta/stats.json, "
            "which plan_lookahead needs; recompute its statistics (LeRobot's compute_stats)."
        )
    as_tensor = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32).reshape(-1)  # noqa: E731
    return {
        "value_mean": value_mean.float(),
        "value_std": value_std.float(),
        "state_mean": as_tensor(stats["mean"]),
        "state_std": as_tensor(stats["std"]),
    }


def medoid_row(keys: torch.Tensor, rows: torch.Tensor) -> int:
    """The row among ``rows`` whose key is most similar (dot product of the given, already normalised keys) to
    the mean of their keys. keys: (N, D); rows: (k,) -> one row index."""
    chosen = keys.index_select(0, rows)  # (k, D)
    return int(rows[int(torch.argmax(chosen @ chosen.mean(0)))])


def mode_rows(values: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """The ceil(k / 2) of ``rows`` whose values lie nearest (L2, in the library's standardised value space) the
    value-space medoid of the k (the one with the least summed distance to the others). values: (N, V);
    rows: (k,) -> (ceil(k / 2),) row indices, the medoid first."""
    chosen = values.index_select(0, rows).float()  # (k, V)
    distances = torch.cdist(chosen, chosen)  # (k, k)
    centre = int(torch.argmin(distances.sum(1)))
    keep = torch.argsort(distances[centre], stable=True)[: (len(rows) + 1) // 2]
    return rows[keep]


def aggregate_values(
    values: torch.Tensor,
    keys: torch.Tensor,
    rows: torch.Tensor,
    how: str,
    guidance: float = 1.0,
    median_dims: tuple[int, ...] | None = None,
    frame_dim: int = 0,
) -> torch.Tensor:
    """The value handed to the policy for the retrieved ``rows``: (N, V) values -> (V,), or (k * V,) for
    "code_mean" (the k values concatenated in row order, which the policy encodes and averages).

    "median" with ``median_dims`` and ``frame_dim`` S > 0 (a trajectory value, P points x S numbers, row-major):
    only the numbers of those state dimensions take the median, every other number the mean (TableTop: the
    median of the hand's x, y, z, the mean of the gripper, whose play values are bimodal, -1 or 1); without them,
    every number takes the median.

    ``guidance`` g != 1 pushes the aggregate away from the library's mean value mu (label-free):
    mu + g (aggregate - mu) (``guide_value``)."""
    if how == "medoid":
        value = values[medoid_row(keys, rows)].clone()
    elif how == "mean":
        value = values.index_select(0, rows).mean(0)
    elif how == "mode":
        value = values.index_select(0, mode_rows(values, rows)).mean(0)
    elif how == "median":
        # per number (each plan point's each coordinate), the median of the k: a few plans far from the rest
        # (a faucet turned from its other side) do not drag the plan off the object, as they drag the mean
        chosen = values.index_select(0, rows)  # (k, V)
        value = chosen.median(0).values
        if median_dims is not None and frame_dim > 0:
            by_mean = ~median_number_mask(values.shape[1], tuple(median_dims), frame_dim)
            value[by_mean] = chosen.mean(0)[by_mean]
    elif how == "trimmed_mean":
        value = trimmed_mean(values.index_select(0, rows))
    elif how == "geometric_median":
        chosen = values.index_select(0, rows).float()  # (k, V)
        over = slice(None)
        if median_dims is not None and frame_dim > 0:
            over = median_number_mask(values.shape[1], tuple(median_dims), frame_dim)
        value = geometric_median_weights(chosen[:, over]) @ chosen  # (k,) @ (k, V) -> (V,)
    elif how == "code_mean":
        if guidance != 1.0:
            raise ValueError(
                f"value_guidance={guidance} needs one aggregated value; value_aggregate='code_mean' hands the k values "
                "over separately: use value_guidance=1 with it, or another aggregate."
            )
        return values.index_select(0, rows).flatten()
    else:
        raise ValueError(f"value_aggregate={how!r} is not supported; choose one of {VALUE_AGGREGATES}.")
    return value if guidance == 1.0 else guide_value(value, values.mean(0), guidance)  # mu: (V,)


def median_number_mask(value_size: int, median_dims: tuple[int, ...], frame_dim: int) -> torch.Tensor:
    """(V,) bool: the numbers of a P x S row-major trajectory value that belong to the state dimensions
    ``median_dims`` (S = ``frame_dim``)."""
    if value_size % frame_dim:
        raise ValueError(f"A value of {value_size} numbers is not points x {frame_dim} state numbers.")
    if not all(0 <= d < frame_dim for d in median_dims):
        raise ValueError(
            f"value_median_dims={list(median_dims)} names dimensions outside the {frame_dim} numbers per plan point; "
            f"give indices in [0, {frame_dim})."
        )
    return torch.isin(torch.arange(value_size) % frame_dim, torch.tensor(median_dims, dtype=torch.long))


def geometric_median_weights(points: torch.Tensor, iterations: int = 100, tol: float = 1e-7) -> torch.Tensor:
    """Weiszfeld's iteration for the geometric median m of ``points`` (k, V): m <- sum_i w_i x_i with
    w_i proportional to 1 / |x_i - m|, from the mean. Returns the final weights (k,), summing to 1, so that
    weights @ points is m (and the same weights can average other numbers of the same k rows). A point that m
    reaches (distance < tol) is not divided by zero: its distance is floored at tol."""
    points = points.double()
    weights = torch.full((points.shape[0],), 1.0 / points.shape[0], dtype=points.dtype)
    centre = weights @ points
    for _ in range(iterations):
        inverse = 1.0 / torch.linalg.vector_norm(points - centre, dim=1).clamp_min(tol)  # (k,)
        weights = inverse / inverse.sum()
        moved = weights @ points
        if torch.linalg.vector_norm(moved - centre) < tol:
            break
        centre = moved
    return weights.float()


def trimmed_mean(chosen: torch.Tensor, cut: float = 0.25) -> torch.Tensor:
    """Per number, the mean of the k values left after dropping the lowest and highest ``cut`` of them (0.25: the
    interquartile mean, between the mean (cut 0) and the median (cut 0.5)). chosen: (k, V) -> (V,); k < 4 keeps all."""
    k = chosen.shape[0]
    drop = int(k * cut)
    ordered = chosen.sort(dim=0).values  # (k, V), each number sorted on its own
    return ordered[drop : k - drop].mean(0)


RUN_UP_MIN_LENGTH = 0.01  # metres: a plan that moves less has no direction to run up along; left as it is
# how far along the plan each point is, phi_j, which sets how far it moves back: "time" (its place in time after the
# held start; the rule the distance was chosen with, docs/policy_ceiling.md "The run-up's two rules") or
# "projection" (its projection on the plan's direction; session 46's goal measurement)
RUN_UP_PROGRESS = ("time", "projection")
HELD_TOLERANCE = 1e-5  # metres: points this close to the first are the held start (a segment window's reach)


def check_runup_progress(progress: str, setting: str) -> None:
    """Refuse a run-up progress rule not in ``RUN_UP_PROGRESS`` (``setting`` names it in the message)."""
    if progress not in RUN_UP_PROGRESS:
        raise ValueError(f"{setting}={progress!r}: choose one of {RUN_UP_PROGRESS}.")


def run_up_plan(
    plan: torch.Tensor, distance: float, dims: tuple[int, ...] = (0, 1), progress: str = "time"
) -> torch.Tensor:
    """The plan with its start moved ``distance`` back along its own direction, its end kept: (P, S) -> (P, S).

    On the dimensions ``dims`` (TableTop: the hand's x, y, in metres) with p_0 the plan's first point, p_{P-1} its
    last, L = |p_{P-1} - p_0| and u = (p_{P-1} - p_0) / L the unit direction, every point moves by
    -distance * u * (1 - phi_j), where phi_j is the point's progress along the plan:

    - ``progress="time"``: phi_j = (j - h) / (P - 1 - h), clipped to [0, 1], with h the last point of the held
      start (the points within ``HELD_TOLERANCE`` of p_0: a segment window's reach; h = 0 for a plan that moves
      at once), so the motion after the hold is stretched backwards evenly in time;
    - ``progress="projection"``: phi_j = clip(<p_j - p_0, u> / L, 0, 1), the point's projection on u. Equal to
      "time" for a straight plan at constant speed; an aggregate that doubles back (the median of k plans often
      does) gets its early points moved by the whole distance, a jump the policy must make at once.

    The start (and a window's reach, which holds it) moves by the whole distance, the end not at all. A plan
    shorter than ``RUN_UP_MIN_LENGTH`` is returned unchanged (a copy). Other dimensions (z, the gripper) are
    untouched."""
    if plan.ndim != 2 or not all(0 <= d < plan.shape[1] for d in dims):
        raise ValueError(
            f"run_up_plan needs a (points, state) plan and dims inside its {plan.shape[-1]} state numbers; got shape "
            f"{tuple(plan.shape)} and dims {list(dims)}."
        )
    check_runup_progress(progress, "run_up_plan progress")
    out = plan.clone()
    index = torch.as_tensor(list(dims), dtype=torch.long)
    position = plan[:, index].double()  # (P, d)
    travel = position[-1] - position[0]
    length = float(torch.linalg.vector_norm(travel))
    if length < RUN_UP_MIN_LENGTH:
        return out
    direction = travel / length  # (d,)
    if progress == "projection":
        phi = (((position - position[0]) @ direction) / length).clamp(0.0, 1.0)  # (P,)
    else:
        away = torch.linalg.vector_norm(position - position[0], dim=1) > HELD_TOLERANCE  # (P,)
        # h, the last point of the held start (the plan moves, so some point is away)
        held = int(torch.nonzero(away)[0]) - 1
        steps = torch.arange(len(position), dtype=torch.float64)
        phi = ((steps - held) / (len(position) - 1 - held)).clamp(0.0, 1.0)  # (P,)
    moved = position - distance * direction[None] * (1.0 - phi)[:, None]
    out[:, index] = moved.to(plan.dtype)
    return out


def guide_value(value: torch.Tensor, library_mean: torch.Tensor, guidance: float) -> torch.Tensor:
    """mu + g (value - mu): the aggregated value moved away from the library's mean value mu by the factor g.

    Why: at translation precision p the mean of k retrieved values is about p * (the positives' mean) +
    (1 - p) * (the negatives' mean); where the negatives look like the library at large (mu), g = 1 / p gives
    back the positives' mean, so g > 1 shifts success(p) towards lower precision, at the cost of amplifying the
    noise of the k values (docs/policy_ceiling.md, "Value guidance against partial precision"). g = 1: the
    aggregate itself. value, library_mean: (V,)."""
    return library_mean + guidance * (value - library_mean)


def check_value_guidance(guidance: float, owner: str) -> None:
    """Refuse a guidance factor that is not positive (``owner`` names the setting in the message)."""
    if not guidance > 0:
        raise ValueError(
            f"{owner}.value_guidance must be > 0 (1 = the aggregate itself, > 1 pushes it away from the library's "
            f"mean value), got {guidance}."
        )
