"""Pick-and-place tasks: lift a cube, place a block into a bowl, stack two blocks."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from latent_gym.envs.franka.base import FrankaTaskEnv, closeness, unit_clip
from latent_gym.envs.franka.controller import norm
from latent_gym.envs.franka.experts import GRASP_OFFSET, Waypoint, carry_and_release, pick_phases
from latent_gym.envs.franka.props import bowl, combine, cube
from latent_gym.envs.franka.scene import Props

CUBE_HALF = 0.02
BOWL_INNER_RADIUS = 0.065
BOWL_HEIGHT = 0.04
RED, GREEN, BLUE = (0.85, 0.15, 0.12, 1), (0.15, 0.65, 0.2, 1), (0.15, 0.35, 0.85, 1)
# Object placement region on the table (m, base frame) and yaw range (rad).
REGION_X, REGION_Y = (0.38, 0.62), (-0.18, 0.18)
MAX_YAW = np.pi / 4


class _PickTask(FrankaTaskEnv):
    """Shared sampling helpers of the pick-and-place tasks."""

    def _sample_positions(self, count: int, min_distance: float) -> list[np.ndarray]:
        """``count`` table positions at least ``min_distance`` apart (rejection sampling)."""
        positions: list[np.ndarray] = []
        while len(positions) < count:
            candidate = np.array([self.np_random.uniform(*REGION_X), self.np_random.uniform(*REGION_Y)])
            if all(np.linalg.norm(candidate - other) >= min_distance for other in positions):
                positions.append(candidate)
        return positions

    def _sample_yaw(self) -> float:
        return float(self.np_random.uniform(-MAX_YAW, MAX_YAW))

    def _reach_and_grasp_reward(self, body: str) -> float:
        """0..0.5: approach ``body`` with the tool, +0.25 while grasping it."""
        tool = self._tool_position()
        return 0.25 * closeness(norm(tool - self._body_xpos(body))) + 0.25 * self.grasping(body)


class FrankaLiftCubeEnv(_PickTask):
    """Lift the red cube at least ``LIFT_HEIGHT`` above the table."""

    instructions: ClassVar[tuple[str, ...]] = (
        "lift the red cube",
        "pick up the red cube",
        "raise the red block off the table",
        "grab the red cube and lift it up",
    )

    LIFT_HEIGHT = 0.06

    def _props(self) -> Props:
        return cube("cube", CUBE_HALF, RED)

    def _place_objects(self) -> None:
        (xy,) = self._sample_positions(1, 0.0)
        self.set_free_body("cube", (*xy, CUBE_HALF), self._sample_yaw())

    def lift(self) -> float:
        return float(self._body_xpos("cube")[2] - CUBE_HALF)

    def _is_success(self) -> bool:
        return self.lift() >= self.LIFT_HEIGHT

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        return self._reach_and_grasp_reward("cube") + 0.5 * unit_clip(self.lift() / self.LIFT_HEIGHT)

    def _task_info(self) -> dict[str, Any]:
        return {"lift": self.lift()}

    def expert_plan(self, phase: int) -> Waypoint | None:
        return pick_phases(self, "cube", phase)


class FrankaPlaceBlockEnv(_PickTask):
    """Put the red block into the blue bowl and let go of it."""

    instructions: ClassVar[tuple[str, ...]] = (
        "put the red block in the blue bowl",
        "place the red cube into the blue bowl",
        "drop the red block into the bowl",
        "move the red block into the blue bowl",
    )

    def _props(self) -> Props:
        return combine(cube("block", CUBE_HALF, RED), bowl("bowl", BOWL_INNER_RADIUS, BOWL_HEIGHT, BLUE))

    def _place_objects(self) -> None:
        block_xy, bowl_xy = self._sample_positions(2, 0.16)
        self.set_free_body("block", (*block_xy, CUBE_HALF), self._sample_yaw())
        self.model.body_pos[self.body_id("bowl")] = (*bowl_xy, 0.0)

    def block_in_bowl(self) -> bool:
        offset = self._body_xpos("block") - self._body_xpos("bowl")
        inside = norm(offset[:2]) < BOWL_INNER_RADIUS - 0.5 * CUBE_HALF
        return bool(inside and offset[2] < BOWL_HEIGHT)

    def _is_success(self) -> bool:
        return self.block_in_bowl() and not self.grasping("block")

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        distance = norm((self._body_xpos("block") - self._body_xpos("bowl"))[:2])
        return self._reach_and_grasp_reward("block") + 0.5 * closeness(distance, 5.0) * self.grasping("block")

    def expert_plan(self, phase: int) -> Waypoint | None:
        if phase <= 3:
            return pick_phases(self, "block", phase)
        return carry_and_release(self, phase, "block", self.body_position("bowl"), release_height=0.075)


class FrankaStackBlocksEnv(_PickTask):
    """Stack the red block on the green one and let go of it."""

    instructions: ClassVar[tuple[str, ...]] = (
        "stack the red block on the green block",
        "put the red cube on top of the green cube",
        "place the red block onto the green one",
        "pile the red block on the green block",
    )

    def _props(self) -> Props:
        return combine(cube("block", CUBE_HALF, RED), cube("base_block", CUBE_HALF * 1.25, GREEN, mass=0.2))

    def _place_objects(self) -> None:
        block_xy, base_xy = self._sample_positions(2, 0.12)
        self.set_free_body("block", (*block_xy, CUBE_HALF), self._sample_yaw())
        self.set_free_body("base_block", (*base_xy, CUBE_HALF * 1.25), self._sample_yaw())

    def stacked(self) -> bool:
        offset = self._body_xpos("block") - self._body_xpos("base_block")
        target_height = CUBE_HALF + CUBE_HALF * 1.25
        # The block's centre must lie over the base block's top face (half side 1.25 * CUBE_HALF).
        return bool(norm(offset[:2]) < 1.25 * CUBE_HALF and abs(offset[2] - target_height) < 0.01)

    def _is_success(self) -> bool:
        return self.stacked() and not self.grasping("block")

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        above = self._body_xpos("base_block") + (0, 0, 2.25 * CUBE_HALF)
        distance = norm(self._body_xpos("block") - above)
        return self._reach_and_grasp_reward("block") + 0.5 * closeness(distance, 5.0) * self.grasping("block")

    def expert_plan(self, phase: int) -> Waypoint | None:
        if phase <= 3:
            return pick_phases(self, "block", phase)
        base = self.body_position("base_block")
        # Release with the held block's bottom just above the base block's top face.
        release_height = base[2] + 1.25 * CUBE_HALF + CUBE_HALF + GRASP_OFFSET + 0.008
        return carry_and_release(self, phase, "block", base, release_height)
