"""Articulated-object tasks: open or close the drawer of a small cabinet."""

from __future__ import annotations

from typing import Any

import numpy as np

from latent_gym.envs.franka.base import FrankaTaskEnv, closeness, unit_clip
from latent_gym.envs.franka.controller import norm
from latent_gym.envs.franka.props import CABINET_HALF, HANDLE_HEIGHT, HANDLE_STANDOFF, cabinet
from latent_gym.envs.franka.scene import Props

# Cabinet centre placement (m, base frame), left of the robot's centre line; the drawer front
# faces -y, so the drawer slides across the table in the front camera's view.
CABINET_X, CABINET_Y = (0.42, 0.58), (0.2, 0.26)



class _DrawerTask(FrankaTaskEnv):
    """A cabinet at a random spot on the table; subclasses choose the start and goal openings."""

    def _props(self) -> Props:
        return cabinet("cabinet")

    def _build_model(self, high_quality_render: bool):
        model = super()._build_model(high_quality_render)
        self._slide_qpos = model.joint("cabinet_drawer_slide").qposadr[0]
        # Looked up once: reward, success and info read it every step.
        self._handle_site = model.site("cabinet_handle_site").id
        return model

    def drawer_opening(self) -> float:
        """How far the drawer is pulled out, in metres (0 = closed)."""
        return float(self.data.qpos[self._slide_qpos])

    def pull_direction(self) -> np.ndarray:
        """Unit vector (base frame) along which the drawer opens."""
        return -self.data.xmat[self.body_id("cabinet")].reshape(3, 3)[:, 0]

    def closed_handle_position(self) -> np.ndarray:
        """Where the handle centre is when the drawer is shut (fixed once the cabinet is placed)."""
        centre = self.data.xpos[self.body_id("cabinet")]
        position = centre + (CABINET_HALF[0] + HANDLE_STANDOFF) * self.pull_direction()
        return np.array([position[0], position[1], HANDLE_HEIGHT])

    def handle_position(self) -> np.ndarray:
        return self.data.site_xpos[self._handle_site].copy()

    def _place_objects(self) -> None:
        self.model.body_pos[self.body_id("cabinet")] = (
            self.np_random.uniform(*CABINET_X),
            self.np_random.uniform(*CABINET_Y),
            CABINET_HALF[2],
        )
        self.data.qpos[self._slide_qpos] = self._initial_opening()

    def _initial_opening(self) -> float:
        raise NotImplementedError

    def _task_info(self) -> dict[str, Any]:
        return {"drawer_opening": self.drawer_opening()}


class FrankaOpenDrawer(_DrawerTask):
    """Pull the drawer out by at least ``OPEN_DISTANCE``."""

    OPEN_DISTANCE = 0.10

    def _initial_opening(self) -> float:
        return float(self.np_random.uniform(0.0, 0.02))

    def _is_success(self) -> bool:
        return self.drawer_opening() >= self.OPEN_DISTANCE

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        tool = self._tool_position()
        reach = closeness(norm(tool - self.handle_position()))
        return 0.5 * reach + 0.5 * unit_clip(self.drawer_opening() / self.OPEN_DISTANCE)


class FrankaCloseDrawer(_DrawerTask):
    """Push the half-open drawer shut (opening at most ``CLOSED_DISTANCE``)."""

    CLOSED_DISTANCE = 0.01
    START_OPENING = (0.10, 0.15)

    def _initial_opening(self) -> float:
        return float(self.np_random.uniform(*self.START_OPENING))

    def _is_success(self) -> bool:
        return self.drawer_opening() <= self.CLOSED_DISTANCE

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        tool = self._tool_position()
        reach = closeness(norm(tool - self.handle_position()))
        closed = 1.0 - self.drawer_opening() / self.START_OPENING[1]
        return 0.5 * reach + 0.5 * unit_clip(closed)
