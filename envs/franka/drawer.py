"""Articulated-object tasks: open or close the drawer of a small cabinet."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from latent_gym.envs.franka.base import FrankaTaskEnv, closeness, unit_clip
from latent_gym.envs.franka.controller import norm
from latent_gym.envs.franka.experts import CLOSED, OPEN, Waypoint, fold_yaw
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

    def _open_phases(self, phase: int, opening: float = 0.14) -> Waypoint | None:
        """Phases 0-3: pinch the handle bar from above and pull it out to ``opening`` (m past closed)."""
        pull = self.pull_direction()
        across = fold_yaw(float(np.arctan2(pull[1], pull[0])) + np.pi / 2)  # fingers close along the pull
        if phase <= 1:
            # Offset along the pull so the rear finger clears the drawer face.
            handle = self.handle_position() + 0.006 * pull
            if phase == 0:
                return Waypoint(handle + (0, 0, 0.08), across, OPEN, tolerance=0.012)
            return Waypoint(handle, across, OPEN, tolerance=0.006, contact=True)
        if phase == 2:
            return Waypoint(self.tool_pose()[0], across, CLOSED, tolerance=0.02, settle_steps=3)
        if phase == 3:  # a fixed target (the handle itself moves with the drawer)
            return Waypoint(self.closed_handle_position() + opening * pull, across, CLOSED, tolerance=0.01, contact=True)
        return None


class FrankaOpenDrawerEnv(_DrawerTask):
    """Pull the drawer out by at least ``OPEN_DISTANCE``."""

    instructions: ClassVar[tuple[str, ...]] = (
        "open the drawer",
        "pull the drawer open",
        "slide the drawer out by its handle",
        "open the cabinet drawer",
    )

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

    def expert_plan(self, phase: int) -> Waypoint | None:
        return self._open_phases(phase)  # pulls past OPEN_DISTANCE


class FrankaCloseDrawerEnv(_DrawerTask):
    """Push the half-open drawer shut (opening at most ``CLOSED_DISTANCE``)."""

    instructions: ClassVar[tuple[str, ...]] = (
        "close the drawer",
        "push the drawer shut",
        "slide the open drawer closed",
        "shut the cabinet drawer",
    )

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

    def expert_plan(self, phase: int) -> Waypoint | None:
        """Lower the closed gripper in front of the handle bar and push the drawer shut."""
        pull = self.pull_direction()
        clearance = 0.03 * pull  # bar radius + finger half thickness + margin
        if phase <= 1:
            in_front = self.handle_position() + clearance
            if phase == 0:
                return Waypoint(in_front + (0, 0, 0.08), 0.0, CLOSED, tolerance=0.015)
            return Waypoint(in_front, 0.0, CLOSED, tolerance=0.008, contact=True)
        if phase == 2:  # aim a little past the closed position so the push ends against the stop
            target = self.closed_handle_position() + clearance - 0.015 * pull
            return Waypoint(target, 0.0, CLOSED, tolerance=0.01, contact=True)
        return None
