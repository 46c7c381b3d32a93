"""How much AnnotateLatentActions + ScoreLatentActions add to an env's step time.

Stacks: the bare env; + AnnotateLatentActions; + ScoreLatentActions scoring every step
(``per_step=True``); + deferred scoring (batches of ``batch_steps`` and episode ends) inline
(``background=False``); + ScoreLatentActions with no options, the default (deferred, in a worker
thread). Target (issues 10 and 27): annotate + the default score costs at most 1.15 x (env step +
the LAM's batched IDM + FDM + gains time per pair, measured alone in the same run), i.e. scoring
costs what the model costs and no more. The timed steps of a scoring stack end with a timed
``flush()``, so work still queued or running in the thread is paid for. The LAM is the default
small one (``LAMConfig()``, untrained weights: the timing does not depend on training) or --lam DIR.

    python benchmarks/wrapper_overhead.py                      # default task, 8 sub-envs
    python benchmarks/wrapper_overhead.py --env latent_gym/AlohaTransferCube-v0 --steps 100
    python benchmarks/wrapper_overhead.py --device cuda        # the LAM on a GPU
    python benchmarks/wrapper_overhead.py --lam-width 8        # a 0.12 M-parameter LAM

Prints a Markdown table (also written next to --json as .md): milliseconds per (vector) step of the
bare env, with annotation, and with annotation + each scoring mode (which reuses the annotator's
latents), the LAM alone per pair, the budget and whether the default mode is within it.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from latent_gym.config_checks import check_int, json_object  # noqa: E402
from latent_gym.provenance import provenance_line  # noqa: E402

TARGET_RATIO = 1.15
LAM_BATCH = 64


@dataclass
class Args:
    """How much AnnotateLatentActions + ScoreLatentActions add to an env's step time."""

    env: str | None = None
    """Gymnasium id (None: the first registered latent_gym Franka task)."""
    env_kwargs: str = '{"obs_type": "pixels"}'
    """JSON keyword arguments for gym.make."""
    lam: str | None = None
    """LAM checkpoint folder (None: an untrained LAMConfig() model)."""
    lam_image_size: int = 64
    """Image side of the default LAM."""
    lam_width: int | None = None
    """Base channel width of the default LAM (None: LAMConfig's 32)."""
    device: str = "cpu"
    """torch device of the LAM, e.g. cuda."""
    steps: int = 200
    """Timed steps per configuration (a quarter of them, at least 10, for the vector rows)."""
    rounds: int = 3
    """Alternating rounds per stack; medians are reported."""
    num_envs: int = 8
    """AsyncVectorEnv sub-envs (0 skips the vector rows)."""
    threads: int = 1
    """torch threads for the LAM in the main process."""
    json: str | None = None
    """Also write the figures to this JSON file (and the table next to it as .md)."""

    def __post_init__(self) -> None:
        for field_name in ("lam_image_size", "steps", "rounds", "threads"):
            check_int(field_name, getattr(self, field_name))
        check_int("num_envs", self.num_envs, 0)
        if self.lam_width is not None:
            check_int("lam_width", self.lam_width)
        json_object("env_kwargs", self.env_kwargs)
        try:
            torch.device(self.device)
        except RuntimeError:
            raise ValueError(f"device must be a torch device such as cpu or cuda, got {self.device!r}") from None


def default_env_id() -> str:
    import latent_gym.envs  # noqa: F401  (registers the ids)
    from latent_gym.envs.aloha import ALOHA_TASKS
    from latent_gym.envs.franka import FRANKA_TASKS

    tasks = FRANKA_TASKS or ALOHA_TASKS
    if not tasks:
        raise SystemExit("no latent_gym task is registered yet: pass --env ID")
    return f"latent_gym/{tasks[0][0]}"


def default_mode() -> str:
    """What ``ScoreLatentActions(env, lam)`` does with no options, read from its options' defaults."""
    from latent_gym.wrappers._scoring import ScoreOptions

    options = ScoreOptions()
    if options.per_step:
        return "per step"
    return f"deferred, {'worker thread' if options.background else 'inline'}, batches of {options.batch_steps}"


def make_lam(directory: str | None, image_size: int, width: int | None, device: str):
    from latent_gym.lam import LAMConfig, build, load

    if directory:
        return load(directory, device=device).eval()
    return build(LAMConfig(image_size=image_size, width=width)).to(device).eval()


