"""Env steps per second of every latent_gym task, against metaworld and gym-aloha, and against
a bare MuJoCo loop of the same scene (to report the env's own overhead).

    MUJOCO_GL=egl python benchmarks/env_throughput.py                 # all ids, 64/128/224 px
    python benchmarks/env_throughput.py --ids latent_gym/FrankaLiftCube-v0 --sizes 128 --steps 100

For each latent_gym id (every registered ``latent_gym/`` id except the ``latent_gym/Latent-``
wrappers) and image size it times, in one process with random actions:
  * env:  ``env.step`` with pixel observations from the default camera;
  * bare: ``mj_step(model, data, nstep=n_substeps)`` + one ``mujoco.Renderer`` render of the same
    model, camera and size, replaying the env's actuator commands from the same start state --
    the floor an env on this scene can reach;
  * overhead = env time per step / bare time per step - 1 (the loops alternate in blocks of 10
    steps so that load from other processes affects both alike).
Peers at the same size: metaworld ``pick-place-v3`` (step + render) and gym-aloha
``AlohaTransferCube-v0`` (pixel observations). Perturbed settings are timed the same way at
``--perturbed-size``: every entry of each ``--suites`` suite (default ``aloha-8-hard``: clutter,
lights and textured background) and every perturbation axis at level 3 on ``--axes-env``. Prints
Markdown tables and writes them to ``benchmarks/results/env_throughput.md``.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import latent_gym  # noqa: E402,F401  (registers the ids)
from latent_gym.config_checks import check_int  # noqa: E402
from latent_gym.envs.perturbations import AXES, MAX_LEVEL  # noqa: E402
from latent_gym.latent_envs import task_ids  # noqa: E402  (suites added later show up without editing this)
from latent_gym.provenance import command_line  # noqa: E402
from latent_gym.suites import get_suite, list_suites  # noqa: E402

METAWORLD = "metaworld pick-place-v3"
ALOHA = "gym_aloha AlohaTransferCube-v0"
RESULTS = Path(__file__).parent / "results" / "env_throughput.md"


@dataclass
class Args:
    """Env steps per second of every latent_gym task, against metaworld, gym-aloha and a bare MuJoCo loop."""

    ids: tuple[str, ...] = ()
    """latent_gym ids to time (none given: every registered task id)."""
    sizes: tuple[int, ...] = (64, 128, 224)
    """Square image sizes in pixels."""
    steps: int = 200
    """Timed env steps per measurement (at least 10: one block of the alternating loops)."""
    peer_steps: int | None = None
    """Timed steps for the peers (None: --steps)."""
    peers: bool = True
    """Time metaworld and gym-aloha (--no-peers skips them)."""
    suites: tuple[str, ...] = ("aloha-8-hard",)
    """Perturbed suites to time, one env per distinct entry (names of latent_gym.suites.list_suites())."""
    axes_env: str = "latent_gym/FrankaLiftCube-v0"
    """Task timed under every perturbation axis at level 3 ('' to skip)."""
    perturbed_size: int = 128
    """Image size of the perturbed timings."""
    output: Path = RESULTS
    """Markdown file for the tables."""

    def __post_init__(self) -> None:
        check_int("steps", self.steps, 10)
        check_int("perturbed_size", self.perturbed_size, 16)
        if self.peer_steps is not None:
            check_int("peer_steps", self.peer_steps)
        if not self.sizes or any(size < 16 for size in self.sizes):
            raise ValueError(f"sizes must be one or more ints >= 16, got {self.sizes!r}")
        unknown = [i for i in (*self.ids, *([self.axes_env] if self.axes_env else [])) if i not in gym.registry]
        if unknown:
            raise ValueError(f"unknown env ids {unknown!r}; registered latent_gym ids: {task_ids()}")
        unknown = [name for name in self.suites if name not in list_suites()]
        if unknown:
            raise ValueError(f"suites must be names of {list_suites()}, got {unknown!r}")


def _timed(steps: int, step: Callable[[int], None]) -> float:
    start = time.perf_counter()
    for index in range(steps):
        step(index)
    return steps / (time.perf_counter() - start)


def _random_stepper(env: gym.Env, seed: int = 0, render: bool = False) -> Callable[[int], None]:
    env.reset(seed=seed)
    env.action_space.seed(seed)

    def step(_index: int):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if render:
            env.render()
        if terminated or truncated:
            env.reset()

    return step


def time_latent_gym(env_id: str, size: int, steps: int, block: int = 10, **kwargs) -> tuple[float, float]:
    """(env steps/s, bare MuJoCo steps/s) for one id at one image size.

    The two loops alternate in short blocks, so load from other processes hits both alike. Each
    bare block replays the actuator commands of the env block before it from the same start
    state: both simulate the same motion (MuJoCo is deterministic), and the replay ends in the
    state the env block reached.
    """
    env = gym.make(env_id, image_size=size, **kwargs)
    try:
        base = env.unwrapped
        model, data, camera = base.model, base.data, base.camera_config.names[0]
        env.reset(seed=0)
        env.action_space.seed(0)
        actions = [env.action_space.sample() for _ in range(steps)]
        for action in actions[:5]:  # warm up the renderer and caches
            env.step(action)
        kind = mujoco.mjtState.mjSTATE_INTEGRATION
        block_start = np.empty(mujoco.mj_stateSize(model, kind))
        commands = np.empty((block, model.nu))
        renderer = mujoco.Renderer(model, height=size, width=size)
        env_seconds = bare_seconds = 0.0
        try:
            for first in range(0, steps - block + 1, block):
                mujoco.mj_getState(model, data, block_start, kind)
                start = time.perf_counter()
                for index in range(block):
                    _, _, terminated, truncated, _ = env.step(actions[first + index])
                    commands[index] = data.ctrl
                    if terminated or truncated:
                        env.reset()
                env_seconds += time.perf_counter() - start
                mujoco.mj_setState(model, data, block_start, kind)
                start = time.perf_counter()
                for index in range(block):
                    data.ctrl[:] = commands[index]
                    mujoco.mj_step(model, data, nstep=base.n_substeps)
                    renderer.update_scene(data, camera=camera)
                    renderer.render()
                bare_seconds += time.perf_counter() - start
        finally:
            renderer.close()
    finally:
        env.close()
    timed = (steps // block) * block
    return timed / env_seconds, timed / bare_seconds


def time_metaworld(size: int, steps: int) -> float:
    import metaworld  # noqa: F401  (registers Meta-World/*)

    env = gym.make("Meta-World/MT1", env_name="pick-place-v3", render_mode="rgb_array", width=size, height=size)
    try:
        step = _random_stepper(env, render=True)
        _timed(2, step)  # warm-up
        return _timed(steps, step)
    finally:
        env.close()


def time_aloha(size: int, steps: int) -> float:
    import gym_aloha  # noqa: F401  (registers gym_aloha/*)

    env = gym.make("gym_aloha/AlohaTransferCube-v0", obs_type="pixels", observation_width=size, observation_height=size)
    try:
        step = _random_stepper(env)
        _timed(2, step)  # warm-up
        return _timed(steps, step)
    finally:
        env.close()


PEER_TIMERS = {METAWORLD: time_metaworld, ALOHA: time_aloha}


def time_peer_in_subprocess(name: str, size: int, steps: int) -> float:
    """Time a peer in a fresh (spawned) process: gym-aloha's dm_control EGL context and our
    mujoco.Renderer disturb each other (black frames, skewed rates) when they share one."""
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(PEER_TIMERS[name], size, steps).result()


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = [_row(header), "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join(lines + [_row(row) for row in rows])


def main(args: Args) -> int:
    ids = list(args.ids) or task_ids()
    peer_steps = args.peer_steps or args.steps

    # Perturbed settings: (row label, env id, kwargs), timed at --perturbed-size.
    perturbed: list[tuple[str, str, dict]] = []
    for suite_name in args.suites:
        suite = get_suite(suite_name)
        seen = set()
        for entry in suite.entries:
            if (entry.env_id, entry.label) not in seen:  # one timing per distinct setting
                seen.add((entry.env_id, entry.label))
                perturbed.append((f"{suite_name}: {entry.env_id} ({entry.label})", entry.env_id, dict(entry.kwargs)))
    if args.axes_env:
        perturbed += [(f"{args.axes_env} {axis}={MAX_LEVEL}", args.axes_env, {axis: MAX_LEVEL}) for axis in AXES]
    sizes_needed = sorted(set(args.sizes) | ({args.perturbed_size} if perturbed else set()))

    jobs: list[tuple[str, int]] = [(i, s) for i in ids for s in args.sizes]
    if args.peers:
        jobs += [(peer, s) for peer in (METAWORLD, ALOHA) for s in sizes_needed]
    jobs += [(label, args.perturbed_size) for label, _, _ in perturbed]
    settings = {label: (env_id, kwargs) for label, env_id, kwargs in perturbed}
    env_rate: dict[tuple[str, int], float] = {}
    bare_rate: dict[tuple[str, int], float] = {}
    for name, size in tqdm(jobs, desc="timing", unit="run"):
        if name in PEER_TIMERS:
            env_rate[name, size] = time_peer_in_subprocess(name, size, peer_steps)
        elif name in settings:
            env_id, kwargs = settings[name]
            env_rate[name, size], bare_rate[name, size] = time_latent_gym(env_id, size, args.steps, **kwargs)
        else:
            env_rate[name, size], bare_rate[name, size] = time_latent_gym(name, size, args.steps)

    names = ids + ([METAWORLD, ALOHA] if args.peers else [])
    sizes = args.sizes
    speed = _table(
        ["env (steps/s, 1 process, pixels)"] + [f"{s}x{s}" for s in sizes],
        [[n] + [f"{env_rate[n, s]:.1f}" for s in sizes] for n in names],
    )
    overhead_rows = []
    for n in ids:
        cells = []
        for s in sizes:
            overhead = 100.0 * (bare_rate[n, s] / env_rate[n, s] - 1.0)
            cells.append(f"{env_rate[n, s]:.0f} / {bare_rate[n, s]:.0f} ({overhead:+.1f}%)")
        overhead_rows.append([n] + cells)
    overhead = _table(["env / bare MuJoCo steps/s (overhead)"] + [f"{s}x{s}" for s in sizes], overhead_rows)
    parts = [
        f"Random actions; {args.steps} timed steps per latent_gym cell (env and bare loop alternate in "
        f"blocks of 10 steps); peers: {peer_steps} steps.",
        speed,
        overhead,
    ]
    if args.peers:
        ratio_rows = [[n] + [f"{env_rate[n, s] / env_rate[METAWORLD, s]:.1f}x" for s in sizes] for n in ids]
        parts.append(_table(["speed-up over metaworld pick-place-v3"] + [f"{s}x{s}" for s in sizes], ratio_rows))
        aloha_ids = [n for n in ids if "/Aloha" in n]
        if aloha_ids:
            rows = [[n] + [f"{env_rate[n, s] / env_rate[ALOHA, s]:.1f}x" for s in sizes] for n in aloha_ids]
            parts.append(_table(["speed-up over gym-aloha AlohaTransferCube-v0"] + [f"{s}x{s}" for s in sizes], rows))
    if perturbed:
        size = args.perturbed_size
        header = [f"perturbed (steps/s at {size}x{size})", "env", "bare MuJoCo (same scene)"]
        if args.peers:
            header.append("vs metaworld pick-place-v3")
        rows = []
        for label, _, _ in perturbed:
            row = [label, f"{env_rate[label, size]:.1f}", f"{bare_rate[label, size]:.1f}"]
            if args.peers:
                row.append(f"{env_rate[label, size] / env_rate[METAWORLD, size]:.1f}x")
            rows.append(row)
        parts.append(_table(header, rows))
        if args.peers:
            worst = min(env_rate[label, size] / env_rate[METAWORLD, size] for label, _, _ in perturbed)
            parts.append(f"Slowest perturbed setting: {worst:.1f}x metaworld pick-place-v3 at {size}x{size} (target >= 15x).")
    if args.peers and 128 in args.sizes:
        worst = min(env_rate[n, 128] / env_rate[METAWORLD, 128] for n in ids)
        parts.append(f"Slowest task: {worst:.1f}x metaworld pick-place-v3 at 128x128 (target >= 15x).")
    report = "\n\n".join(parts) + "\n"
    print(report)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(f"# Env throughput\n\n`{command_line()}`\n\n{report}")
    return 0


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("env_throughput.py", lambda: main(parsed)))
