"""Tasks without a grasp: push a block onto a goal spot, press the red one of two buttons."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from latent_gym.envs.franka.base import FrankaTaskEnv, closeness, unit_clip
from latent_gym.envs.franka.controller import norm
from latent_gym.envs.franka.experts import CLOSED, Waypoint, fold_yaw
from latent_gym.envs.franka.pick_place import BLUE, CUBE_HALF, MAX_YAW, RED
from latent_gym.envs.franka.props import button, combine, cube, goal_marker
from latent_gym.envs.franka.scene import Props

GOAL_GREEN = (0.2, 0.75, 0.3, 1)
PUSHER = 0.5
"""Gripper command of the pushing hand: finger pads 2 cm apart (each 1 cm thick)."""


class FrankaPushBlockEnv(FrankaTaskEnv):
    """Push the red block across the table onto the green goal spot (no grasping needed)."""

    instructions: ClassVar[tuple[str, ...]] = (
        "push the red block onto the green spot",
        "slide the red cube to the green target",
        "push the red block to the green circle",
        "nudge the red cube over onto the green mark",
    )
    object_bodies: ClassVar[tuple[str, ...]] = ("block", "goal")
    GOAL_RADIUS = 0.05
    SUCCESS_DISTANCE = 0.035
    """Block centre to goal centre (m, in the table plane) that counts as on the spot."""
    PUSH_DISTANCE = (0.12, 0.18)
    BLOCK_X, BLOCK_Y = (0.42, 0.56), (-0.12, 0.12)
    GOAL_X, GOAL_Y = (0.36, 0.66), (-0.2, 0.2)
    PUSH_HEIGHT = 0.025
    """Tool height while pushing: the finger pads span 5-45 mm above the table."""
    PAD_REACH = 0.009
    """From the tool centre to the leading face of the finger pads, along the push (the tool's x axis)."""
    PUSH_LEAD = 0.015
    """How far (m) the pushing target leads the pad face into the block."""
    PUSH_SPEED = 0.15
    """Top pushing speed (m/s) of the expert in either style: faster pushes kick the block past the goal."""

    def _props(self) -> Props:
        return combine(cube("block", CUBE_HALF, RED), goal_marker("goal", self.GOAL_RADIUS, GOAL_GREEN))

    def _place_objects(self) -> None:
        while True:  # rejection sampling: the goal must lie on the reachable part of the table
            block = np.array([self.np_random.uniform(*self.BLOCK_X), self.np_random.uniform(*self.BLOCK_Y)])
            angle = self.np_random.uniform(-np.pi, np.pi)
            goal = block + self.np_random.uniform(*self.PUSH_DISTANCE) * np.array([np.cos(angle), np.sin(angle)])
            if self.GOAL_X[0] <= goal[0] <= self.GOAL_X[1] and self.GOAL_Y[0] <= goal[1] <= self.GOAL_Y[1]:
                break
        self.set_free_body("block", (*block, CUBE_HALF), float(self.np_random.uniform(-MAX_YAW, MAX_YAW)))
        self.model.body_pos[self.body_id("goal")] = (*goal, 0.0)

    def block_to_goal(self) -> float:
        """Distance (m) from the block centre to the goal centre in the table plane."""
        return norm((self._body_xpos("block") - self._body_xpos("goal"))[:2])

    def _is_success(self) -> bool:
        return self.block_to_goal() < self.SUCCESS_DISTANCE

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        behind = self._push_start()
        reach = closeness(norm(self._tool_position() - behind))
        return 0.3 * reach + 0.7 * closeness(self.block_to_goal(), 5.0)

    def _task_info(self) -> dict[str, Any]:
        return {"block_to_goal": self.block_to_goal()}

    def _push_direction(self) -> np.ndarray:
        offset = (self._body_xpos("goal") - self._body_xpos("block"))[:2]
        return np.array([*(offset / max(norm(offset), 1e-9)), 0.0])

    def _push_start(self) -> np.ndarray:
        """Where the tool starts pushing: behind the block (clear of its corners at any yaw), at push height."""
        block = self._body_xpos("block")
        behind = block - (np.sqrt(2) * CUBE_HALF + self.PAD_REACH + 0.02) * self._push_direction()
        return np.array([behind[0], behind[1], self.PUSH_HEIGHT])

    def expert_plan(self, phase: int) -> Waypoint | None:
        """Lower the closed gripper behind the block, then push it along the line to the goal."""
        direction = self._push_direction()
        # Push along the tool's x axis with the fingers half open: the two pads side by side make a
        # 4 cm wide flat pusher, which turns the block's face square to the push instead of
        # spinning it off a single contact point.
        yaw = fold_yaw(float(np.arctan2(direction[1], direction[0])))
        if phase <= 1:
            start = self._push_start()
            if phase == 0:
                return Waypoint(start + (0, 0, 0.08), yaw, PUSHER, tolerance=0.015)
            return Waypoint(start, yaw, PUSHER, tolerance=0.008, contact=True)
        if phase == 2:
            # Aim a little inside the block, on the line from the goal through its centre: the target
            # moves on with the block, and a block that turns or drifts sideways is steered back.
            # The lead shrinks to nothing as the block reaches the goal, so the push stops there.
            block, tool = self._body_xpos("block"), self._tool_position()
            behind = (block - tool)[:2]
            if behind.dot(direction[:2]) < np.cos(np.deg2rad(40)) * norm(behind):
                # The block slid off the pusher's line: end the push here (the plan backs off and restarts).
                return Waypoint(tool.copy(), yaw, PUSHER, tolerance=0.05)
            lead = min(self.PUSH_LEAD, self.block_to_goal())
            target = block - (CUBE_HALF + self.PAD_REACH - lead) * direction
            target = np.array([target[0], target[1], self.PUSH_HEIGHT])
            return Waypoint(target, yaw, PUSHER, tolerance=0.004, contact=True, max_speed=self.PUSH_SPEED)
        if phase == 3:  # the block stuck: back off upwards, then the plan restarts from behind it
            tool = self._tool_position()
            return Waypoint(np.array([tool[0], tool[1], 0.12]), yaw, PUSHER, tolerance=0.02)
        return None


class FrankaPressButtonEnv(FrankaTaskEnv):
    """Press the red button down by at least ``PRESSED`` without pressing the blue one."""

    instructions: ClassVar[tuple[str, ...]] = (
        "press the red button",
        "push down the red button",
        "press the red button, not the blue one",
        "hit the red button on the table",
    )
    object_bodies: ClassVar[tuple[str, ...]] = ("red_button", "blue_button")
    TRAVEL = 0.015
    PRESSED = 0.008
    """Cap travel (m) that counts as a press."""
    CAP_TOP = 0.042
    """Height of a button's cap top above the table when up (housing 30 mm + cap 12 mm)."""
    REGION_X, REGION_Y = (0.4, 0.6), (-0.16, 0.16)

    def _props(self) -> Props:
        return combine(button("red_button", RED, travel=self.TRAVEL), button("blue_button", BLUE, travel=self.TRAVEL))

    def _build_model(self, high_quality_render: bool):
        model = super()._build_model(high_quality_render)
        self._press_qpos = {name: model.joint(f"{name}_press").qposadr[0] for name in ("red_button", "blue_button")}
        return model

    def _place_objects(self) -> None:
        while True:
            red, blue = (np.array([self.np_random.uniform(*self.REGION_X), self.np_random.uniform(*self.REGION_Y)]) for _ in "rb")
            if norm(red - blue) >= 0.12:
                break
        self.model.body_pos[self.body_id("red_button")] = (*red, 0.0)
        self.model.body_pos[self.body_id("blue_button")] = (*blue, 0.0)

    def press_depth(self, name: str = "red_button") -> float:
        """How far (m) the button's cap is pushed down (0 = up)."""
        return float(self.data.qpos[self._press_qpos[name]])

    def _object_state(self) -> np.ndarray:
        depths = (self.press_depth("red_button"), self.press_depth("blue_button"))
        return np.concatenate((super()._object_state(), depths))

    def _is_success(self) -> bool:
        return self.press_depth("red_button") >= self.PRESSED and self.press_depth("blue_button") < self.PRESSED

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        cap = self._body_xpos("red_button") + (0, 0, self.CAP_TOP)
        reach = closeness(norm(self._tool_position() - cap))
        wrong = self.press_depth("blue_button") >= self.PRESSED
        return (0.5 * reach + 0.5 * unit_clip(self.press_depth("red_button") / self.PRESSED)) * (not wrong)

    def _task_info(self) -> dict[str, Any]:
        return {"press_depth": self.press_depth("red_button"), "wrong_press_depth": self.press_depth("blue_button")}

    def expert_plan(self, phase: int) -> Waypoint | None:
        """Close the gripper, hover over the red cap and push it down with the finger tips."""
        cap = self._body_xpos("red_button") + (0, 0, self.CAP_TOP)
        # Finger pads reach 20 mm below the tool: aim 12 mm into the 15 mm travel.
        press = cap + (0, 0, 0.02 - 0.012)
        if phase == 0:
            return Waypoint(cap + (0, 0, 0.08), 0.0, CLOSED, tolerance=0.012)
        if phase == 1:  # the last phase: holding the cap down keeps the press (the spring would undo it)
            return Waypoint(press, 0.0, CLOSED, tolerance=0.006, contact=True)
        return None
