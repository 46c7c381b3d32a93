"""Pick-and-place tasks: lift a cube, place a block into a bowl, stack two blocks, stack two bowls."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from latent_gym.envs.franka.base import FrankaTaskEnv, closeness, unit_clip
from latent_gym.envs.franka.controller import norm
from latent_gym.envs.franka.experts import (
    GRASP_OFFSET,
    OPEN,
    Waypoint,
    body_yaw,
    carry_and_release,
    close_and_lift,
    fold_yaw,
    pick_phases,
    tool_position_and_yaw,
)
from latent_gym.envs.franka.props import bowl, combine, cube, free_bowl
from latent_gym.envs.franka.scene import Props

CUBE_HALF = 0.02
BOWL_INNER_RADIUS = 0.065
BOWL_HEIGHT = 0.04
RED, GREEN, BLUE = (0.85, 0.15, 0.12, 1), (0.15, 0.65, 0.2, 1), (0.15, 0.35, 0.85, 1)
YELLOW = (0.92, 0.75, 0.15, 1)
# Object placement region on the table (m, base frame) and yaw range (rad).
REGION_X, REGION_Y = (0.38, 0.62), (-0.18, 0.18)
MAX_YAW = np.pi / 4


def reach_and_grasp_reward(env: FrankaTaskEnv, body: str) -> float:
    """0..0.5: approach ``body`` with the tool pointing down (``env.reach_reward``), +0.25 while grasping it."""
    return 0.25 * env.reach_reward(env._body_xpos(body)) + 0.25 * env.grasping(body)


def square_alignment(env: FrankaTaskEnv, body: str) -> float:
    """1 with the fingers square to a face of the cube-like ``body`` (as the expert grasps it), 0 at 45 degrees.

    A parallel gripper closed across a cube's corners holds it only weakly: lifts slip out of it.
    """
    _, tool_yaw = tool_position_and_yaw(env)
    offset = (tool_yaw - body_yaw(env, body) + np.pi / 4) % (np.pi / 2) - np.pi / 4  # in [-45, 45) degrees
    return float(np.cos(2 * offset))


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
        return reach_and_grasp_reward(self, body)


class FrankaLiftCubeEnv(_PickTask):
    """Lift the red cube at least ``LIFT_HEIGHT`` above the table."""

    instructions: ClassVar[tuple[str, ...]] = (
        "lift the red cube",
        "pick up the red cube",
        "raise the red block off the table",
        "grab the red cube and lift it up",
    )

    LIFT_HEIGHT = 0.06
    SEAT_MARGIN = 0.005
    """Metres the cube's centre may sit above the tool's (towards the hand) in a held grasp."""
    PAD_HALF_LENGTH = 0.02
    """Half the finger pads' length (m): a held cube's centre lies at most this far below the tool."""
    object_bodies: ClassVar[tuple[str, ...]] = ("cube",)

    def _props(self) -> Props:
        return cube("cube", CUBE_HALF, RED)

    def _place_objects(self) -> None:
        (xy,) = self._sample_positions(1, 0.0)
        self.set_free_body("cube", (*xy, CUBE_HALF), self._sample_yaw())

    def lift(self) -> float:
        return float(self._body_xpos("cube")[2] - CUBE_HALF)

    def _is_success(self) -> bool:
        # Held, not just high: a cube knocked or squeezed out of the fingers can fly above LIFT_HEIGHT.
        return self.lift() >= self.LIFT_HEIGHT and self.grasping("cube")

    def held(self) -> bool:
        """Grasped between the pads, as the scripted expert holds it: both pads on the cube and
        squeezing it (:meth:`squeezing`), the cube keeping them at least 90% of its width apart, and
        its centre from ``SEAT_MARGIN`` above to ``PAD_HALF_LENGTH`` below the tool along the fingers.

        PPO's other grasps lose the cube when the hand lifts, and a grasp term that paid for them
        let it settle there: fingertips pinching the cube's top edges (its centre 2.5-4 cm below
        the tool, pads closed to 1-3.5 cm), fingers pressed into the table that squeeze the cube
        about 1 cm up out of their grip (it rose 2.6 cm with the hand on the table), or pads that
        rest on the cube while the gripper command flickers around open.
        """
        if not self.grasping("cube") or not self.squeezing() or self.gripper_opening() < 0.9 * 2 * CUBE_HALF:
            return False
        position, rotation = self.tool_pose()
        along_fingers = float(rotation[:, 2] @ (self._body_xpos("cube") - position))  # tool z points down the fingers
        return -self.SEAT_MARGIN <= along_fingers <= self.PAD_HALF_LENGTH

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        held = self.held()
        square = 0.5 + 0.5 * square_alignment(self, "cube")  # the reach term, halved at 45 degrees
        return 0.25 * self.reach_reward(self._body_xpos("cube")) * square + held * (
            0.25 + 0.5 * unit_clip(self.lift() / self.LIFT_HEIGHT)
        )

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
    object_bodies: ClassVar[tuple[str, ...]] = ("block", "bowl")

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
    object_bodies: ClassVar[tuple[str, ...]] = ("block", "base_block")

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


class FrankaStackBowlsEnv(_PickTask):
    """Pick the small yellow bowl up by its rim and put it into the big blue bowl."""

    instructions: ClassVar[tuple[str, ...]] = (
        "stack the yellow bowl in the blue bowl",
        "put the small yellow bowl into the big blue bowl",
        "place the yellow bowl inside the blue one",
        "nest the yellow bowl in the blue bowl",
    )
    object_bodies: ClassVar[tuple[str, ...]] = ("small_bowl", "big_bowl")
    BIG_RADIUS, BIG_HEIGHT = 0.075, 0.045
    SMALL_RADIUS, SMALL_HEIGHT, SMALL_WALLS = 0.04, 0.04, 10
    RIM_DEPTH = 0.014
    """How far below the small bowl's rim the tool centre grasps its wall."""
    CARRY_SPEED = 0.2
    """Cap (m/s) on moving the held bowl: a one-sided rim grasp slips when jerked at the action limit."""
    NESTED_HEIGHT = 0.02
    """The small bowl's bottom must be below this height (m): resting in the big bowl, not on its rim."""

    def __init__(self, **kwargs):
        self._geoms_of: dict[str, frozenset[int]] = {}
        super().__init__(**kwargs)

    def _props(self) -> Props:
        return combine(
            free_bowl("small_bowl", self.SMALL_RADIUS, self.SMALL_HEIGHT, YELLOW, walls=self.SMALL_WALLS),
            bowl("big_bowl", self.BIG_RADIUS, self.BIG_HEIGHT, BLUE),
        )

    def _place_objects(self) -> None:
        small_xy, big_xy = self._sample_positions(2, 0.2)
        self.set_free_body("small_bowl", (*small_xy, 0.0), float(self.np_random.uniform(0, 2 * np.pi)))
        self.model.body_pos[self.body_id("big_bowl")] = (*big_xy, 0.0)

    def nested(self) -> bool:
        offset = self._body_xpos("small_bowl") - self._body_xpos("big_bowl")
        return bool(norm(offset[:2]) < 0.03 and self._body_xpos("small_bowl")[2] < self.NESTED_HEIGHT)

    def _is_success(self) -> bool:
        return self.nested() and not self.grasping("small_bowl")

    def grasping(self, body_name: str) -> bool:
        """Both pads touch ``body_name``, or one does while the fingers stand open by about a wall's thickness.

        A thin light rim is held with almost no squeeze, so one pad's contact comes and goes; the
        fingers only stop short of closing while there is a wall between them.
        """
        if super().grasping(body_name):
            return True
        if not 0.004 < self.gripper_opening() < 0.02:
            return False
        if body_name not in self._geoms_of:
            self._geoms_of[body_name] = self.body_geoms(body_name)  # asked every step: looked up once
        geoms = self._geoms_of[body_name]
        pairs = self.contact_pairs()
        return any(self.touching(pairs, (pad,), geoms) for pad in self._pad_geoms)

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        distance = norm((self._body_xpos("small_bowl") - self._body_xpos("big_bowl"))[:2])
        return self._reach_and_grasp_reward("small_bowl") + 0.5 * closeness(distance, 5.0) * self.grasping("small_bowl")

    def _rim_grasp(self) -> tuple[np.ndarray, float]:
        """(tool position, yaw) pinching the small bowl's wall whose fingers-across yaw is nearest zero."""
        rotation = self.data.xmat[self.body_id("small_bowl")].reshape(3, 3)
        bowl_yaw = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
        angles = bowl_yaw + 2 * np.pi * np.arange(self.SMALL_WALLS) / self.SMALL_WALLS
        # Fingers close along the wall's outward direction: tool yaw = wall angle - 90 degrees.
        yaws = np.array([fold_yaw(angle - np.pi / 2) for angle in angles])
        wall = int(np.argmin(np.abs(yaws)))
        radius = self.SMALL_RADIUS + 0.004  # the wall's mid-thickness
        centre = self._body_xpos("small_bowl")
        position = centre + radius * np.array([np.cos(angles[wall]), np.sin(angles[wall]), 0.0])
        position[2] = centre[2] + self.SMALL_HEIGHT - self.RIM_DEPTH
        return position, float(yaws[wall])

    def expert_plan(self, phase: int) -> Waypoint | None:
        if phase <= 1:
            grasp, yaw = self._rim_grasp()
            if phase == 0:
                return Waypoint(grasp + (0, 0, 0.08), yaw, OPEN, tolerance=0.015)
            return Waypoint(grasp, yaw, OPEN, tolerance=0.006, contact=True)
        if phase <= 3:
            return close_and_lift(self, phase, "small_bowl", max_speed=self.CARRY_SPEED)
        # Carry the grasp point to where it is when the small bowl sits centred in the big one.
        held_offset = self._tool_position() - self._body_xpos("small_bowl")
        target = self._body_xpos("big_bowl") + held_offset
        release_height = 0.008 + 0.012 + held_offset[2]  # bottom 12 mm above the big bowl's base
        return carry_and_release(self, phase, "small_bowl", target, release_height, max_speed=self.CARRY_SPEED)
