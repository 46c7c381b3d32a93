"""ALOHA tasks in the style of RoboTwin 2.0: one object, and the arm that should act depends on it.

Each task places its object on a random side (or, for the bottle, with its cap pointing to a
random side) and the arm on that side does the work, as RoboTwin's dual-arm tasks pick "the
correct arm". ``info["acting_arm"]`` names that arm.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from latent_gym.envs.aloha.base import AlohaTaskEnv
from latent_gym.envs.aloha.experts import ExpertPlan, Waypoint, gripper_quat
from latent_gym.envs.aloha.tasks import CLOSED, OPEN, as_tuple, top_grasp_quat

DOWN = np.array([0.0, 0.0, -1.0])


def _yaw_axis(yaw: float) -> np.ndarray:
    """World y turned by ``yaw`` about z."""
    return np.array([-np.sin(yaw), np.cos(yaw), 0.0])


def _finger_axis(side: str, yaw: float) -> np.ndarray:
    """Finger axis of a straight-down grasp turned by ``yaw``, in each arm's untwisted sense (see ``ALONG_Y``)."""
    return _yaw_axis(yaw) if side == "left" else -_yaw_axis(yaw)


def _wrap(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


class _OneArmTask(AlohaTaskEnv):
    """Shared pieces: the acting arm, its resting partner, and contact checks with its fingers."""

    acting_arm: str = "left"
    """``"left"`` or ``"right"``: the arm the task's placement calls for this episode."""

    def _task_info(self) -> dict[str, Any]:
        return {"acting_arm": self.acting_arm}

    def _draw_side(self) -> float:
        """Pick the acting arm at random; returns -1 for the left (x < 0) side, +1 for the right."""
        self.acting_arm = "left" if self.np_random.random() < 0.5 else "right"
        return -1.0 if self.acting_arm == "left" else 1.0

    def _fingers(self) -> frozenset[int]:
        """Finger pad geoms of the acting arm."""
        return self.arms[0 if self.acting_arm == "left" else 1].finger_geoms

    def _touches(self, geoms, other) -> bool:
        return self.touching(self.contact_pairs(), geoms, other)

    def _up_axis(self, body: str) -> np.ndarray:
        """``body``'s local z axis in world coordinates."""
        return self.data.xmat[self.body_id(body)].reshape(3, 3)[:, 2]

    def _plan_with_idle_partner(self, path: list[Waypoint]) -> ExpertPlan:
        """The acting arm follows ``path``; the other arm holds its rest pose."""
        idle = "right" if self.acting_arm == "left" else "left"
        rest = [Waypoint(0, as_tuple(self.pinch_position(idle)), self.pinch_quat(idle), OPEN)]
        if self.acting_arm == "left":
            return ExpertPlan(left=path, right=rest)
        return ExpertPlan(left=rest, right=path)

    def _start(self) -> Waypoint:
        """The acting arm where it is at step 0, gripper open."""
        side = self.acting_arm
        return Waypoint(0, as_tuple(self.pinch_position(side)), self.pinch_quat(side), OPEN)

    def _straight_down(self, step: float, position: np.ndarray) -> Waypoint:
        """Open gripper at ``position`` pointing straight down, fingers along y.

        Turning the fingers to an object's yaw only after this pose (a turn of the last wrist
        joint alone) keeps the fast expert's per-step IK off the twisted branch it can fall onto
        when pointing down and turning at once.
        """
        return Waypoint(step, as_tuple(position), top_grasp_quat(self.acting_arm, None), OPEN)


class AlohaTurnSwitchEnv(_OneArmTask):
    """Flip a rocker switch: the arm on the switch's side presses down its raised end
    (RoboTwin 2.0's turn-switch).

    The rocker rests tilted to one end or the other (drawn at reset) and stays wherever it is
    pushed past level. Success: it rests tilted the other way, at least ``FLIPPED_ANGLE``.
    """

    instructions = (
        "flip the switch",
        "press the raised end of the rocker switch",
        "turn the switch to its other position",
        "toggle the switch with the arm next to it",
    )
    REST_ANGLE = 0.2
    FLIPPED_ANGLE = 0.12
    """Rocker angle (rad, past level on the other side) at which the switch counts as flipped."""
    PRESS_OFFSET = 0.03
    """Distance (m, along y) of the press point from the rocker's hinge."""

    def _props(self) -> str:
        return "turn_switch.xml"

    def _place_objects(self) -> None:
        sign = self._draw_side()
        position = (sign * self.np_random.uniform(0.1, 0.2), self.np_random.uniform(0.42, 0.58), 0.0)
        self.model.body_pos[self.body_id("switch")] = position
        self._hinge_qpos = int(self.model.joint("rocker_hinge").qposadr[0])
        # +angle lifts the back (+y) end; the start sign says which end is up.
        self.start_sign = 1.0 if self.np_random.random() < 0.5 else -1.0
        self.data.qpos[self._hinge_qpos] = self.start_sign * self.REST_ANGLE

    def _rocker_angle(self) -> float:
        return float(self.data.qpos[self._hinge_qpos])

    def _flip_progress(self) -> float:
        """0 at the start angle, 1 once flipped by ``REST_ANGLE + FLIPPED_ANGLE``."""
        travelled = self.REST_ANGLE - self.start_sign * self._rocker_angle()
        return float(np.clip(travelled / (self.REST_ANGLE + self.FLIPPED_ANGLE), 0.0, 1.0))

    def _is_success(self) -> bool:
        return -self.start_sign * self._rocker_angle() >= self.FLIPPED_ANGLE

    def _reward(self) -> float:
        return 1.0 if self._is_success() else 0.9 * self._flip_progress()

    def _task_info(self) -> dict[str, Any]:
        return {**super()._task_info(), "rocker_angle": self._rocker_angle()}

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        # Closed fingers almost straight down on the raised end, pushed past level.
        switch = self.body_position("rocker")
        press = switch + [0, self.start_sign * self.PRESS_OFFSET, 0]
        quat = top_grasp_quat(self.acting_arm, steepness=3.0)
        above, pressed = press + [0, 0, 0.09], press + [0, 0, 0.02]
        path = [
            self._start(),
            Waypoint(40, as_tuple(above), quat, CLOSED),
            Waypoint(70, as_tuple(press + [0, 0, 0.04]), quat, CLOSED),
            Waypoint(90, as_tuple(pressed), quat, CLOSED),
            Waypoint(100, as_tuple(pressed), quat, CLOSED),
            Waypoint(125, as_tuple(above), quat, CLOSED),
        ]
        return self._plan_with_idle_partner(path)


class AlohaAdjustBottleEnv(_OneArmTask):
    """Pick up a bottle lying on its side and hold it upright, cap on top (RoboTwin 2.0's
    adjust-bottle): the bottle lies on one half of the table with its cap pointing to the other;
    the arm on its half grasps its middle from above and turns its wrist towards the cap, which
    lifts the cap up.

    Success: the bottle is off the table, its centre at least ``LIFTED_HEIGHT`` high, with its
    cap within ``MAX_TILT`` of straight up.
    """

    instructions = (
        "pick up the bottle and hold it upright with the cap on top",
        "grab the lying bottle and stand it up in the air, cap up",
        "lift the bottle and turn it so that its cap points up",
        "raise the bottle upright using the arm on the side away from its cap",
    )
    RADIUS = 0.022
    LIFTED_HEIGHT = 0.1
    MAX_TILT = np.deg2rad(20)
    MAX_YAW = 0.3
    """Largest turn (rad) of the bottle's axis away from the x axis at reset."""

    def _props(self) -> str:
        return "adjust_bottle.xml"

    def _place_objects(self) -> None:
        # Cap towards +x: the left arm acts (turning its gripper to point at the cap lifts it).
        sign = self._draw_side()
        self.cap_yaw = (0.0 if sign < 0 else np.pi) + self.np_random.uniform(-self.MAX_YAW, self.MAX_YAW)
        # On the acting arm's half: pointing the gripper sideways at the far half is out of reach.
        position = (sign * self.np_random.uniform(0.02, 0.12), self.np_random.uniform(0.42, 0.58), self.RADIUS)
        joint = self.model.body("bottle").jntadr[0]
        address = self.model.jnt_qposadr[joint]
        # Local z (bottom to cap) horizontal along cap_yaw: yaw about z after pitching z onto x.
        pitch = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])
        yaw = np.array([np.cos(self.cap_yaw / 2), 0.0, 0.0, np.sin(self.cap_yaw / 2)])
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, yaw, pitch)
        self.data.qpos[address : address + 3] = position
        self.data.qpos[address + 3 : address + 7] = quat
        self._bottle = self.body_geoms("bottle")

    def _lift_and_uprightness(self) -> tuple[float, float]:
        """(height of the bottle's centre, cosine of the cap's angle from straight up)."""
        return float(self.body_position("bottle")[2]), float(self._up_axis("bottle")[2])

    def _is_success(self) -> bool:
        height, upright = self._lift_and_uprightness()
        on_table = self._touches(self._bottle, {self.table_geom})
        return bool(height >= self.LIFTED_HEIGHT and upright >= np.cos(self.MAX_TILT) and not on_table)

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        height, upright = self._lift_and_uprightness()
        held = self._touches(self._bottle, self._fingers())
        lifted = np.clip((height - self.RADIUS) / (self.LIFTED_HEIGHT - self.RADIUS), 0.0, 1.0)
        return float(0.25 * held + 0.25 * lifted * held + 0.4 * max(upright, 0.0) * held)

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        bottle = self.body_position("bottle")
        cap = self._up_axis("bottle")
        cap_direction = np.array([cap[0], cap[1], 0.0]) / np.linalg.norm(cap[:2])
        # Fingers across the bottle; turning about them from pointing down to pointing at the cap
        # takes the cap from horizontal to straight up.
        fingers = np.cross([0.0, 0.0, 1.0], cap_direction)
        grasp_quat = gripper_quat(DOWN, fingers)
        upright_quat = gripper_quat(cap_direction, fingers)
        # Grasp a little towards the cap, where the neck and cap put the centre of mass.
        grasp = bottle + 0.006 * cap_direction + [0, 0, 0.008]
        # Lift and turn a little towards the arm's base (away from the cap), inside its reach.
        lift = grasp + [0, 0, 0.16] - 0.04 * cap_direction
        path = [
            self._start(),
            self._straight_down(35, grasp + [0, 0, 0.08]),
            Waypoint(50, as_tuple(grasp + [0, 0, 0.08]), grasp_quat, OPEN),
            Waypoint(70, as_tuple(grasp), grasp_quat, OPEN),
            Waypoint(85, as_tuple(grasp), grasp_quat, CLOSED),
            Waypoint(115, as_tuple(lift), grasp_quat, CLOSED),
            Waypoint(150, as_tuple(lift - 0.02 * cap_direction), upright_quat, CLOSED),
        ]
        return self._plan_with_idle_partner(path)


