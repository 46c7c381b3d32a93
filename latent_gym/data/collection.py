"""Collect episodes of an env with a scripted or random policy into a recording on disk.

Episode i runs with seed ``seed + i``; a shard I/N runs the episodes with i % N == I, so shards
collected anywhere merge into the same dataset as one run. Every finished episode is on disk
at once (see :mod:`latent_gym.data.minari_io`), and ``resume`` skips the seeds already there:
the result is the same as an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
from tqdm import tqdm

from latent_gym.atomic_files import undo_new_output
from latent_gym.config_checks import check_choice, check_int, check_number
from latent_gym.data.minari_io import clear_partial, recorded_episode_dirs, recorded_seeds
from latent_gym.data.policies import POLICIES, env_family
from latent_gym.data.sharding import COMPATIBLE_SETTINGS, Shard, differing_settings, read_collection, write_collection


@dataclass
class CollectConfig:
    """Settings of one ``latent-gym collect`` run."""

    env_id: str
    """Gymnasium id, e.g. ``latent_gym/FrankaLiftCube-v0``, ``latent_gym_third_party/MetaWorld-reach-v3`` or ``Meta-World/MT1``."""
    out: str
    """Recording folder to write."""
    episodes: int
    """Total number of episodes across all shards."""
    policy: str = "expert"
    """``expert`` (the task's scripted expert) or ``random`` (uniform actions)."""
    noise: float = 0.0
    """Std of Gaussian noise added to expert actions (normalized action units)."""
    expert_style: str = "human"
    """Pace of latent_gym's scripted experts: ``human`` (smooth, teleoperation speed, paused at
    grasps; the default) or ``fast`` (at the action limits). Human-paced experts are slower than
    the noise: keep ``noise`` at 0.03 or less with them."""
    seed: int = 0
    """Episode i uses seed ``seed + i``."""
    image_size: int = 128
    """Square frame side in pixels."""
    camera: str | None = None
    """Camera to record (default: the env's default camera)."""
    task: str | None = None
    """Task name, for multi-task suites (Meta-World MT1)."""
    shard: Shard = field(default_factory=Shard)
    """Which part of the episodes this run collects."""
    resume: bool = False
    """Continue a recording at ``out``, skipping episodes it already holds."""
    max_steps: int | None = None
    """Truncate episodes after this many steps (default: the env's own time limit)."""
    strip_actions: bool = False
    """Record an action-free recording: frames, rewards, success flags, instruction and seed,
    no action values (the paper's action-free videos; ``latent-gym annotate`` labels them)."""
    record_state: bool = False
    """Also record the state vector (latent_gym tasks made with ``obs_type="pixels_state"``),
    which policies that read proprioception train on."""
    show_progress: bool = True
    """Show a tqdm progress bar."""

    def __post_init__(self):
        if not self.env_id:
            raise ValueError(f"env_id must be a Gymnasium id, got {self.env_id!r}")
        from latent_gym.envs import EXPERT_STYLES

        check_int("episodes", self.episodes)
        check_choice("policy", self.policy, POLICIES)
        check_choice("expert_style", self.expert_style, EXPERT_STYLES)
        check_number("noise", self.noise, minimum=0.0)
        check_int("seed", self.seed, minimum=0)
        check_int("image_size", self.image_size, minimum=8)
        if self.max_steps is not None:
            check_int("max_steps", self.max_steps)
        if not isinstance(self.strip_actions, bool):
            raise ValueError(f"strip_actions must be True or False, got {self.strip_actions!r}")
        if isinstance(self.shard, str):
            self.shard = Shard.parse(self.shard)

    def settings(self) -> dict:
        """What ``collection.json`` stores: everything that determines the episodes."""
        values = dataclasses.asdict(self)
        for transient in ("out", "resume", "show_progress"):
            values.pop(transient)
        values["shard"] = str(self.shard)
        return values


@dataclass(frozen=True)
class CollectResult:
    recorded: int
    """Episodes recorded by this run."""
    skipped: int
    """Episodes already on disk (resume)."""
    total: int
    """Finished episodes in the recording now."""
    out: str
    """The recording (``CollectConfig.out``)."""

    def summary(self) -> str:
        """The line ``latent-gym collect`` (and the demo) prints."""
        return f"recorded {self.recorded} episode(s), {self.skipped} already present; {self.total} in {self.out}"


def collect(config: CollectConfig) -> CollectResult:
    """Run the episodes of ``config.shard`` and record them at ``config.out``.

    Everything that can be checked (the settings, ``--out``, the env id, its module and task) is
    checked before anything is written; ``collection.json`` is written once the first episode is
    on disk. A run that fails before that leaves ``--out`` as it found it.
    """
    out = Path(config.out)
    family = env_family(config.env_id, config.task, config.image_size, config.camera)
    family.record_state = config.record_state
    resuming = _check_output(out, config)
    env = family.make(config.seed)
    existed = out.exists()
    try:
        result = _record(config, family, env, out, resuming)
    except BaseException:
        if not resuming and read_collection(out) is None:
            undo_new_output(out, existed)
        raise
    return result


def _record(config: CollectConfig, family, env: gym.Env, out: Path, resuming: bool) -> CollectResult:
    from latent_gym.wrappers.record_frame_pairs import RecordFramePairs

    if resuming:
        clear_partial(out)
    done = recorded_seeds(out)
    indices = config.shard.episode_indices(config.episodes)
    todo = [i for i in indices if config.seed + i not in done]
    if config.max_steps is not None:
        env = gym.wrappers.TimeLimit(env, config.max_steps)
    env = RecordFramePairs(
        env,
        out,
        camera=family.camera,
        task_id=family.task_id,
        image_size=config.image_size,
        success_key=family.success_key,
        strip_actions=config.strip_actions,
    )
    bar = tqdm(
        total=len(indices), initial=len(indices) - len(todo), desc="collect", unit="episode", disable=not config.show_progress
    )
    successes = 0
    try:
        for done_now, i in enumerate(todo, start=1):
            seed = config.seed + i
            obs, _ = env.reset(seed=seed)
            policy = family.policy(config.policy, env, config.noise, seed, config.expert_style)
            success = False
            while True:
                obs, _, terminated, truncated, info = env.step(policy(obs))
                success = success or bool(info.get(family.success_key, False))
                if terminated or truncated:
                    break
            if done_now == 1 and not resuming:
                write_collection(out, config.settings())
            successes += success
            bar.update(1)
            bar.set_postfix(success=f"{successes}/{done_now}")
    finally:
        bar.close()
        env.close()
    if not todo and not resuming:  # a shard with no episodes: still a (empty) recording
        out.mkdir(parents=True, exist_ok=True)
        write_collection(out, config.settings())
    return CollectResult(
        recorded=len(todo), skipped=len(indices) - len(todo), total=len(recorded_episode_dirs(out)), out=config.out
    )


def _check_output(out: Path, config: CollectConfig) -> bool:
    """Raise if ``out`` cannot take this run (writes nothing); whether the run resumes a recording."""
    existing = read_collection(out)
    if existing is None:
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise FileExistsError(f"--out {out} exists and is not a latent_gym recording; choose a new folder")
        return False
    if not config.resume:
        raise FileExistsError(f"--out {out} already holds a recording; pass --resume to continue it or choose a new folder")
    # Resuming continues one shard, so unlike merging the shard must agree too.
    if differences := differing_settings(existing, config.settings(), keys=(*COMPATIBLE_SETTINGS, "shard")):
        raise ValueError(f"cannot resume {out}: it was collected with other settings ({'; '.join(differences)})")
    return True
