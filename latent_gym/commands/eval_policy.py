"""``latent-gym eval-policy``: a learned policy's closed-loop success on the fixed evaluation seeds.

    latent-gym eval-policy --policy runs/policy --env latent_gym/FrankaLiftCube-v0 --episodes 50 --out runs/eval
    latent-gym eval-policy --policy runs/policy --suite franka-10 --episodes 10 --out runs/eval-suite --videos 1

Episode ``i`` of a task is reset with seed ``--seed-start + i`` (for a suite, the entry's own seeds,
the same numbers), so every policy meets the same initial states. Writes ``eval_info.json``
(LeRobot's shape: per-episode results, success rate with a 95 % Wilson interval, rewards, env
steps per second), ``report.md`` and the first ``--videos`` episodes as MP4 (rendered at
``--video-size`` px, with the instruction, step and success drawn on them) and a contact sheet to
``--out/videos`` (a suite: one folder per task setting plus the overall pair), and prints the report.

Split over processes or machines: ``--shard I/N`` runs the episodes ``k`` of every task with
``k mod N == I`` (the folder records the shard and the whole seed list), ``--device cuda:I`` puts
the policy on a GPU, and ``latent-gym eval-merge`` pools the shards' folders into the unsharded
run's ``eval_info.json``::

    for I in 0 1; do latent-gym eval-policy --policy runs/policy --suite franka-10 --shard $I/2 --device cuda:$I --out runs/eval.$I & done; wait
    latent-gym eval-merge runs/eval.0 runs/eval.1 --out runs/eval
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import tyro

from latent_gym.commands.collect import SHARD_FLAG
from latent_gym.config_checks import check_int, json_object
from latent_gym.data.sharding import Shard
from latent_gym.suites import EPISODES_PER_TASK, EVAL_SEED_START, UnknownSuiteError, get_suite


@dataclass(frozen=True)
class Config:
    """Evaluate a learned policy in closed loop on fixed seeds: success rate, eval_info.json, report.md, videos."""

    policy: str
    """Policy checkpoint folder (config.json + model.safetensors), loaded with ``latent_gym.policies.load_policy``."""
    out: str
    """Folder for eval_info.json, report.md and videos/."""
    env: str | None = None
    """Gymnasium id to evaluate on (or --suite)."""
    suite: str | None = None
    """Evaluation suite (``latent_gym.suites``: franka-10, aloha-8-easy, ...) instead of --env."""
    episodes: int | None = None
    """Episodes per task: 50 by default with --env; with --suite, the first N seeds of each entry (default: all)."""
    num_envs: int = 4
    """Sub-envs stepped together (batched predict)."""
    videos: int = 0
    """Write MP4s of the first K episodes of each task, and videos/contact_sheet.png of them."""
    video_size: int = 256
    """Videos' frame height in px: the observed camera rendered at this size (several cameras tiled),
    apart from the observation, which keeps the policy's own size."""
    sync: bool = False
    """Step the sub-envs in this process (SyncVectorEnv) instead of spawned workers."""
    seed_start: int = EVAL_SEED_START
    """First reset seed with --env (episode i uses seed_start + i)."""
    env_kwargs: str | None = None
    """JSON object of extra gym.make kwargs, e.g. '{"image_size": 64}' (overrides the policy's own)."""
    progress: bool = True
    """Show the progress bar."""
    execution: str | None = None
    """How the policy runs its action chunks: ``open-loop`` or ``ensemble`` (default: as trained)."""
    action_steps: int | None = None
    """Actions run per chunk in ``open-loop`` (0: the whole chunk; default: as trained)."""
    device: str = "cpu"
    """torch device the policy runs on: ``cpu``, ``cuda`` or ``cuda:N``."""
    shard: Shard = field(default_factory=Shard)
    """Run only part I of N of every task's seeds (seed index k goes to shard k mod N); merge the
    shards' folders with ``latent-gym eval-merge``. The default 0/1 runs them all."""

    def __post_init__(self) -> None:
        if (self.env is None) == (self.suite is None):
            raise ValueError(f"pass exactly one of --env and --suite, got env={self.env!r}, suite={self.suite!r}")
        if self.suite is not None:
            try:
                get_suite(self.suite)
            except UnknownSuiteError as error:
                raise ValueError(str(error)) from None
        for name in ("episodes", "num_envs"):
            if getattr(self, name) is not None:
                check_int(name, getattr(self, name), minimum=1)
        check_int("videos", self.videos, minimum=0)
        from latent_gym.evaluation.video import check_video_size

        check_video_size(self.video_size)
        check_int("seed_start", self.seed_start, minimum=0)
        if not re.fullmatch(r"cpu|cuda(:\d+)?", self.device):
            raise ValueError(f"device must be 'cpu', 'cuda' or 'cuda:N', got {self.device!r}")
        self.parsed_env_kwargs()

    def parsed_env_kwargs(self) -> dict:
        """``env_kwargs`` as a dict (empty when not given)."""
        return {} if self.env_kwargs is None else json_object("env_kwargs", self.env_kwargs)


FLAGS = {Config: {"shard": SHARD_FLAG, "device": tyro.conf.arg(metavar="cpu|cuda|cuda:N")}}


def run(config: Config) -> int:
    from latent_gym.checkpoints import WEIGHTS_FILE, file_sha256
    from latent_gym.evaluation import evaluate, evaluate_many
    from latent_gym.training.distributed import resolve_device

    if not Path(config.policy).is_dir():
        raise FileNotFoundError(f"policy folder not found: {config.policy}")
    device = resolve_device(config.device)  # a GPU that is not there: one line, before anything loads
    from latent_gym.policies import load_policy

    agent = load_policy(config.policy, device=device)
    if config.execution is not None or config.action_steps is not None:
        agent.set_execution(config.execution, config.action_steps)
    weights = Path(config.policy) / WEIGHTS_FILE
    # What eval-merge compares across shards (the weights, how chunks run) and where this one ran.
    agent_info = {
        "policy": str(Path(config.policy).resolve()),
        "weights_sha256": file_sha256(weights) if weights.is_file() else None,
        "execution": config.execution,
        "action_steps": config.action_steps,
        "device": str(device),
    }
    common = dict(
        num_envs=config.num_envs,
        vectorization_mode="sync" if config.sync else "async",
        env_kwargs=config.parsed_env_kwargs(),
        video_episodes=config.videos,
        video_size=config.video_size,
        out=config.out,
        show_progress=config.progress,
        seed_start=config.seed_start,
        agent_info=agent_info,
        shard=config.shard,
    )
    if config.env is not None:
        result = evaluate(agent, config.env, episodes=EPISODES_PER_TASK if config.episodes is None else config.episodes, **common)
    else:
        result = evaluate_many(agent, config.suite, episodes=config.episodes, **common)
    print(result.report())
    print(f"wrote {Path(config.out) / 'eval_info.json'}")
    if config.shard.count > 1:
        print(
            f"shard {config.shard}: pool all {config.shard.count} shards' folders with latent-gym eval-merge SHARD_DIR... --out NEW_FOLDER"
        )
    return 0