class AlohaPlaceContainerPlateEnv(_OneArmTask):
    """Put an open container onto a plate (RoboTwin 2.0's place-container-plate): the arm on the
    container's side lifts it by its walls and sets it down on the plate near the middle.

    Success: the container rests upright on the plate, its centre within ``ON_PLATE_RADIUS`` of
    the plate's, and the gripper has let go of it.
    """

    instructions = (
        "place the container onto the plate",
        "put the blue container on the plate",
        "move the container onto the white plate",
        "pick up the container and set it down on the plate",
    )
    ON_PLATE_RADIUS = 0.05
    MAX_TILT = np.deg2rad(15)
    WALL_HEIGHT = 0.046

    def _props(self) -> str:
        return "place_container_plate.xml"

    def _place_objects(self) -> None:
        sign = self._draw_side()
        container = (sign * self.np_random.uniform(0.14, 0.22), self.np_random.uniform(0.42, 0.58), 0.0)
        plate = (sign * self.np_random.uniform(-0.06, 0.02), self.np_random.uniform(0.45, 0.58), 0.0)
        self.set_free_body("container", container, self.np_random.uniform(-0.4, 0.4))
        self.model.body_pos[self.body_id("plate")] = plate
        self._container = self.body_geoms("container")
        self._plate = {self.model.geom("plate").id}

    def _offset_from_plate(self) -> float:
        return float(np.linalg.norm((self.body_position("container") - self.body_position("plate"))[:2]))

    def _is_success(self) -> bool:
        upright = self._up_axis("container")[2] >= np.cos(self.MAX_TILT)
        return bool(
            self._offset_from_plate() <= self.ON_PLATE_RADIUS
            and upright
            and self._touches(self._container, self._plate)
            and not self._touches(self._container, self._fingers())
            and not self._touches(self._container, {self.table_geom})
        )

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        held = self._touches(self._container, self._fingers())
        lifted = not self._touches(self._container, {self.table_geom}) and held
        closeness = 1.0 - np.tanh(5.0 * self._offset_from_plate())
        return float(0.25 * held + 0.25 * lifted + 0.4 * closeness * held)

    def _container_yaw(self) -> float:
        rotation = self.data.xmat[self.body_id("container")].reshape(3, 3)
        # Square: any quarter turn grasps the same way.
        yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
        return float((yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4)

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        side = self.acting_arm
        container, plate = self.body_position("container"), self.body_position("plate")
        quat = gripper_quat(DOWN, _finger_axis(side, self._container_yaw()))
        # Finger tips 2.4 cm below the pinch point: grasp the walls' lower half.
        grasp = container + [0, 0, self.WALL_HEIGHT - 0.002]
        place = np.array([plate[0], plate[1], grasp[2] + 0.008 + 0.006])
        path = [
            self._start(),
            Waypoint(40, as_tuple(grasp + [0, 0, 0.08]), quat, OPEN),
            Waypoint(65, as_tuple(grasp), quat, OPEN),
            Waypoint(80, as_tuple(grasp), quat, CLOSED),
            Waypoint(100, as_tuple(grasp + [0, 0, 0.1]), quat, CLOSED),
            Waypoint(135, as_tuple(place + [0, 0, 0.08]), quat, CLOSED),
            Waypoint(155, as_tuple(place), quat, CLOSED),
            Waypoint(170, as_tuple(place), quat, OPEN),
            Waypoint(190, as_tuple(place + [0, 0, 0.08]), quat, OPEN),
        ]
        return self._plan_with_idle_partner(path)


class AlohaRotateQRCodeEnv(_OneArmTask):
    """Turn a square tag so that its code faces the operator (RoboTwin 2.0's rotate-QR-code):
    the arm on the tag's side picks it up, turns it about the vertical and puts it back down.

    The tag's front (its red edge, local -y) starts turned 35-90 degrees away from the
    operator (-y). Success: the tag lies flat on the table, released, its front within
    ``MAX_YAW_ERROR`` of facing the operator.
    """

    instructions = (
        "rotate the QR code so that it faces you",
        "turn the code tag until its red edge points towards the front",
        "pick up the tag, turn it to face the front and put it down",
        "make the QR code face the operator",
    )
    HALF_HEIGHT = 0.012
    MAX_YAW_ERROR = np.deg2rad(15)
    START_YAW = (np.deg2rad(35), np.deg2rad(90))

    def _props(self) -> str:
        return "rotate_qrcode.xml"

    def _place_objects(self) -> None:
        sign = self._draw_side()
        yaw = self.np_random.uniform(*self.START_YAW) * (1 if self.np_random.random() < 0.5 else -1)
        position = (sign * self.np_random.uniform(0.1, 0.2), self.np_random.uniform(0.42, 0.58), self.HALF_HEIGHT)
        self.set_free_body("tag", position, yaw)
        self._tag = self.body_geoms("tag")

    def tag_yaw(self) -> float:
        """Turn (rad) of the tag's front away from facing the operator (0 = facing)."""
        rotation = self.data.xmat[self.body_id("tag")].reshape(3, 3)
        return _wrap(np.arctan2(rotation[1, 0], rotation[0, 0]))

    def _is_success(self) -> bool:
        flat = self._up_axis("tag")[2] >= np.cos(np.deg2rad(10))
        return bool(
            abs(self.tag_yaw()) <= self.MAX_YAW_ERROR
            and flat
            and self._touches(self._tag, {self.table_geom})
            and not self._touches(self._tag, self._fingers())
        )

    def _reward(self) -> float:
        if self._is_success():
            return 1.0
        held = self._touches(self._tag, self._fingers())
        facing = 1.0 - abs(self.tag_yaw()) / np.pi
        return float(0.25 * held + 0.5 * facing * held)

    def _task_info(self) -> dict[str, Any]:
        return {**super()._task_info(), "tag_yaw": self.tag_yaw()}

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        side = self.acting_arm
        tag, yaw = self.body_position("tag"), self.tag_yaw()
        # Fingers on the front and back faces, then the wrist turns them back to the rest direction.
        pick = gripper_quat(DOWN, _finger_axis(side, yaw))
        facing = gripper_quat(DOWN, _finger_axis(side, 0.0))
        grasp = tag + [0, 0, self.HALF_HEIGHT + 0.008]
        lifted = grasp + [0, 0, 0.05]
        place = grasp + [0, 0, 0.004]
        path = [
            self._start(),
            self._straight_down(35, grasp + [0, 0, 0.08]),
            Waypoint(50, as_tuple(grasp + [0, 0, 0.08]), pick, OPEN),
            Waypoint(70, as_tuple(grasp), pick, OPEN),
            Waypoint(85, as_tuple(grasp), pick, CLOSED),
            Waypoint(100, as_tuple(lifted), pick, CLOSED),
            Waypoint(130, as_tuple(lifted), facing, CLOSED),
            Waypoint(145, as_tuple(place), facing, CLOSED),
            Waypoint(160, as_tuple(place), facing, OPEN),
            Waypoint(180, as_tuple(place + [0, 0, 0.08]), facing, OPEN),
        ]
        return self._plan_with_idle_partner(path)