def timed_steps(env, steps: int, vector: bool, seed: int = 0, drain=None) -> tuple[float, float]:
    """Mean seconds per step over ``steps`` steps of random actions (resets not timed for a
    single env; a vector env autoresets inside its steps, as it would in training), ``drain()``
    (the scoring of what the steps left waiting) included, and the share of that drain."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(3):  # warm-up: renderer contexts, first LAM calls
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if not vector and (terminated or truncated):
            env.reset()
    total = 0.0
    for _ in range(steps):
        action = env.action_space.sample()
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        total += time.perf_counter() - start
        if not vector and (terminated or truncated):
            env.reset()
    drained = 0.0
    if drain is not None:
        start = time.perf_counter()
        drain()
        drained = time.perf_counter() - start
    return (total + drained) / steps, drained / steps


def lam_seconds_per_pair(lam, rounds: int, batch: int = LAM_BATCH) -> float:
    """Median seconds per pair of one batched IDM + FDM + gains call (score_transitions)."""
    import statistics

    from latent_gym.scoring import score_transitions

    rng = np.random.default_rng(0)
    size = int(lam.image_size)
    obs, following = (rng.integers(0, 256, (batch, size, size, 3), dtype=np.uint8) for _ in range(2))
    score_transitions(lam, obs, following)  # warm-up
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        score_transitions(lam, obs, following)
        times.append((time.perf_counter() - start) / batch)
    return statistics.median(times)


def measure(make_env, lam, steps: int, vector: bool, rounds: int) -> dict[str, float]:
    """Median seconds per step of each wrapper stack over ``rounds`` rounds; the stacks take
    turns within every round, so load from other processes hits them alike."""
    import statistics

    from latent_gym import wrappers
    from latent_gym.wrappers import vector as vector_wrappers

    kind = vector_wrappers if vector else wrappers
    AnnotateLatentActions, ScoreLatentActions = kind.AnnotateLatentActions, kind.ScoreLatentActions

    stacks = {
        "env": lambda env: env,
        "annotate": lambda env: AnnotateLatentActions(env, lam),
        "annotate+score per step": lambda env: ScoreLatentActions(AnnotateLatentActions(env, lam), lam, per_step=True),
        "annotate+score deferred inline": lambda env: ScoreLatentActions(AnnotateLatentActions(env, lam), lam, background=False),
        "annotate+score default": lambda env: ScoreLatentActions(AnnotateLatentActions(env, lam), lam),
    }
    samples: dict[str, list[float]] = {name: [] for name in (*stacks, "lam per pair")}
    for round_index in range(rounds):
        for name, wrap in stacks.items():
            env = wrap(make_env())
            drain = env.flush if isinstance(env, ScoreLatentActions) else None
            try:
                per_step, drained = timed_steps(env, steps, vector, seed=round_index, drain=drain)
            finally:
                env.close()
            samples[name].append(per_step)
            if drain is not None:
                samples.setdefault(f"{name}, final flush", []).append(drained)
        # The LAM alone takes its turn too, so the budget sees the same load as the stacks.
        samples["lam per pair"].append(lam_seconds_per_pair(lam, rounds=3))
    return {name: statistics.median(values) for name, values in samples.items()}


def main(args: Args) -> None:
    torch.set_num_threads(args.threads)
    env_id = args.env or default_env_id()
    env_kwargs = json_object("env_kwargs", args.env_kwargs)
    lam = make_lam(args.lam, args.lam_image_size, args.lam_width, args.device)

    def make_single():
        import latent_gym.envs  # noqa: F401

        return gym.make(env_id, **env_kwargs)

    rows = {"single env": measure(make_single, lam, args.steps, vector=False, rounds=args.rounds)}
    if args.num_envs:

        def make_vector():
            # spawn, not fork: a child forked after this process opened an EGL context hangs.
            return gym.vector.AsyncVectorEnv([make_single] * args.num_envs, context="spawn")

        rows[f"{args.num_envs} AsyncVectorEnv sub-envs"] = measure(
            make_vector, lam, max(args.steps // 4, 10), vector=True, rounds=args.rounds
        )

    default_lam = f"LAMConfig(image_size={args.lam_image_size}" + (f", width={args.lam_width})" if args.lam_width else ")")
    mode = default_mode()
    lines = [
        "# Wrapper overhead",
        "",
        provenance_line(),
        "",
        f"env {env_id} {env_kwargs}, LAM {args.lam or default_lam} "
        f"({sum(p.numel() for p in lam.parameters()) / 1e6:.2f} M parameters) on {args.device}, "
        f"torch threads {args.threads}, {os.cpu_count()} CPUs, medians of {args.rounds} alternating rounds",
        "",
        f"LAM alone: batched IDM + FDM + gains at batch {LAM_BATCH}, timed in each round beside the stacks. "
        f'Budget = {TARGET_RATIO} x (env step + LAM per pair x pairs per step). "default" is `ScoreLatentActions(env, lam)` '
        f"with no options: {mode}; the scoring stacks' timing includes a final `flush()` of what their steps left unscored.",
        "",
        f"| Setting (ms per step) | env | + annotate | + annotate + score per step | + annotate + score deferred inline "
        f"(`background=False`) | + annotate + score **default** ({mode}) | LAM alone per pair | budget | default within budget |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    figures = {}
    for name, times in rows.items():
        pairs = args.num_envs if name != "single env" else 1
        per_pair = times["lam per pair"]
        budget = TARGET_RATIO * (times["env"] + pairs * per_pair)
        # The budget judges the path users get without options, not the best one they could pick.
        within = times["annotate+score default"] <= budget
        figures[name] = {
            **{key: value * 1e3 for key, value in times.items()},
            "budget": budget * 1e3,
            "default_within_budget": within,
        }
        cells = " | ".join(
            f"{times[key] * 1e3:.2f}"
            for key in ("env", "annotate", "annotate+score per step", "annotate+score deferred inline", "annotate+score default")
        )
        lines.append(f"| {name} | {cells} | {per_pair * 1e3:.2f} | {budget * 1e3:.2f} | {'yes' if within else 'no'} |")
    flushes = "; ".join(
        f"{name}: inline {times['annotate+score deferred inline, final flush'] * 1e3:.2f}, "
        f"default {times['annotate+score default, final flush'] * 1e3:.2f}"
        for name, times in rows.items()
    )
    lines += ["", f"Of which the final flush, ms per step: {flushes}."]
    print("\n".join(lines))
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(
                {
                    "env": env_id,
                    "env_kwargs": env_kwargs,
                    "threads": args.threads,
                    "device": args.device,
                    "rounds": args.rounds,
                    "default_mode": mode,
                    "lam_parameters": sum(p.numel() for p in lam.parameters()),
                    "rows_ms": figures,
                },
                handle,
                indent=2,
            )
        markdown = os.path.splitext(args.json)[0] + ".md"
        with open(markdown, "w") as handle:
            handle.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("wrapper_overhead.py", lambda: main(parsed)))
