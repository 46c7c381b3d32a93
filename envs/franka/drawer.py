"""Articulated-object tasks: open or close the drawer of a small cabinet, put a block in it, or both."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from latent_gym.envs.franka.base import FrankaTaskEnv, closeness, unit_clip
from latent_gym.envs.franka.controller import norm
from latent_gym.envs.franka.experts import (
    CLOSED,
    GRASP_OFFSET,
    OPEN,
    Waypoint,
    body_yaw,
    carry_and_release,
    fold_yaw,
    pick_phases,
    tool_position_and_yaw,
)
from latent_gym.envs.franka.pick_place import CUBE_HALF, MAX_YAW, RED, reach_and_grasp_reward
from latent_gym.envs.franka.props import CABINET_HALF, HANDLE_HEIGHT, HANDLE_STANDOFF, cabinet, combine, cube
from latent_gym.envs.franka.scene import Props

# Cabinet centre placement (m, base frame), left of the robot's centre line; the drawer front
# faces -y, so the drawer slides across the table in the front camera's view.
CABINET_X, CABINET_Y = (0.42, 0.58), (0.2, 0.26)


class _DrawerTask(FrankaTaskEnv):
    """A cabinet at a random spot on the table; subclasses choose the start and goal openings."""

    object_bodies: ClassVar[tuple[str, ...]] = ("cabinet",)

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

    def _object_state(self) -> np.ndarray:
        """The bodies' poses, then the handle (3), its offset from the tool (3) and the opening (1)."""
        handle = self.data.site_xpos[self._handle_site]
        return np.concatenate((super()._object_state(), handle, handle - self._tool_position(), (self.drawer_opening(),)))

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
        reach = self.reach_reward(self.handle_position())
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


DRAWER_WALL = 0.01
"""Wall thickness of the cabinet and drawer (props.cabinet)."""
DRAWER_FLOOR = -CABINET_HALF[2] + 2.5 * DRAWER_WALL
"""Height of the drawer floor's top face in the drawer frame (m)."""


class _BlockInDrawerTask(_DrawerTask):
    """A cabinet and a red block on the table in front of it; success = the block lies in the drawer."""

    BLOCK_X, BLOCK_Y = (0.36, 0.6), (-0.3, -0.22)
    """Block placement (m): in front of the cabinet, clear of the fully pulled-out drawer and handle."""
    CARRY_HEIGHT = 0.23
    """Tool height while carrying the block over the drawer front (its top is 15 cm high)."""
    CARRY_SPEED = 0.4
    """Cap (m/s) on carrying the block: turning it across the drawer at the action limit shakes it loose."""

    object_bodies: ClassVar[tuple[str, ...]] = ("cabinet", "block")

    def _props(self) -> Props:
        return combine(cabinet("cabinet"), cube("block", CUBE_HALF, RED))

    def _place_objects(self) -> None:
        super()._place_objects()
        block = (self.np_random.uniform(*self.BLOCK_X), self.np_random.uniform(*self.BLOCK_Y), CUBE_HALF)
        self.set_free_body("block", block, float(self.np_random.uniform(-MAX_YAW, MAX_YAW)))

    def block_in_drawer_frame(self) -> np.ndarray:
        """The block centre in the drawer's frame (x = -pull direction, z up, origin at the cabinet centre height)."""
        drawer = self.body_id("cabinet_drawer")
        rotation = self.data.xmat[drawer].reshape(3, 3)
        return rotation.T @ (self._body_xpos("block") - self.data.xpos[drawer])

    def block_in_drawer(self) -> bool:
        """The block's centre is between the drawer's walls and at most 1 cm above resting on its floor."""
        x, y, z = self.block_in_drawer_frame()
        hx, hy, _ = CABINET_HALF
        inside_x = -hx + 2 * DRAWER_WALL < x < hx - 2 * DRAWER_WALL
        inside_y = abs(y) < hy - 2 * DRAWER_WALL - CUBE_HALF
        return bool(inside_x and inside_y and z < DRAWER_FLOOR + CUBE_HALF + 0.01)

    def _is_success(self) -> bool:
        return self.block_in_drawer() and not self.grasping("block")

    def drop_point(self) -> np.ndarray:
        """World point over the middle of the drawer's uncovered part, at the height of its floor."""
        hx = CABINET_HALF[0]
        # Uncovered drawer-frame x runs from the front wall's inner face to where the cabinet's
        # top panel starts (which moves back as the drawer comes out).
        front, covered = -hx + 2 * DRAWER_WALL, self.drawer_opening() - hx
        middle = 0.5 * (front + min(covered, hx - 2 * DRAWER_WALL))
        drawer = self.body_id("cabinet_drawer")
        return self.data.xpos[drawer] + self.data.xmat[drawer].reshape(3, 3) @ np.array([middle, 0.0, DRAWER_FLOOR])

    def _place_block_reward(self) -> float:
        """0..1 for reaching, grasping and carrying the block towards the drawer."""
        distance = norm(self._body_xpos("block") - self.drop_point())
        return reach_and_grasp_reward(self, "block") + 0.5 * closeness(distance, 5.0) * self.grasping("block")

    def _place_block_phases(self, phase: int) -> Waypoint | None:
        """Phases 0-7 from an open drawer: pick the block, carry it over the drawer front, drop it in.

        The block is grasped and carried with the fingers closing across the drawer (along the
        drawer front): the hand is long in that direction and would not fit into the gap otherwise.
        """
        if phase <= 3:
            return pick_phases(self, "block", phase, lift_height=self.CARRY_HEIGHT, yaw_offset=self._across_offset())
        pull = self.pull_direction()
        across = float(np.arctan2(pull[1], pull[0]))
        _, tool_yaw = tool_position_and_yaw(self)
        if abs((tool_yaw - across + np.pi) % (2 * np.pi) - np.pi) > np.pi / 2:
            across += np.pi  # the fingers are interchangeable: turn the hand the shorter way
        # Release with the block's bottom 1 cm above the drawer floor.
        release_height = self.drop_point()[2] + CUBE_HALF + GRASP_OFFSET + 0.01
        return carry_and_release(
            self,
            phase,
            "block",
            self.drop_point(),
            release_height,
            cruise_height=self.CARRY_HEIGHT,
            yaw=across,
            max_speed=self.CARRY_SPEED,
        )

    def _across_offset(self) -> float:
        """Yaw added to the block's folded yaw so that the grasp is the one nearest to closing across the drawer."""
        pull = self.pull_direction()
        across = float(np.arctan2(pull[1], pull[0]))  # fingers along the pull at yaw(pull)+90: across at yaw(pull)
        block = body_yaw(self, "block")
        # Of the cube's four equivalent grasps (every 90 deg), the one closest to ``across`` (mod 180).
        return float(np.round((fold_yaw(across - block)) / (np.pi / 2)) * (np.pi / 2))


