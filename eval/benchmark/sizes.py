"""The benchmark's sizes: what ``--size smoke | demo | full`` runs (issue 11).

- ``smoke``: the plumbing in a few minutes (CI): every stage and cheap row runs for real on tiny data; its
  success rates mean nothing.
- ``demo``: what ``make demo`` runs (about 30-35 min on 2 CPU cores): variant 1, one training seed, every
  row but the ones that need extra policy trainings (Diffusion, per-task experts, the cosine encoder).
- ``full``: the paper's protocol: variants 1-4, 3 held-out prompts per task and tier, 2 training seeds, every
  row, the held-out tasks as a second table, the k ablation; every (row, variant, task, tier) cell pooled over
  its prompts and seeds is >= 50 episodes (9 per prompt, 27 per unprompted cell, times 2 seeds). The rows
  whose cost is one more training per seed (Diffusion on play, the per-task experts) and the k ablation run
  at the first seed, the experts in variant 1. About 11 h on 2 CPU cores (estimated from the demo's measured
  stage times): it resumes cell by cell.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from lerobot_vip.envs.tabletop.tasks import PAPER_TASKS

HELD_OUT_TASKS: tuple[str, ...] = ("open_drawer", "push_cup_left", "turn_faucet_left")


@dataclass(frozen=True)
class LeRobotBaseline:
    """A LeRobot policy trained by ``lerobot-train`` beside ViP, with a CPU-sized configuration."""

    policy_type: str  # "act" | "diffusion"
    steps: int
    batch_size: int
    args: tuple[str, ...]  # extra lerobot-train flags (the CPU-sized config, stated in the report)


def act_baseline(steps: int, batch_size: int = 8) -> LeRobotBaseline:
    """ACT (Zhao et al. 2023) at CPU size: ResNet-18 from scratch (no download), a 2+1-layer d=128
    transformer, chunks of 20 actions (play is three 20-step segments), executed whole."""
    return LeRobotBaseline(
        "act",
        steps,
        batch_size,
        (
            "--policy.pretrained_backbone_weights=null",
            "--policy.dim_model=128",
            "--policy.n_heads=4",
            "--policy.dim_feedforward=512",
            "--policy.n_encoder_layers=2",
            "--policy.n_decoder_layers=1",
            "--policy.latent_dim=16",
            "--policy.chunk_size=20",
            "--policy.n_action_steps=20",
        ),
    )


def diffusion_baseline(steps: int, batch_size: int = 8, image_size: int = 96) -> LeRobotBaseline:
    """Diffusion Policy (Chi et al. 2023) at CPU size: ResNet-18 from scratch with group norm, a U-Net of
    widths 64/128/256, DDIM with 10 denoising steps at inference, LeRobot's horizon 16 / 8 executed, random
    crops of 7/8 of the image (84 px of 96) in training."""
    crop = image_size * 7 // 8
    return LeRobotBaseline(
        "diffusion",
        steps,
        batch_size,
        (
            "--policy.pretrained_backbone_weights=null",
            "--policy.use_group_norm=true",
            "--policy.down_dims=[64,128,256]",
            f"--policy.crop_shape=[{crop},{crop}]",
            "--policy.noise_scheduler_type=DDIM",
            "--policy.num_inference_steps=10",
        ),
    )


@dataclass(frozen=True)
class BenchmarkSize:
    """Everything a size fixes. Seeds are training seeds (encoder and policies); play episodes use seeds
    0..play_episodes-1 in every variant, expert demos 4_000_000+, evaluation episodes 1_000_000+."""

    name: str
    variants: tuple[int, ...]
    tasks: tuple[str, ...]
    held_out_tasks: tuple[str, ...]
    tiers: tuple[str, ...]
    prompts_per_task: int
    episodes: int  # per prompted (row, variant, task, tier, prompt, seed) cell
    seeds: tuple[int, ...]
    human_clips_per_class: int
    encoder_epochs: int
    encoder_args: tuple[str, ...]  # extra train_encoder flags
    play_episodes: int
    image_size: int
    train_steps: int
    batch_size: int
    rows: tuple[str, ...]
    k_ablation: tuple[str, ...]  # knn_k values of the k-ablation row (the paper's Fig. 4)
    expert_episodes: int  # labelled scripted-expert demos per task, for the *_expert rows
    robot_demos_per_task: int  # labelled expert demos per task and demo variant, for the Table I similarity
    act: LeRobotBaseline
    diffusion: LeRobotBaseline
    notes: tuple[str, ...] = field(default=())
    # per unprompted cell (random play, the Oracle and Random controls, ACT / Diffusion, the experts); None:
    # ``episodes``. Set to episodes x prompts_per_task so a prompted and an unprompted cell weigh the same.
    control_episodes: int | None = None
    # rows measured at the first training seed only (their cost is a training per seed, or many cells)
    single_seed_rows: tuple[str, ...] = field(default=())
    expert_variants: tuple[int, ...] | None = None  # where the per-task expert rows run; None: every variant
    vip_args: tuple[str, ...] = field(
        default=()
    )  # extra lerobot-train flags of every ViP training (a recipe)

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def unprompted_episodes(self) -> int:
        return self.control_episodes or self.episodes

    def runs_at(self, row: str, seed: int) -> bool:
        """Whether ``row`` is measured at training seed ``seed`` (single-seed rows at the first seed only)."""
        return row not in self.single_seed_rows or seed == self.seeds[0]


# A library of segment windows (dataset_builders/build_segment_windows.py; issue 9): the same play episodes, each
# segment s >= 1 with its reach as an episode, keyed on the segment alone, the value the segment's own plan
# (--policy.value_key=observation.segment_state); ViP trained on it with the vip row's recipe, prompted by the same
# human videos, with its ViP (Random) and ViP (Oracle, k) controls (vip_segment_windows_random / _oracle). The
# paper's three tasks.
# vip_segment_windows_median: the same checkpoint evaluated with the median of the retrieved plans (per number, for
# the hand's x, y, z; --policy.value_aggregate=median, inference only; docs/policy_ceiling.md, session 44).
SEGMENT_WINDOW_AGGREGATES: dict[str, dict] = {
    "vip_segment_windows": {},
    "vip_segment_windows_median": {"value_aggregate": "median"},
}
SEGMENT_WINDOW_ROWS: tuple[str, ...] = tuple(SEGMENT_WINDOW_AGGREGATES)
ALL_ROWS: tuple[str, ...] = (
    "random_play",
    "vip_random",
    "vip_oracle",
    "human_video_as_input",
    "vip_cosine",
    "vip_dvd",
    "vip",
    "vip_paper_design",
    "vip_agent_agnostic",
    "vip_workspace_clips",
    "vip_agent_agnostic_workspace_clips",
    "k_ablation",
    "k_ablation_controls",
    "act_play",
    "diffusion_play",
    "act_expert",
    "diffusion_expert",
    "vip_dvd_seen_demos",
    "vip_dvd_unseen_demos",
    "object_play",
    "vip_object_play",
    *SEGMENT_WINDOW_ROWS,
)
# The paper's Table I (not zero-shot): the DVD similarity is trained on human videos plus labelled robot demos
# collected in env 1 and its rearranged version (env 4) (those of the two a size evaluates; env 1 at least), of
# the target tasks (seen) or of the others (unseen).
TABLE_I_ROWS: dict[str, str] = {
    "vip_dvd_seen_demos": "seen_robot_demos",
    "vip_dvd_unseen_demos": "unseen_robot_demos",
}
TABLE_I_DEMO_VARIANTS: tuple[int, ...] = (1, 4)
# The named play variant (not the paper's play): object-centric play (``--behaviour object``: DVD's keypoint play
# with each keypoint drawn near one of the objects, still no task). ``object_play``: that play's own success on the
# evaluation seeds (its base rate); ``vip_object_play``: ViP trained and retrieving on a library of it (the same
# seeds, encoder and recipe as ``vip``), at each k of OBJECT_PLAY_K with its ViP (Random) and ViP (Oracle, k)
# controls at that k. The paper's three tasks only (its cost is a library build and a training per unit).
OBJECT_PLAY_ROWS: tuple[str, ...] = ("object_play", "vip_object_play")
# 3% is the vip row's own k; 5% and 10% are points of the full size's k ablation of the paper's play, so both plays
# are compared at equal k (session 25's side runs on s0 v1's own prompts pointed to 6-15%: docs/policy_ceiling.md).
OBJECT_PLAY_K: tuple[str, ...] = ("3%", "5%", "10%")
# Rows whose cost is an extra policy training per (variant, seed), or per task: left out of the demo size.
EXPENSIVE_ROWS: tuple[str, ...] = (
    "vip_cosine", "diffusion_play", "act_expert", "diffusion_expert", *OBJECT_PLAY_ROWS, *SEGMENT_WINDOW_ROWS,
)  # fmt: skip
# The named workspace-clips variants: human clips filmed in the robot's workspace join the encoder's training (two
# more human builds and two encoders per seed, ~8 min at the demo's size): measured by the smoke and full sizes.
WORKSPACE_CLIPS_ROWS: tuple[str, ...] = ("vip_workspace_clips", "vip_agent_agnostic_workspace_clips")

SIZES: dict[str, BenchmarkSize] = {
    "smoke": BenchmarkSize(
        name="smoke",
        variants=(1,),
        tasks=PAPER_TASKS,
        held_out_tasks=HELD_OUT_TASKS[:1],
        tiers=("wild", "workspace"),
        prompts_per_task=1,
        episodes=1,
        seeds=(0,),
        human_clips_per_class=2,
        encoder_epochs=1,
        encoder_args=("--head-epochs", "1", "--dvd-steps", "10"),
        play_episodes=16,
        image_size=32,
        train_steps=4,
        batch_size=4,
        rows=ALL_ROWS,
        k_ablation=("1", "25%"),
        expert_episodes=2,
        robot_demos_per_task=1,
        act=act_baseline(steps=2, batch_size=2),
        diffusion=diffusion_baseline(steps=2, batch_size=2, image_size=32),
        notes=("plumbing only: tiny data, a few training steps; success rates mean nothing",),
    ),
    "demo": BenchmarkSize(
        name="demo",
        variants=(1,),
        tasks=PAPER_TASKS,
        held_out_tasks=(),
        tiers=("wild", "workspace"),
        prompts_per_task=2,
        episodes=10,
        seeds=(0,),
        human_clips_per_class=60,
        encoder_epochs=10,
        encoder_args=(),
        play_episodes=400,
        image_size=96,
        train_steps=2000,
        batch_size=32,
        rows=tuple(r for r in ALL_ROWS if r not in EXPENSIVE_ROWS + WORKSPACE_CLIPS_ROWS),
        k_ablation=("1", "5%"),
        expert_episodes=0,
        robot_demos_per_task=10,
        act=act_baseline(steps=1000),
        diffusion=diffusion_baseline(steps=1000),
        notes=("one variant and one training seed: no spread over seeds",),
    ),
    "full": BenchmarkSize(
        name="full",
        variants=(1, 2, 3, 4),
        tasks=PAPER_TASKS,
        held_out_tasks=HELD_OUT_TASKS,
        tiers=("wild", "workspace"),
        prompts_per_task=3,
        episodes=9,
        control_episodes=27,
        seeds=(0, 1),
        human_clips_per_class=60,
        encoder_epochs=10,
        encoder_args=(),
        play_episodes=1000,
        image_size=96,
        train_steps=4000,
        batch_size=32,
        rows=ALL_ROWS,
        k_ablation=("1", "0.1%", "0.5%", "1%", "2%", "3%", "5%", "10%"),
        expert_episodes=50,
        robot_demos_per_task=50,
        act=act_baseline(steps=2000),
        diffusion=diffusion_baseline(steps=2000),
        single_seed_rows=("k_ablation", "diffusion_play", "act_expert", "diffusion_expert"),
        expert_variants=(1,),
        notes=(
            "the k ablation, Diffusion on play and the per-task experts at the first training seed only; the "
            "experts in variant 1 on the paper's three tasks",
        ),
    ),
}


def get_size(name: str) -> BenchmarkSize:
    if name not in SIZES:
        raise ValueError(f"Unknown benchmark size {name!r}: choose one of {sorted(SIZES)}.")
    return SIZES[name]
