"""Running predicted action chunks, one action per env step, for a batch of envs.

``open-loop`` executes the first ``steps`` actions of a chunk and then asks for a new one;
``ensemble`` asks for a chunk every step and averages, for the current step, every still-valid
chunk's action with weights exp(-decay * i), i = 0 for the oldest (ACT's temporal ensembling).
"""

from __future__ import annotations

import numpy as np


class ChunkExecutor:
    """Per-env action queues. Call :meth:`needs` for the envs that want a chunk, :meth:`push`
    their chunks, then :meth:`pop` one action for every env."""

    def __init__(self, mode: str, steps: int, decay: float):
        self.mode, self.steps, self.decay = mode, steps, decay
        self.pending: list[list[tuple[np.ndarray, int]]] = []

    def resize(self, num_envs: int) -> None:
        """Track ``num_envs`` envs (a different count clears every queue)."""
        if len(self.pending) != num_envs:
            self.pending = [[] for _ in range(num_envs)]

    def clear(self, envs=None) -> None:
        """Forget the queued actions of ``envs`` (all when None): their episodes restart."""
        for index in range(len(self.pending)) if envs is None else envs:
            self.pending[int(index)] = []

    def needs(self) -> list[int]:
        """Envs that need a new chunk before this step."""
        if self.mode == "ensemble":
            return list(range(len(self.pending)))
        return [i for i, queue in enumerate(self.pending) if not queue]

    def push(self, envs: list[int], chunks: np.ndarray) -> None:
        """New chunks (len(envs), chunk, d_a) for ``envs``, starting at this step."""
        for index, chunk in zip(envs, chunks):
            if self.mode == "ensemble":
                self.pending[index].append((chunk, 0))
            else:
                self.pending[index] = [(chunk[: self.steps], 0)]

    def pop(self) -> np.ndarray:
        """This step's action of every env (num_envs, d_a); advances every queue by one step."""
        actions = []
        for index, queue in enumerate(self.pending):
            if not queue:
                raise RuntimeError(f"env {index} has no queued action: push a chunk for it first")
            if self.mode == "ensemble":
                weights = np.exp(-self.decay * np.arange(len(queue)))
                values = np.stack([chunk[age] for chunk, age in queue])
                actions.append((weights[:, None] * values).sum(0) / weights.sum())
                self.pending[index] = [(chunk, age + 1) for chunk, age in queue if age + 1 < len(chunk)]
            else:
                chunk, age = queue[0]
                actions.append(chunk[age])
                self.pending[index] = [(chunk, age + 1)] if age + 1 < len(chunk) else []
        return np.stack(actions).astype(np.float32)