class FrankaPlaceBlockInDrawerEnv(_BlockInDrawerTask):
    """Put the red block into the open drawer and let go of it."""

    instructions: ClassVar[tuple[str, ...]] = (
        "put the red block in the open drawer",
        "place the red cube inside the drawer",
        "drop the red block into the drawer",
        "move the red block into the open drawer",
    )
    START_OPENING = (0.13, 0.15)

    def _initial_opening(self) -> float:
        return float(self.np_random.uniform(*self.START_OPENING))

    def _reward(self) -> float:
        return 1.0 if self._is_success() else self._place_block_reward()

    def _task_info(self) -> dict[str, Any]:
        return {"drawer_opening": self.drawer_opening(), "block_in_drawer": self.block_in_drawer()}

    def expert_plan(self, phase: int) -> Waypoint | None:
        return self._place_block_phases(phase)


class FrankaOpenDrawerPlaceBlockEnv(_BlockInDrawerTask):
    """Two steps (LIBERO-Long style): open the closed drawer, then put the red block into it."""

    instructions: ClassVar[tuple[str, ...]] = (
        "open the drawer and put the red block inside it",
        "pull the drawer open, then place the red cube in it",
        "open the drawer, then drop the red block into the drawer",
        "first open the cabinet drawer, then put the red block in",
    )
    long_horizon: ClassVar[bool] = True
    OPEN_DISTANCE = 0.12
    """Opening (m) the first step must reach; the block needs room to go in."""

    def _initial_opening(self) -> float:
        return float(self.np_random.uniform(0.0, 0.02))

    def _reward(self) -> float:
        """0..0.5 for the first step (reach the handle, open), 0.5..1 for the second (place the block)."""
        if self._is_success():
            return 1.0
        opened = unit_clip(self.drawer_opening() / self.OPEN_DISTANCE)
        if opened < 1.0:
            reach = closeness(norm(self._tool_position() - self.handle_position()))
            return 0.25 * reach + 0.25 * opened
        return 0.5 + 0.5 * self._place_block_reward()

    def _task_info(self) -> dict[str, Any]:
        return {
            "drawer_opening": self.drawer_opening(),
            "drawer_open": self.drawer_opening() >= self.OPEN_DISTANCE,
            "block_in_drawer": self.block_in_drawer(),
        }

    def expert_plan(self, phase: int) -> Waypoint | None:
        """Phases 0-3 open the drawer, 4-5 let go of the handle and back up, 6-13 place the block."""
        if phase <= 3:
            return self._open_phases(phase, opening=0.145)
        tool, _ = self.tool_pose()
        pull = self.pull_direction()
        across = fold_yaw(float(np.arctan2(pull[1], pull[0])) + np.pi / 2)
        if phase == 4:
            return Waypoint(tool, across, OPEN, tolerance=0.02, settle_steps=3)
        if phase == 5:
            return Waypoint(np.array([tool[0], tool[1], self.CARRY_HEIGHT]), across, OPEN, tolerance=0.02)
        return self._place_block_phases(phase - 6)
