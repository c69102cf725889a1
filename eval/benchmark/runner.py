"""The benchmark's rows, measured cell by cell (issue 11; the paper's Table II, Fig. 4 and Kitchen controls).

Rows (a row is a method; every row of a variant and task runs on the same evaluation seeds):

| row                  | what the policy is handed / what it is                                             |
|----------------------|-------------------------------------------------------------------------------------|
| random_play          | no policy: DVD-style random keypoint play on the evaluation seeds (the base rate)  |
| vip_random           | ViP (Random): the mean of k random library embeddings                              |
| vip_oracle           | ViP (Oracle, k): the mean of k library episodes that do the task (evaluation-only  |
|                      | labels); what retrieval hands over at translation precision 1                      |
| human_video_as_input | the prompt's own embedding e^h, no translation (``--policy.similarity=none``)      |
| vip_cosine           | ViP (cosine in representation space): retrieval on the human action classifier's   |
|                      | backbone features (``backbone_cosine``), no SupCon; with the key/value design the   |
|                      | vip checkpoint re-keyed by those features (the policy is the same), else its own    |
|                      | training                                                                            |
| vip_dvd              | ViP (DVD similarity): the DVD-style pair discriminator ranks the library           |
| vip                  | ViP (ours): SupCon f_theta, cosine k-NN over the library, the policy of the default  |
|                      | design (key/value: conditioned on the retrieved episodes' own robot trajectories)   |
| vip_paper_design     | the same with the paper's design (the policy conditioned on e^r itself): its own     |
|                      | training, with its own ViP (Oracle) and ViP (Random) controls (cells                |
|                      | vip_paper_design_oracle / _random); human_video_as_input runs on it                 |
| vip_agent_agnostic   | a named variant (not the paper's setting): ViP (ours) with video that leaves the     |
|                      | manipulator out in both domains (lerobot_vip/agent_agnostic.py): f_theta trained on   |
|                      | the human clips without the hand, prompts without the hand, library keys from the     |
|                      | same play episodes rendered without the robot; the vip checkpoint itself, re-keyed    |
|                      | (lerobot_vip.rekey_library: the key/value policy never reads its keys)                |
| vip_workspace_clips  | a named variant (not the paper's setting): f_theta also trained on human clips filmed |
|                      | in the robot's workspace (train_workspace, the training hands; the prompts stay       |
|                      | held out), the same play episodes re-embedded by it as the vip checkpoint's keys      |
| vip_agent_agnostic_workspace_clips | both named variants together: the workspace clips and the     |
|                      | agent-agnostic frames (hand-free clips, prompts and robot-free library)                |
| k_ablation           | ViP (ours) with knn_k = k for each k of the size, wild prompts, the paper's tasks   |
|                      | (cells vip_k<k>)                                                                    |
| k_ablation_controls  | ViP (Random) and ViP (Oracle, k) at each k of the k ablation (cells vip_random_k<k>, |
|                      | vip_oracle_k<k>), measured where it is: a larger k changes what even a perfect or a  |
|                      | random retrieval hands the policy                                                   |
| act_play / diffusion_play | LeRobot ACT / Diffusion on the same unlabelled play data: they cannot know   |
|                      | the task (the lower reference)                                                     |
| vip_dvd_seen_demos / vip_dvd_unseen_demos | the paper's Table I (NOT zero-shot): ViP ranked by a DVD
|                      | similarity trained on human videos + labelled robot demos of the target tasks (seen) |
|                      | or of the three other tasks only (unseen), collected in env 1 and env 4; wild prompts |
| act_expert / diffusion_expert | the same trained per task on labelled scripted-expert demos: the         |
|                      | single-task upper reference (R3M's place in the paper's Kitchen table)             |
| object_play          | a named play variant (not the paper's play): object-centric play (keypoints drawn  |
|                      | near the objects, no task) on the evaluation seeds, the paper's tasks: its base rate |
| vip_object_play      | ViP (ours) trained and retrieving on a library of that play (the same play seeds,  |
|                      | encoder and recipe as vip), at each k of OBJECT_PLAY_K (cells vip_object_play_k<k>) |
|                      | with its controls at that k (vip_object_play_random_k<k>, _oracle_k<k>); the paper's |
|                      | tasks                                                                               |
| vip_segment_windows  | ViP (ours) on the same play cut into segment windows (each segment s >= 1 with its  |
|                      | reach as an episode, keyed on the segment alone, the segment's own plan as value;   |
|                      | dataset_builders/build_segment_windows.py), the vip row's recipe, with its controls |
|                      | (vip_segment_windows_random, _oracle: windows whose segment did the task); the      |
|                      | paper's tasks                                                                       |
| vip_segment_windows_median | the same checkpoint with --policy.value_aggregate=median (per number, the     |
|                      | median of the k retrieved plans' hand x, y, z; inference only), with its controls    |
|                      | (vip_segment_windows_median_random, _oracle)                                        |

Zero-shot integrity: the encoders see human videos only, ViP and the *_play baselines never see a task
label; the outcome labels of play episodes are read here for the oracle and random controls and for
translation precision only; the *_expert rows and the Table I rows use labelled robot demos and are marked
as such (the Table I rows in their own table of the report, never in the zero-shot one).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from eval.benchmark import stages
from eval.benchmark.cells import CellStore, cell_id
from eval.benchmark.sizes import (
    HELD_OUT_TASKS,
    OBJECT_PLAY_K,
    SEGMENT_WINDOW_AGGREGATES,
    SEGMENT_WINDOW_ROWS,
    TABLE_I_DEMO_VARIANTS,
    TABLE_I_ROWS,
    WORKSPACE_CLIPS_ROWS,
    BenchmarkSize,
)
from eval.policy_ceiling import condition_rows, library_outcomes
from eval.rollouts import SavedPolicy

EVAL_SEED = 1_000_000
# rows measured on the ViP checkpoint trained on the play data (vip_cosine and vip_agent_agnostic on it with
# other retrieval keys when it is key/value), and every row that needs that play data
ON_VIP_CHECKPOINT = (
    "vip", "vip_dvd", "vip_random", "vip_oracle", "k_ablation", "k_ablation_controls", "vip_agent_agnostic",
    "vip_cosine",
    "vip_workspace_clips", "vip_agent_agnostic_workspace_clips", *TABLE_I_ROWS,
)  # fmt: skip
CONTROLS = (("vip_random", "random"), ("vip_oracle", "oracle_k"))  # (row, eval.policy_ceiling condition)
NEEDS_DVD_FEATURES = ("vip_dvd", *TABLE_I_ROWS)  # rows that rank the library with a DVD discriminator
# rows measured on a paper-design checkpoint (the prompt's own e^h can only condition a policy trained on e^r)
ON_PAPER_DESIGN_CHECKPOINT = ("vip_paper_design", "human_video_as_input")
ON_PLAY_DATA = (
    *ON_VIP_CHECKPOINT, *ON_PAPER_DESIGN_CHECKPOINT, "act_play", "diffusion_play", *SEGMENT_WINDOW_ROWS,
)  # fmt: skip
ROW_SETTINGS = {  # retrieval settings each prompted row overrides on its checkpoint's preprocessor
    "vip": {},
    "vip_cosine": {},
    "vip_dvd": {"similarity": "dvd"},
    "human_video_as_input": {"similarity": "none"},
    "vip_agent_agnostic": {},
}
AGENT_AGNOSTIC = "agent_agnostic"  # the named variant's artifacts carry this suffix
# rows that need the hand-free human clips, prompts and robot-free play library
AGENT_AGNOSTIC_ROWS = ("vip_agent_agnostic", "vip_agent_agnostic_workspace_clips")


def recipe_design(vip_args: tuple[str, ...]) -> str:
    """The ViP design a training with ``vip_args`` gets: the last ``--policy.design=`` there, else ViPConfig's
    default."""
    from lerobot_vip.configuration_vip import ViPConfig

    designs = [a.split("=", 1)[1] for a in vip_args if a.startswith("--policy.design=")]
    return designs[-1] if designs else ViPConfig.design


def unit_name(seed: int, variant: int) -> str:
    """A (training seed, variant) unit of the run: ``s0_v1``."""
    return f"s{seed}_v{variant}"


def eval_seed(variant: int, task_index: int) -> int:
    """First evaluation seed of a (variant, task): every row of that pair runs on the same episodes."""
    return EVAL_SEED + 100_000 * (variant - 1) + 1000 * task_index


def control_success(
    policy: SavedPolicy, condition: str, task: str, positives: np.ndarray, k: int, episodes: int, variant: int,
    first_seed: int, draw_seed: int, settings: dict | None = None,
) -> float:  # fmt: skip
    """Success of a control ("random" / "oracle_k": k library rows drawn without retrieval), one conditioning
    draw per episode (success varies a lot between draws), episode i on seed ``first_seed + i``; the draws come
    from ``np.random.default_rng(draw_seed)`` (the benchmark: the training seed). Raises ConditionError when
    the library cannot supply the draw."""
    draws = condition_rows(condition, task, positives, k, episodes, np.random.default_rng(draw_seed), "play")
    wins = []
    for i, rows in enumerate(draws):
        conditioning = policy.retrieval.conditioning_for_rows(torch.as_tensor(rows), settings)
        wins += policy.rollout(task, variant, 1, first_seed + i, conditioning)["successes"]
    return float(np.mean(wins))


class Benchmark:
    """Builds what the rows need under ``out`` and measures every cell of ``size`` not yet stored in
    ``record`` (default ``out``): the cells, the finished units and the media, small enough to commit, so a run
    goes on from a record on a machine that has none of its artifacts."""

    def __init__(
        self, size: BenchmarkSize, out: Path, rows: tuple[str, ...] | None = None, record: Path | None = None
    ):
        self.size = size
        self.out = Path(out)
        self.record = Path(record) if record else self.out
        self.rows = tuple(rows) if rows else size.rows
        self.store = CellStore(self.record, size.name, size.as_dict())
        self.all_tasks = size.tasks + size.held_out_tasks

    def wants(self, row: str) -> bool:
        return row in self.rows

    def wants_at(self, row: str, seed: int) -> bool:
        """``row`` is wanted and measured at training seed ``seed`` (the size's single-seed rows at its first)."""
        return self.wants(row) and self.size.runs_at(row, seed)

    def unit_rows(self, seed: int) -> list[str]:
        """The rows a (seed, variant) unit measures; ``vip_object_play`` names its k values
        (``vip_object_play@3%+5%+10%``), so a unit run with other OBJECT_PLAY_K is not taken as complete."""
        rows = [r for r in self.rows if self.size.runs_at(r, seed)]
        return [f"{r}@{'+'.join(OBJECT_PLAY_K)}" if r == "vip_object_play" else r for r in rows]

    def pending_variants(self, seed: int) -> list[int]:
        """The variants of ``seed`` whose unit has not run to its end with the rows wanted now."""
        rows = self.unit_rows(seed)
        return [v for v in self.size.variants if not self.store.unit_complete(unit_name(seed, v), rows)]

    # --- the whole run ----------------------------------------------------------------------------
    def run(self) -> list[dict]:
        size = self.size
        for variant in size.variants:
            if self.wants("random_play"):
                self.random_play(variant)
            if self.wants("object_play"):
                self.random_play(variant, row="object_play")
        pending = {seed: self.pending_variants(seed) for seed in size.seeds}
        done = [unit_name(s, v) for s in size.seeds for v in size.variants if v not in pending[s]]
        if done:
            print(f"units already run to their end (in '{self.record}'), skipped: {', '.join(done)}")
        if not any(pending.values()):
            return self.store.all_cells()
        human = stages.human_videos(
            self.out, size.human_clips_per_class, size.prompts_per_task, size.variants
        )
        human_aa = None
        if any(map(self.wants, AGENT_AGNOSTIC_ROWS)):
            human_aa = stages.human_videos(
                self.out,
                size.human_clips_per_class,
                size.prompts_per_task,
                size.variants,
                agent_agnostic=True,
            )
        # the workspace-clips variants' encoder data: {row: human dataset with a train_workspace split}
        human_wc = {
            row: stages.human_videos(self.out, size.human_clips_per_class, size.prompts_per_task, size.variants,
                                     agent_agnostic=row in AGENT_AGNOSTIC_ROWS, workspace_clips=True)
            for row in WORKSPACE_CLIPS_ROWS if self.wants(row)
        }  # fmt: skip
        for data in (human, human_aa, *human_wc.values()):
            if data:
                self.store.note_data(data.name, data)
        for seed in (s for s in size.seeds if pending[s]):
            encoders = stages.encoders(self.out, human, seed, size.encoder_epochs, size.encoder_args)
            self.store.note_weights(f"s{seed}/{encoders.name}", encoders)
            encoders_aa = human_aa and stages.encoders(
                self.out,
                human_aa,
                seed,
                size.encoder_epochs,
                size.encoder_args,
                name=f"encoders_{AGENT_AGNOSTIC}",
            )
            encoders_wc = {
                row: stages.encoders(self.out, data, seed, size.encoder_epochs,
                                     (*size.encoder_args, "--include-workspace-train"),
                                     name="encoders_" + row.removeprefix("vip_"))
                for row, data in human_wc.items()
            }  # fmt: skip
            for trained in (encoders_aa, *encoders_wc.values()):
                if trained:
                    self.store.note_weights(f"s{seed}/{trained.name}", trained)
            for variant in pending[seed]:
                first = len(self.store.seen)
                prompts = self.prompt_sets(human, variant)
                agent_agnostic = human_aa and (
                    encoders_aa,
                    self.prompt_sets(human_aa, variant, AGENT_AGNOSTIC),
                )
                self.variant_seed(variant, seed, encoders, prompts, human, agent_agnostic, encoders_wc)
                self.store.complete_unit(
                    unit_name(seed, variant), self.unit_rows(seed), self.store.seen[first:]
                )
        return self.store.all_cells()

    def vip_checkpoint_measured(
        self, variant: int, seed: int, prompts: dict[str, Path], agent_agnostic: tuple[Path, dict] | None,
        encoders_wc: dict[str, Path] | None, design: str,
    ) -> bool:  # fmt: skip
        """Whether every cell and GIF that ``variant_seed`` measures on the vip checkpoint (and on its re-keyed
        copies) is stored, so a unit resumed on a machine without its artifacts need not train it again. The
        same rows, tiers and tasks as the measuring code below; the cells count as seen for the unit."""
        size, cells = self.size, [cell_id("separability_vip", variant, "all", seed)]
        for row in ("vip", "vip_dvd"):
            if self.wants(row):
                cells += self.prompted_cell_ids(row, variant, seed, tuple(prompts))
        for row in TABLE_I_ROWS:
            if self.wants(row):
                cells += self.prompted_cell_ids(row, variant, seed, ("wild",))
        for k in size.k_ablation if size.runs_at("k_ablation", seed) else ():
            if self.wants("k_ablation"):
                cells += self.prompted_cell_ids(f"vip_k{k}", variant, seed, ("wild",), size.tasks)
            for row, _ in CONTROLS if self.wants("k_ablation_controls") else ():
                cells += [cell_id(f"{row}_k{k}", variant, t, seed) for t in size.tasks]
        for row, _ in CONTROLS:
            if self.wants(row):
                cells += [cell_id(row, variant, t, seed) for t in self.all_tasks]
        rekeyed = {}  # {re-keyed row: its prompt sets}; the paper's design re-keys nothing (rekeyed_cells)
        if design == "key_value":
            if agent_agnostic is not None and self.wants("vip_agent_agnostic"):
                rekeyed["vip_agent_agnostic"] = agent_agnostic[1]
            for row in encoders_wc or {}:
                rekeyed[row] = agent_agnostic[1] if row in AGENT_AGNOSTIC_ROWS else prompts
            if self.wants("vip_cosine"):
                rekeyed["vip_cosine"] = prompts
        for row, row_prompts in rekeyed.items():
            cells += self.prompted_cell_ids(row, variant, seed, tuple(row_prompts))
            cells.append(cell_id(f"separability_{row}", variant, "all", seed))
        gifs = (
            [self.record / "media" / f"v{variant}_s{seed}_{t}.gif" for t in size.tasks]
            if self.wants("vip")
            else []
        )
        return all(g.exists() for g in gifs) and self.store.stored(cells)

    def prompt_sets(self, human: Path, variant: int, suffix: str | None = None) -> dict[str, Path]:
        """{tier: prompt set} of ``human``'s held-out clips for ``variant``."""
        folder = "prompts" + (f"_{suffix}" if suffix else "")
        return {
            tier: stages.prompt_set(
                self.out, human, tier, variant, self.all_tasks, self.size.prompts_per_task, folder
            )
            for tier in self.size.tiers
        }

    def variant_seed(
        self, variant: int, seed: int, encoders: Path, prompts: dict[str, Path], human: Path,
        agent_agnostic: tuple[Path, dict[str, Path]] | None = None, encoders_wc: dict[str, Path] | None = None,
    ) -> None:  # fmt: skip
        """Every cell of one (variant, seed). ``agent_agnostic``: the hand-free encoders and prompt sets;
        ``encoders_wc``: {workspace-clips row: its encoders}."""
        size, folder = self.size, self.out / f"s{seed}" / f"v{variant}"
        logs = self.out / "logs" / f"s{seed}_v{variant}"
        if any(self.wants(r) for r in ON_PLAY_DATA):
            play = stages.lerobot_dataset(
                folder / "play", logs / "play.log", variant, size.play_episodes, size.image_size,
                encoder=encoders / "vip",
            )  # fmt: skip
            self.store.note_data(f"{logs.name}/play", play)
        design = recipe_design(size.vip_args)  # the vip checkpoint's, read from it once it is loaded
        vip_measured = self.vip_checkpoint_measured(
            variant, seed, prompts, agent_agnostic, encoders_wc, design
        )
        if any(self.wants(r) for r in ON_VIP_CHECKPOINT) and not vip_measured:
            dvd = ["--policy.dvd_path=" + str(encoders)] if any(map(self.wants, NEEDS_DVD_FEATURES)) else []
            checkpoint = self.train(folder, logs, "vip", play, seed, ["--policy.type=vip",
                                    f"--policy.encoder_path={encoders / 'vip'}", *dvd, *size.vip_args])  # fmt: skip
            policy = SavedPolicy(checkpoint)
            outcomes = library_outcomes(play, policy.retrieval.library.episode_index)
            self.separability_cell("vip", policy, outcomes, variant, seed)
            for row in ("vip", "vip_dvd"):
                if self.wants(row):
                    self.prompted_cells(row, policy, outcomes, variant, seed, prompts, ROW_SETTINGS[row])
            for row, setting in TABLE_I_ROWS.items():  # the paper's Table I: not zero-shot, its own table
                if self.wants(row) and not self.store.stored(
                    self.prompted_cell_ids(row, variant, seed, ("wild",))
                ):
                    dvd_path = self.table_i_similarity(seed, encoders, human, setting)
                    self.prompted_cells(row, policy, outcomes, variant, seed, prompts,
                                        {"similarity": "dvd", "dvd_path": str(dvd_path)}, tiers=("wild",))  # fmt: skip
            if self.wants("vip"):
                self.media(policy, variant, seed, prompts)
            # the paper's Fig. 4: its tasks, wild prompts; its controls at the same k, where it is measured
            for k in size.k_ablation if size.runs_at("k_ablation", seed) else ():
                if self.wants("k_ablation"):
                    self.prompted_cells(f"vip_k{k}", policy, outcomes, variant, seed, prompts, {"knn_k": k},
                                        tiers=("wild",), tasks=size.tasks)  # fmt: skip
                for row, condition in CONTROLS if self.wants("k_ablation_controls") else ():
                    self.control_cells(f"{row}_k{k}", condition, policy, outcomes, variant, seed,
                                       knn_k=k, tasks=size.tasks)  # fmt: skip
            for row, condition in CONTROLS:
                if self.wants(row):
                    self.control_cells(row, condition, policy, outcomes, variant, seed)
            design = policy.retrieval.design
            policy.close()
            if agent_agnostic is not None and self.wants("vip_agent_agnostic"):
                self.rekeyed_cells("vip_agent_agnostic", folder, logs, checkpoint, design, variant, seed,
                                   agent_agnostic[0] / "vip", agent_agnostic[1], agent_agnostic=True)  # fmt: skip
            for row, encoders_row in (encoders_wc or {}).items():
                # the same episodes' keys re-embedded by the workspace-clips encoder, not rendered again
                hand_free = row in AGENT_AGNOSTIC_ROWS
                if self.rekeyed_stored(row, variant, seed, agent_agnostic[1] if hand_free else prompts):
                    continue  # measured: neither its keys nor its checkpoint are needed
                source = play
                if hand_free and design == "key_value":  # (rekeyed_cells skips the paper's design)
                    source = self.play_agent_agnostic(folder, logs, variant, agent_agnostic[0])
                self.rekeyed_cells(row, folder, logs, checkpoint, design, variant, seed, encoders_row / "vip",
                                   agent_agnostic[1] if hand_free else prompts, keys_from=source)  # fmt: skip
            if self.wants("vip_cosine") and design == "key_value":
                self.rekeyed_cells("vip_cosine", folder, logs, checkpoint, design, variant, seed,
                                   encoders / "backbone_cosine", prompts)  # fmt: skip
        if any(self.wants(r) for r in ON_PAPER_DESIGN_CHECKPOINT):
            self.paper_design_cells(folder, logs, play, variant, seed, encoders, prompts)
        if self.wants("vip_object_play"):
            self.object_play_cells(folder, logs, variant, seed, encoders, prompts)
        if any(self.wants(r) for r in SEGMENT_WINDOW_ROWS):
            self.segment_window_cells(folder, logs, play, variant, seed, encoders, prompts)
        if self.wants("vip_cosine") and design != "key_value":
            # the paper's design reads its keys: the cosine row needs its own training
            play_cosine = stages.lerobot_dataset(
                folder / "play_cosine", logs / "play_cosine.log", variant, size.play_episodes, size.image_size,
                encoder=encoders / "backbone_cosine",
            )  # fmt: skip
            checkpoint = self.train(folder, logs, "vip_cosine", play_cosine, seed, ["--policy.type=vip",
                                    f"--policy.encoder_path={encoders / 'backbone_cosine'}", *size.vip_args])  # fmt: skip
            policy = SavedPolicy(checkpoint)
            outcomes = library_outcomes(play_cosine, policy.retrieval.library.episode_index)
            self.separability_cell("vip_cosine", policy, outcomes, variant, seed)
            self.prompted_cells("vip_cosine", policy, outcomes, variant, seed, prompts, {})
            policy.close()
        for baseline in (size.act, size.diffusion):
            name = baseline.policy_type
            play_cells = [cell_id(f"{name}_play", variant, t, seed) for t in self.all_tasks]
            if self.wants_at(f"{name}_play", seed) and not self.store.stored(play_cells):
                checkpoint = self.train_baseline(folder, logs, f"{name}_play", play, seed, baseline)
                self.unprompted_cells(f"{name}_play", SavedPolicy(checkpoint), variant, seed, self.all_tasks)
            experts_here = size.expert_variants is None or variant in size.expert_variants
            if self.wants_at(f"{name}_expert", seed) and experts_here:
                for task in size.tasks:  # the single-task upper reference of the paper's tasks
                    if self.store.stored([cell_id(f"{name}_expert", variant, task, seed)]):
                        continue  # measured: neither its demos nor its training are needed
                    demos = stages.lerobot_dataset(
                        self.out / f"v{variant}" / f"expert_{task}", self.out / "logs" / f"expert_v{variant}_{task}.log",
                        variant, size.expert_episodes, size.image_size, behaviour=f"expert:{task}",
                        seed=stages.EXPERT_SEED,
                    )  # fmt: skip
                    checkpoint = self.train_baseline(
                        folder, logs, f"{name}_expert_{task}", demos, seed, baseline
                    )
                    self.unprompted_cells(f"{name}_expert", SavedPolicy(checkpoint), variant, seed, (task,))

    def table_i_similarity(self, seed: int, encoders: Path, human: Path, setting: str) -> Path:
        """The DVD similarity of the paper's Table I for ``setting``: human videos plus labelled scripted-expert
        demos of the target tasks (seen_robot_demos) or of the three others (unseen_robot_demos), collected in
        env 1 and the rearranged env 4."""
        size = self.size
        tasks = size.tasks if setting == "seen_robot_demos" else HELD_OUT_TASKS
        variants = tuple(v for v in TABLE_I_DEMO_VARIANTS if v in size.variants) or (1,)
        demos = [
            (stages.lerobot_dataset(
                self.out / f"v{v}" / f"demos_{task}", self.out / "logs" / f"demos_v{v}_{task}.log", v,
                size.robot_demos_per_task, size.image_size, behaviour=f"expert:{task}", seed=stages.EXPERT_SEED,
            ), task)
            for v in variants for task in tasks
        ]  # fmt: skip
        # as many pair-training steps as the human-only DVD of the same size (train_encoder's default 1500)
        args = list(size.encoder_args)
        steps = int(args[args.index("--dvd-steps") + 1]) if "--dvd-steps" in args else 1500
        return stages.dvd_with_robot_demos(self.out, human, seed, encoders, setting, demos, steps)

    def paper_design_cells(
        self, folder: Path, logs: Path, play: Path, variant: int, seed: int, encoders: Path, prompts: dict
    ) -> None:
        """ViP with the paper's design (the policy conditioned on e^r) beside the default: one training with
        the same recipe but ``--policy.design=paper``, its prompted row with its own Oracle and Random controls,
        and the "human video as input" baseline (the prompt's own e^h handed to that policy)."""
        recipe = [a for a in self.size.vip_args if not a.startswith("--policy.design=")]
        paper_in_recipe = "--policy.design=paper" in self.size.vip_args
        name = "vip" if paper_in_recipe else "vip_paper_design"  # the main training already is the paper's
        cells: list[str] = []  # what this training is for
        if self.wants("human_video_as_input"):
            cells += self.prompted_cell_ids("human_video_as_input", variant, seed, tuple(prompts))
        if self.wants("vip_paper_design") and not paper_in_recipe:
            cells += self.prompted_cell_ids("vip_paper_design", variant, seed, tuple(prompts))
            cells += [
                cell_id(f"vip_paper_design_{c}", variant, t, seed)
                for c in ("random", "oracle")
                for t in self.all_tasks
            ]
        if self.store.stored(cells):
            return  # measured: its training is not needed
        checkpoint = self.train(folder, logs, name, play, seed, ["--policy.type=vip",
                                f"--policy.encoder_path={encoders / 'vip'}", *recipe, "--policy.design=paper"])  # fmt: skip
        policy = SavedPolicy(checkpoint)
        outcomes = library_outcomes(play, policy.retrieval.library.episode_index)
        if self.wants("human_video_as_input"):
            self.prompted_cells("human_video_as_input", policy, outcomes, variant, seed, prompts,
                                ROW_SETTINGS["human_video_as_input"])  # fmt: skip
        if self.wants("vip_paper_design") and not paper_in_recipe:  # else it is the vip row itself
            self.prompted_cells("vip_paper_design", policy, outcomes, variant, seed, prompts, {})
            for row, condition in (
                ("vip_paper_design_random", "random"),
                ("vip_paper_design_oracle", "oracle_k"),
            ):
                self.control_cells(row, condition, policy, outcomes, variant, seed)
        policy.close()

    def object_play_cells(
        self, folder: Path, logs: Path, variant: int, seed: int, encoders: Path, prompts: dict[str, Path]
    ) -> None:
        """The named play variant: the same play seeds rolled out with object-centric play (``--behaviour
        object``), embedded by the same f_theta, ViP trained on it with the vip row's recipe; at each k of
        OBJECT_PLAY_K its prompted cells (``vip_object_play_k<k>``) and its ViP (Random) and ViP (Oracle, k)
        controls at that k, the paper's tasks. Nothing here reads a label but the controls and the precision."""
        size, tasks = self.size, self.size.tasks
        cells = [cell_id("separability_vip_object_play", variant, "all", seed)]
        for k in OBJECT_PLAY_K:
            cells += self.prompted_cell_ids(f"vip_object_play_k{k}", variant, seed, tuple(prompts), tasks)
            cells += [cell_id(f"vip_object_play_{c}_k{k}", variant, t, seed) for c in ("random", "oracle")
                      for t in tasks]  # fmt: skip
        if self.store.stored(cells):
            return  # measured: neither its library nor its training are needed
        play = stages.lerobot_dataset(
            folder / "play_object", logs / "play_object.log", variant, size.play_episodes, size.image_size,
            behaviour="object", encoder=encoders / "vip",
        )  # fmt: skip
        self.store.note_data(f"{logs.name}/play_object", play)
        checkpoint = self.train(folder, logs, "vip_object_play", play, seed, ["--policy.type=vip",
                                f"--policy.encoder_path={encoders / 'vip'}", *size.vip_args])  # fmt: skip
        policy = SavedPolicy(checkpoint)
        outcomes = library_outcomes(play, policy.retrieval.library.episode_index)
        self.separability_cell("vip_object_play", policy, outcomes, variant, seed)
        for k in OBJECT_PLAY_K:
            self.prompted_cells(f"vip_object_play_k{k}", policy, outcomes, variant, seed, prompts, {"knn_k": k},
                                tasks=tasks)  # fmt: skip
            for row, condition in CONTROLS:  # vip_random -> vip_object_play_random_k<k>
                self.control_cells(f"{row.replace('vip_', 'vip_object_play_')}_k{k}", condition, policy, outcomes,
                                   variant, seed, knn_k=k, tasks=tasks)  # fmt: skip
        policy.close()

    def segment_window_cells(
        self,
        folder: Path,
        logs: Path,
        play: Path,
        variant: int,
        seed: int,
        encoders: Path,
        prompts: dict[str, Path],
    ) -> None:
        """The same play episodes as a library of segment windows (``stages.segment_windows``), ViP trained on it
        with the vip row's recipe, each window's segment as its value (``--policy.value_key``) and zero motion after
        the window's 40 steps (``--policy.hold_after_plan``, docs/policy_ceiling.md "k, and the end of the plan"): its prompted
        cells (``vip_segment_windows``), its ViP (Random) and ViP (Oracle, k) controls (``vip_segment_windows_random``
        / ``_oracle``: windows whose segment did the task) and its separability, the paper's tasks; the
        ``vip_segment_windows_median`` row evaluates the same checkpoint with the median of the retrieved plans
        (``SEGMENT_WINDOW_AGGREGATES``), with its own controls."""
        from dataset_builders.build_segment_windows import SEGMENT_STATE

        row, tasks = "vip_segment_windows", self.size.tasks
        # (row, its overrides of the checkpoint's settings): the median row is the same checkpoint evaluated with
        # --policy.value_aggregate=median (inference only)
        evaluated = [(r, o) for r, o in SEGMENT_WINDOW_AGGREGATES.items() if self.wants(r)]
        cells = [cell_id(f"separability_{row}", variant, "all", seed)]
        for r, _ in evaluated:
            cells += [*self.prompted_cell_ids(r, variant, seed, tuple(prompts), tasks),
                      *(cell_id(f"{r}_{c}", variant, t, seed) for c in ("random", "oracle") for t in tasks)]  # fmt: skip
        if self.store.stored(cells):
            return  # measured: neither its library nor its training are needed
        windows = stages.segment_windows(folder / "play_windows", play, logs / "play_windows.log")
        self.store.note_data(f"{logs.name}/play_windows", windows)
        checkpoint = self.train(folder, logs, row, windows, seed, ["--policy.type=vip",
                                f"--policy.encoder_path={encoders / 'vip'}", *self.size.vip_args,
                                f"--policy.value_key={SEGMENT_STATE}",
                                # a window's plan is 40 steps, the evaluation's episode 60: still after it
                                "--policy.hold_after_plan=true"])  # fmt: skip
        for r, overrides in evaluated:
            policy = SavedPolicy(checkpoint, overrides)
            outcomes = library_outcomes(windows, policy.retrieval.library.episode_index)
            if r == evaluated[0][0]:  # the library's, whichever rows are evaluated on it
                self.separability_cell(row, policy, outcomes, variant, seed)
            self.prompted_cells(r, policy, outcomes, variant, seed, prompts, {}, tasks=tasks)
            for control, condition in CONTROLS:  # vip_random -> vip_segment_windows_random, ..._median_random
                self.control_cells(control.replace("vip_", f"{r}_"), condition, policy, outcomes, variant, seed,
                                   tasks=tasks)  # fmt: skip
            policy.close()

    # --- training -----------------------------------------------------------------------------------
    def rekeyed_cells(
        self, row: str, folder: Path, logs: Path, checkpoint: Path, design: str, variant: int, seed: int,
        encoder: Path, prompts: dict[str, Path], agent_agnostic: bool = False, keys_from: Path | None = None,
    ) -> None:  # fmt: skip
        """A row that differs from ``vip`` in its retrieval keys only: the same play episodes embedded by
        ``encoder`` (rendered without the robot for the agent-agnostic variant, embedded by the encoder trained
        on the hand-free human clips) put into the trained checkpoint as its keys (the key/value policy never
        reads them, so no retraining), prompted by ``prompts``. ``vip_cosine``: the backbone's own features,
        cosine in representation space; ``vip_agent_agnostic``: the named variant. ``keys_from``: the keys
        dataset is this already built library (``play`` or ``play_agent_agnostic``) re-embedded by ``encoder``
        instead of rendered again (the workspace-clips rows)."""
        if design != "key_value":
            print(f"{row}: skipped, the vip checkpoint uses the {design!r} design (its policy reads "
                  "the keys, so they cannot be replaced without retraining)")  # fmt: skip
            return
        if self.rekeyed_stored(row, variant, seed, prompts):
            return  # measured: neither its keys nor its checkpoint are needed
        size = self.size
        suffix = row.removeprefix("vip_")
        if keys_from is not None:
            play = stages.reembedded_dataset(
                folder / f"play_{suffix}", keys_from, encoder, logs / f"play_{suffix}.log"
            )
        elif agent_agnostic:
            play = self.play_agent_agnostic(folder, logs, variant, encoder.parent)
        else:
            play = stages.lerobot_dataset(
                folder / f"play_{suffix}", logs / f"play_{suffix}.log", variant, size.play_episodes,
                size.image_size, encoder=encoder,
            )  # fmt: skip
        rekeyed = stages.rekeyed_checkpoint(
            folder / row, checkpoint, play, encoder, logs / f"rekey_{suffix}.log"
        )
        policy = SavedPolicy(rekeyed)
        outcomes = library_outcomes(play, policy.retrieval.library.episode_index)
        self.separability_cell(row, policy, outcomes, variant, seed)
        self.prompted_cells(row, policy, outcomes, variant, seed, prompts, {})
        policy.close()

    def rekeyed_stored(self, row: str, variant: int, seed: int, prompts: dict[str, Path]) -> bool:
        """Whether every cell of a re-keyed row (its prompted cells, its separability) is stored."""
        cells = self.prompted_cell_ids(row, variant, seed, tuple(prompts))
        return self.store.stored([*cells, cell_id(f"separability_{row}", variant, "all", seed)])

    def play_agent_agnostic(self, folder: Path, logs: Path, variant: int, encoders_aa: Path) -> Path:
        """The play episodes of ``folder/play`` rendered without the robot, embedded by the hand-free f_theta
        (``encoders_aa/vip``): the agent-agnostic rows' library."""
        size = self.size
        return stages.lerobot_dataset(
            folder / f"play_{AGENT_AGNOSTIC}", logs / f"play_{AGENT_AGNOSTIC}.log", variant, size.play_episodes,
            size.image_size, encoder=encoders_aa / "vip", agent_agnostic=True,
        )  # fmt: skip

    def train(self, folder: Path, logs: Path, name: str, dataset: Path, seed: int, args: list[str]) -> Path:
        checkpoint = stages.lerobot_train(
            folder / f"train_{name}", logs / f"train_{name}.log", dataset, seed, self.size.train_steps,
            self.size.batch_size, args,
        )  # fmt: skip
        self.store.note_weights(f"{logs.name}/train_{name}", checkpoint)
        return checkpoint

    def train_baseline(self, folder: Path, logs: Path, name: str, dataset: Path, seed: int, baseline) -> Path:
        features = stages.BASELINE_INPUT_FEATURES.format(s=self.size.image_size)
        checkpoint = stages.lerobot_train(
            folder / f"train_{name}", logs / f"train_{name}.log", dataset, seed, baseline.steps, baseline.batch_size,
            [f"--policy.type={baseline.policy_type}", features, *baseline.args],
        )  # fmt: skip
        self.store.note_weights(f"{logs.name}/train_{name}", checkpoint)
        return checkpoint

    # --- cells --------------------------------------------------------------------------------------
    def _base(self, row: str, variant: int, task: str, seed: int | None, prompted: bool = False) -> dict:
        start = eval_seed(variant, self.all_tasks.index(task))
        episodes = self.size.episodes if prompted else self.size.unprompted_episodes
        return {
            "row": row, "variant": variant, "task": task, "seed": seed, "episodes": episodes,
            "eval_seeds": [start, start + episodes - 1],
        }  # fmt: skip

    def media(self, policy: SavedPolicy, variant: int, seed: int, prompts: dict[str, Path]) -> None:
        """``media/v<v>_s<s>_<task>.gif`` per paper task: the first prompt of the first tier beside ViP's
        rollout on that cell's first evaluation episode."""
        from eval.benchmark.media import prompt_beside_rollout
        from lerobot_vip.prompts import PromptSet
        from lerobot_vip.video_io import read_video

        tier = next(iter(prompts))
        prompt_set = PromptSet.from_json(prompts[tier])
        for task in self.size.tasks:
            gif = self.record / "media" / f"v{variant}_s{seed}_{task}.gif"
            if gif.exists():
                continue
            video = prompt_set.video_for(task, 0)
            conditioning = policy.retrieval.translate_video(video, policy.retrieval.settings())
            with tempfile.TemporaryDirectory() as tmp:
                result = policy.rollout(task, variant, 1, eval_seed(variant, self.all_tasks.index(task)),
                                        conditioning, videos_dir=Path(tmp))  # fmt: skip
                rollout = read_video(result["video_paths"][0])
            outcome = "success" if result["successes"][0] else "failure"
            prompt_beside_rollout(read_video(video), rollout, gif, f"human prompt ({tier})",
                                  f"ViP, env {variant}\n{task}: {outcome}")  # fmt: skip

    def separability_cell(
        self, row: str, policy: SavedPolicy, outcomes: dict, variant: int, seed: int
    ) -> None:
        """The robot side's own separability of a ViP policy's library (mean pairwise cosine, self-kNN
        precision per task against the base rate): it bounds both retrieval and the policy (issue 9)."""
        from eval.translation_precision import library_separability

        embeddings = policy.retrieval.library.embeddings.numpy()

        def measure() -> dict:
            sep = library_separability(
                embeddings, outcomes, k=min(10, len(embeddings) - 1), tasks=self.all_tasks
            )
            return {"row": "separability", "library_of": row, "variant": variant, "seed": seed, "task": "all",
                    "episodes": 0, "success": None, "separability": sep}  # fmt: skip

        self.store.get_or_run(cell_id(f"separability_{row}", variant, "all", seed), measure)

    def random_play(self, variant: int, row: str = "random_play") -> None:
        """The play itself on the evaluation seeds, no policy: DVD's random keypoint play (``random_play``, every
        task) or the named object-centric play (``object_play``, the paper's tasks)."""
        from lerobot_vip.envs.tabletop.behaviours import ObjectCentricPlay, RandomKeypointPlay, rollout
        from lerobot_vip.envs.tabletop.tabletop_env import TableTopEnv

        play, tasks = (
            (RandomKeypointPlay, self.all_tasks)
            if row == "random_play"
            else (ObjectCentricPlay, self.size.tasks)
        )
        for task in tasks:
            t = self.all_tasks.index(task)

            def measure(task=task, t=t) -> dict:
                env = TableTopEnv(task=task, variant=variant, obs_type="state", render_mode=None)
                start = eval_seed(variant, t)
                wins = [
                    bool(rollout(env, play(), start + i)["is_success"])
                    for i in range(self.size.unprompted_episodes)
                ]
                env.close()
                return {**self._base(row, variant, task, None), "success": float(np.mean(wins))}

            self._report(self.store.get_or_run(cell_id(row, variant, task), measure))

    def prompted_cell_ids(
        self, row: str, variant: int, seed: int, tiers: tuple[str, ...], tasks: tuple[str, ...] | None = None
    ) -> list[str]:
        """The ids ``prompted_cells`` measures for these tiers and tasks (default every task)."""
        return [
            cell_id(row, variant, task, seed, tier, i)
            for tier in tiers for task in tasks or self.all_tasks for i in range(self.size.prompts_per_task)
        ]  # fmt: skip

    def prompted_cells(
        self, row: str, policy: SavedPolicy, outcomes: dict, variant: int, seed: int, prompts: dict[str, Path],
        overrides: dict, tiers: tuple[str, ...] | None = None, tasks: tuple[str, ...] | None = None,
    ) -> None:  # fmt: skip
        from lerobot_vip.prompts import PromptSet

        retrieval = policy.retrieval
        for tier in tiers or tuple(prompts):
            prompt_set = PromptSet.from_json(prompts[tier])
            for task in tasks or self.all_tasks:
                t = self.all_tasks.index(task)
                for i in range(self.size.prompts_per_task):

                    def measure(task=task, t=t, i=i, tier=tier, prompt_set=prompt_set) -> dict:
                        video = prompt_set.video_for(task, i)
                        s = {**retrieval.settings(), **overrides}
                        if s["similarity"] == "none" and retrieval.design != "paper":
                            return {**self._base(row, variant, task, seed, prompted=True), "tier": tier,
                                    "prompt": i, "success": None, "reason": f"the prompt's own embedding cannot condition the {retrieval.design} "
                                    "design (its policy takes a retrieved episode's value)"}  # fmt: skip
                        start = time.perf_counter()
                        if s["similarity"] == "none":
                            conditioning, precision, k = retrieval.translate_video(video, s), None, None
                        else:
                            rows = retrieval.retrieve_rows(video, s)
                            conditioning = retrieval.conditioning_for_rows(rows, s)
                            precision, k = float(outcomes[task][rows.numpy()].mean()), len(rows)
                        translate_s = time.perf_counter() - start
                        result = policy.rollout(
                            task, variant, self.size.episodes, eval_seed(variant, t), conditioning
                        )
                        return {
                            **self._base(row, variant, task, seed, prompted=True), "tier": tier, "prompt": i,
                            "prompt_video": str(Path(video).name), "success": float(np.mean(result["successes"])),
                            "translation_precision": precision, "k": k,
                            "library_size": len(retrieval.library), "library_base_rate": float(outcomes[task].mean()),
                            "prompt_seconds": translate_s, "episode_seconds": result["seconds"] / self.size.episodes,
                            "similarity": s["similarity"], "knn_k": s["knn_k"],
                            "value_aggregate": s["value_aggregate"] if retrieval.design == "key_value" else None,
                        }  # fmt: skip

                    self._report(self.store.get_or_run(cell_id(row, variant, task, seed, tier, i), measure))

    def control_cells(
        self, row: str, condition: str, policy: SavedPolicy, outcomes: dict, variant: int, seed: int,
        knn_k: str | None = None, tasks: tuple[str, ...] | None = None,
    ) -> None:  # fmt: skip
        """``condition`` ("random" / "oracle_k": library rows drawn without retrieval) at the checkpoint's k or
        ``knn_k``, for ``tasks`` (default every task); each task keeps its evaluation seeds."""
        from eval.policy_ceiling import ConditionError
        from lerobot_vip.embedding_library import KnnK

        library, knn_k = policy.retrieval.library, knn_k or policy.config.knn_k
        k = KnnK.parse(knn_k).resolve(len(library))
        for task in tasks or self.all_tasks:
            t = self.all_tasks.index(task)

            def measure(task=task, t=t) -> dict:
                retrieval = policy.retrieval
                aggregate = (
                    retrieval.settings()["value_aggregate"] if retrieval.design == "key_value" else None
                )
                base = {**self._base(row, variant, task, seed), "k": k, "knn_k": knn_k, "value_aggregate": aggregate,
                        "library_size": len(library), "library_base_rate": float(outcomes[task].mean())}  # fmt: skip
                try:  # e.g. too few positives in a small library: reported, not fatal
                    success = control_success(
                        policy, condition, task, outcomes[task], k, self.size.unprompted_episodes,
                        variant, eval_seed(variant, t), seed,
                    )  # fmt: skip
                except ConditionError as err:
                    return {**base, "success": None, "reason": str(err)}
                return {**base, "success": success}

            self._report(self.store.get_or_run(cell_id(row, variant, task, seed), measure))

    def unprompted_cells(
        self, row: str, policy: SavedPolicy, variant: int, seed: int, tasks: tuple[str, ...]
    ) -> None:
        for task in tasks:
            t = self.all_tasks.index(task)

            def measure(task=task, t=t) -> dict:
                episodes = self.size.unprompted_episodes
                result = policy.rollout(task, variant, episodes, eval_seed(variant, t))
                return {
                    **self._base(row, variant, task, seed), "success": float(np.mean(result["successes"])),
                    "episode_seconds": result["seconds"] / episodes, "policy_type": policy.config.type,
                }  # fmt: skip

            self._report(self.store.get_or_run(cell_id(row, variant, task, seed), measure))
        policy.close()

    @staticmethod
    def _report(cell: dict) -> None:
        success = "n/a" if cell.get("success") is None else f"{100 * cell['success']:.0f}%"
        where = " ".join(str(cell[k]) for k in ("tier", "prompt") if k in cell)
        print(f"  {cell['cell']:<52} {success:>5} ({cell['episodes']} episodes) {where}", flush=True)
