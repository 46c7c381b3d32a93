"""A PNG grid of the seven perturbation axes at levels 0..3 on one task (same seed in every cell).

    MUJOCO_GL=egl python benchmarks/perturbation_grid.py          # FrankaLiftCube-v0, seed 0
    python benchmarks/perturbation_grid.py --env latent_gym/AlohaTransferCube-v0 --seed 1 --size 160

Each row is an axis, each column a level (0 = unperturbed, the same image in every row); the
``language`` row prints the instruction each level gives instead of a changed image. Writes
``benchmarks/results/perturbation_grid.png`` (``--output`` to change it); the command that made
the figure is printed in its title strip.
"""

from __future__ import annotations

import os
import textwrap
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import latent_gym  # noqa: E402,F401  (registers the ids)
from latent_gym.config_checks import check_int  # noqa: E402
from latent_gym.envs.perturbations import AXES, MAX_LEVEL  # noqa: E402
from latent_gym.provenance import command_line  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "perturbation_grid.png"
LABEL_WIDTH = 96
TITLE_HEIGHT = 34
FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass
class Args:
    """A PNG grid of the seven perturbation axes at levels 0..3 on one task (same seed in every cell)."""

    env: str = "latent_gym/FrankaLiftCube-v0"
    """latent_gym task id."""
    seed: int = 0
    """Reset seed of every cell."""
    size: int = 160
    """Image side of each cell in pixels (at least 64, to leave room for the labels)."""
    output: Path = RESULTS
    """PNG file to write."""

    def __post_init__(self) -> None:
        check_int("size", self.size, 64)
        if self.env not in gym.registry:
            raise ValueError(f"env must be a registered id, got {self.env!r}")


def render_cell(env_id: str, axis: str, level: int, seed: int, size: int) -> tuple[np.ndarray, str]:
    """(first frame after ``reset(seed)``, instruction) of ``env_id`` with ``axis=level``."""
    env = gym.make(env_id, image_size=size, **{axis: level})
    try:
        obs, info = env.reset(seed=seed)
        return np.asarray(obs["pixels"]), info["instruction"]
    finally:
        env.close()


def _text(image: np.ndarray, text: str, origin: tuple[int, int], scale: float = 0.4, colour=(20, 20, 20)) -> None:
    cv2.putText(image, text, origin, FONT, scale, colour, 1, cv2.LINE_AA)


def text_tile(text: str, size: int) -> np.ndarray:
    """A light tile with ``text`` wrapped to fit (the language row)."""
    tile = np.full((size, size, 3), 235, np.uint8)
    chars = max(8, size // 7)
    for row, line in enumerate(textwrap.wrap(text, chars)[: size // 13]):
        _text(tile, line, (4, 14 + 13 * row), 0.33)
    return tile


def build_grid(env_id: str, seed: int, size: int, command: str) -> np.ndarray:
    gap = 2
    width = LABEL_WIDTH + (MAX_LEVEL + 1) * (size + gap)
    header = 18
    height = TITLE_HEIGHT + header + len(AXES) * (size + gap)
    grid = np.full((height, width, 3), 255, np.uint8)
    _text(grid, f"{env_id}, seed {seed}: perturbation axis (rows) x level 0..{MAX_LEVEL} (columns)", (4, 13), 0.4)
    _text(grid, command, (4, 28), 0.33, (90, 90, 90))
    for level in range(MAX_LEVEL + 1):
        _text(grid, f"level {level}", (LABEL_WIDTH + level * (size + gap) + size // 2 - 22, TITLE_HEIGHT + 13))
    for row, axis in enumerate(AXES):
        top = TITLE_HEIGHT + header + row * (size + gap)
        _text(grid, axis, (4, top + size // 2 + 4), 0.45)
        for level in range(MAX_LEVEL + 1):
            frame, instruction = render_cell(env_id, axis, level, seed, size)
            tile = text_tile(instruction, size) if axis == "language" else frame
            left = LABEL_WIDTH + level * (size + gap)
            grid[top : top + size, left : left + size] = tile
    return grid


def main(args: Args) -> int:
    command = command_line()
    grid = build_grid(args.env, args.seed, args.size, command)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.output), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {args.output}")
    print(f"wrote {args.output} ({grid.shape[1]}x{grid.shape[0]}) with `{command}`")
    return 0


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("perturbation_grid.py", lambda: main(parsed)))
