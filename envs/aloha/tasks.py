"""The bimanual ALOHA tasks (gym-aloha's two and two more): placement, success, rewards, expert plans."""

from __future__ import annotations

import numpy as np

from latent_gym.envs.aloha.base import AlohaTaskEnv
from latent_gym.envs.aloha.experts import ExpertPlan, Waypoint, gripper_quat

# The right arm's base is turned by 180 degrees: its fingers naturally travel along -y, and
# asking for +y would make the IK roll the wrist half a turn.
ALONG_Y = np.array([0.0, 1.0, 0.0])
OPEN, CLOSED = 1.0, 0.0


def as_tuple(vector) -> tuple[float, float, float]:
    """A position as the plain float tuple a :class:`Waypoint` stores."""
    return tuple(float(v) for v in vector)


class AlohaTransferCubeEnv(AlohaTaskEnv):
    """The right arm picks a cube from its side of the table and hands it to the left arm.

    Success: the cube is held by the left gripper only (touching the left fingers, not the right
    fingers and not the table).
    """

    instructions = (
        "hand the red cube from the right arm to the left arm",
        "pick up the red cube with the right gripper and pass it to the left gripper",
        "transfer the cube from the right hand to the left hand",
        "grab the cube with the right arm, then give it to the left arm",
    )

    def _props(self) -> str:
        return "transfer_cube.xml"

    CUBE_HALF_SIZE = 0.02
    MEET = np.array([0.0, 0.5, 0.22])
    HANDOVER_STEP = 125
    LIFTED_HEIGHT = 0.08
    """Cube centre height (m) above which it counts as in the air."""

    def _place_objects(self) -> None:
        x = self.np_random.uniform(0.0, 0.2)
        y = self.np_random.uniform(0.4, 0.6)
        self.set_free_body("cube", (x, y, self.CUBE_HALF_SIZE))
        self._cube_geoms = self.body_geoms("cube")

    def _contacts(self) -> tuple[bool, bool, bool]:
        pairs = self.contact_pairs()
        left, right = self.arms
        return (
            self.touching(pairs, self._cube_geoms, left.finger_geoms),
            self.touching(pairs, self._cube_geoms, right.finger_geoms),
            self.touching(pairs, self._cube_geoms, {self.table_geom}),
        )

    def _is_success(self) -> bool:
        left, right, table = self._contacts()
        lifted = self.body_position("cube")[2] > self.LIFTED_HEIGHT
        return left and not right and not table and lifted

    def _reward(self) -> float:
        left, right, table = self._contacts()
        # Stages: right grasps (1), lifted by right (2), both hold it in the air (3), left only (4).
        stage = 0
        if right:
            stage = 2 if not table else 1
        if left and not table:
            stage = 4 if not right else 3
        return stage / 4

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        cube = self.body_position("cube")
        # Right: tilted towards the centre, fingers closing along y; it holds the cube's top half at
        # the finger tips so the rest sticks out towards the left arm.
        pick = gripper_quat([-1, 0, -1.7], -ALONG_Y)
        hold = gripper_quat([-1, 0, -0.6], -ALONG_Y)
        # Left: horizontal, rolled 90 degrees so its fingers close along z on the part sticking out.
        receive = gripper_quat([1, 0, 0], [0, 0, 1])
        if step < self.HANDOVER_STEP:
            grasp = cube + 0.012 * np.array([0.5, 0, 0.86])
            right = [
                Waypoint(0, as_tuple(self.pinch_position("right")), self.pinch_quat("right"), OPEN),
                Waypoint(40, as_tuple(grasp + [0.03, 0, 0.08]), pick, OPEN),
                Waypoint(65, as_tuple(grasp), pick, OPEN),
                Waypoint(80, as_tuple(grasp), pick, CLOSED),
                Waypoint(self.HANDOVER_STEP - 5, as_tuple(self.MEET + [0.03, 0, 0]), hold, CLOSED),
            ]
            left = [
                Waypoint(0, as_tuple(self.pinch_position("left")), self.pinch_quat("left"), OPEN),
                Waypoint(self.HANDOVER_STEP - 5, as_tuple(self.MEET + [-0.15, 0, 0]), receive, OPEN),
            ]
            return ExpertPlan(left=left, right=right, replan_at=(self.HANDOVER_STEP,))
        # Aim the left fingers at the cube's side facing the left arm, where it really is; asked
        # again every 5 steps until the fingers close, so the aim follows the cube in the right
        # hand. Steps count from the hand-over, so each new plan continues the old one.
        start = self.HANDOVER_STEP
        take = cube + [-0.025, 0, 0]
        right_hold = as_tuple(self.MEET + [0.03, 0, 0])
        left = [
            Waypoint(start, as_tuple(self.MEET + [-0.15, 0, 0]), receive, OPEN),
            Waypoint(start + 15, as_tuple(take + [-0.06, 0, 0]), receive, OPEN),
            Waypoint(start + 35, as_tuple(take), receive, OPEN),
            Waypoint(start + 50, as_tuple(take), receive, CLOSED),
            Waypoint(start + 85, as_tuple(take), receive, CLOSED),
            Waypoint(start + 115, as_tuple(take + [-0.08, 0, 0.03]), receive, CLOSED),
        ]
        right = [
            Waypoint(start, right_hold, hold, CLOSED),
            Waypoint(start + 55, right_hold, hold, CLOSED),
            Waypoint(start + 70, right_hold, hold, OPEN),
            Waypoint(start + 100, as_tuple(np.array(right_hold) + [0.1, 0, 0.05]), hold, OPEN),
        ]
        return ExpertPlan(left=left, right=right, replan_at=tuple(range(start + 10, start + 46, 5)))


def top_grasp_quat(side: str, steepness: float | None = 1.7) -> tuple[float, float, float, float]:
    """Gripper pointing down (``steepness`` = drop per unit run towards the centre line; None =
    straight down), fingers closing along y.

    Tilted grasps with the fingers along world y need large wrist rolls when the object is far
    off the arm's axis; straight down only needs the last wrist joint to turn.
    """
    run = 0.0 if steepness is None else 1.0
    drop = 1.0 if steepness is None else steepness
    if side == "left":
        return gripper_quat([run, 0, -drop], ALONG_Y)
    return gripper_quat([-run, 0, -drop], -ALONG_Y)


class AlohaLiftPotEnv(AlohaTaskEnv):
    """Both arms grasp the two handles of a pot and lift it together.

    Success: each gripper touches its handle and the pot's bottom is at least ``LIFTED_HEIGHT``
    above the table while the pot stays within ``MAX_TILT`` of level.
    """

    instructions = (
        "lift the pot by both handles",
        "grasp the two handles of the pot and raise it off the table",
        "use both arms to pick up the pot by its handles",
        "hold the pot by its handles and lift it level",
    )

    def _props(self) -> str:
        return "lift_pot.xml"

    LIFTED_HEIGHT = 0.05
    MAX_TILT = np.deg2rad(20)
    HANDLE_OFFSET = 0.095

    def _place_objects(self) -> None:
        x = self.np_random.uniform(-0.05, 0.05)
        y = self.np_random.uniform(0.45, 0.6)
        self.set_free_body("pot", (x, y, 0.0))
        self._handles = ({self.model.geom("left_handle").id}, {self.model.geom("right_handle").id})

    def _handles_held(self) -> tuple[bool, bool]:
        pairs = self.contact_pairs()
        return tuple(self.touching(pairs, handle, arm.finger_geoms) for handle, arm in zip(self._handles, self.arms))

    def _pot_lift_and_tilt(self) -> tuple[float, float]:
        body = self.body_id("pot")
        up = self.data.xmat[body].reshape(3, 3)[:, 2]
        return float(self.data.xpos[body][2]), float(np.arccos(np.clip(up[2], -1.0, 1.0)))

    def _is_success(self) -> bool:
        lift, tilt = self._pot_lift_and_tilt()
        return all(self._handles_held()) and lift > self.LIFTED_HEIGHT and tilt < self.MAX_TILT

    def _reward(self) -> float:
        held = sum(self._handles_held())
        lift, tilt = self._pot_lift_and_tilt()
        lifted = min(1.0, max(0.0, lift) / self.LIFTED_HEIGHT) if held == 2 and tilt < self.MAX_TILT else 0.0
        return (held + 2 * lifted) / 4

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        pot = self.body_position("pot")
        paths = {}
        for side, sign in (("left", -1), ("right", 1)):
            handle = pot + [sign * self.HANDLE_OFFSET, 0, 0.07]
            grasp = handle + [0, 0, 0.008]
            quat = top_grasp_quat(side)
            paths[side] = [
                Waypoint(0, as_tuple(self.pinch_position(side)), self.pinch_quat(side), OPEN),
                Waypoint(45, as_tuple(grasp + [sign * 0.03, 0, 0.08]), quat, OPEN),
                Waypoint(70, as_tuple(grasp), quat, OPEN),
                Waypoint(85, as_tuple(grasp), quat, CLOSED),
                Waypoint(130, as_tuple(grasp + [0, 0, 0.12]), quat, CLOSED),
            ]
        return ExpertPlan(left=paths["left"], right=paths["right"])


class AlohaPressStaplerEnv(AlohaTaskEnv):
    """Press a stapler's spring-loaded top down; the stapler lies on a random side and the arm on
    that side does the pressing (RoboTwin 2.0's press-stapler).

    Success: the top is pressed to within ``PRESSED_ANGLE`` of closed.
    """

    instructions = (
        "press the stapler down",
        "push the top of the stapler closed",
        "press down on the stapler with the arm next to it",
        "use the arm on the stapler's side to press it shut",
    )

    def _props(self) -> str:
        return "press_stapler.xml"

    PRESSED_ANGLE = 0.05
    """Hinge angle (rad) below which the stapler counts as pressed (rest angle 0.25)."""
    REST_ANGLE = 0.25

    def _place_objects(self) -> None:
        self.stapler_side = "left" if self.np_random.random() < 0.5 else "right"
        sign = -1 if self.stapler_side == "left" else 1
        x = sign * self.np_random.uniform(0.08, 0.2)
        y = self.np_random.uniform(0.42, 0.58)
        self.set_free_body("stapler", (x, y, 0.0))
        hinge = self.model.joint("stapler_hinge")
        self._hinge_qpos = int(hinge.qposadr[0])
        self.data.qpos[self._hinge_qpos] = self.REST_ANGLE

    def _hinge_angle(self) -> float:
        return float(self.data.qpos[self._hinge_qpos])

    def _task_info(self) -> dict:
        return {"stapler_side": self.stapler_side}

    def _is_success(self) -> bool:
        return self._hinge_angle() < self.PRESSED_ANGLE

    def _reward(self) -> float:
        return float(np.clip((self.REST_ANGLE - self._hinge_angle()) / (self.REST_ANGLE - self.PRESSED_ANGLE), 0, 1))

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        side = self.stapler_side
        # Press near the front end of the top, with closed fingers pointing almost straight down.
        top = self.data.xpos[self.body_id("stapler_top")]
        press = self.body_position("stapler") + [0, -0.045, 0.0]
        quat = top_grasp_quat(side, steepness=3.0)
        above = press + [0, 0, top[2] + 0.07]
        paths = {
            other: [Waypoint(0, as_tuple(self.pinch_position(other)), self.pinch_quat(other), OPEN)]
            for other in ("left", "right")
        }
        paths[side] = [
            Waypoint(0, as_tuple(self.pinch_position(side)), self.pinch_quat(side), OPEN),
            Waypoint(40, as_tuple(above), quat, CLOSED),
            Waypoint(75, as_tuple(press + [0, 0, 0.03]), quat, CLOSED),
            Waypoint(95, as_tuple(press + [0, 0, 0.03]), quat, CLOSED),
            Waypoint(120, as_tuple(above), quat, CLOSED),
        ]
        return ExpertPlan(left=paths["left"], right=paths["right"])


class AlohaInsertionEnv(AlohaTaskEnv):
    """Each arm picks one part from its side of the table (left: socket, right: peg); the peg goes
    into the socket in mid-air.

    Success: the peg touches the pin inside the socket while neither part touches the table.
    """

    instructions = (
        "insert the peg into the socket in mid-air",
        "pick up the socket with the left arm and the peg with the right arm, then push the peg into the socket",
        "lift the red peg and the blue socket and fit one into the other",
        "hold both parts in the air and slide the peg into the socket",
    )

    def _props(self) -> str:
        return "insertion.xml"

    PART_HALF_LENGTH = 0.06
    MEET = np.array([0.0, 0.5, 0.2])
    ALIGN_STEP = 135

    def _place_objects(self) -> None:
        peg_x, socket_x = self.np_random.uniform(0.1, 0.2), self.np_random.uniform(-0.2, -0.1)
        peg_y, socket_y = self.np_random.uniform(0.4, 0.6, size=2)
        self.set_free_body("peg", (peg_x, peg_y, 0.01))
        self.set_free_body("socket", (socket_x, socket_y, 0.02))
        self._peg, self._socket = self.body_geoms("peg"), self.body_geoms("socket")
        self._pin = {self.model.geom("pin").id}

    def _contacts(self) -> tuple[bool, bool, bool, bool, bool]:
        """(peg touches pin, peg on table, socket on table, left holds socket, right holds peg)."""
        pairs = self.contact_pairs()
        table = {self.table_geom}
        left, right = self.arms
        return (
            self.touching(pairs, self._peg, self._pin),
            self.touching(pairs, self._peg, table),
            self.touching(pairs, self._socket, table),
            self.touching(pairs, self._socket, left.finger_geoms),
            self.touching(pairs, self._peg, right.finger_geoms),
        )

    def _is_success(self) -> bool:
        inserted, peg_down, socket_down, _, _ = self._contacts()
        return inserted and not peg_down and not socket_down

    def _reward(self) -> float:
        inserted, peg_down, socket_down, holds_socket, holds_peg = self._contacts()
        # Stages: both grasped (1), both lifted (2), peg touches pin (3) in mid-air (4).
        stage = 1 if holds_socket and holds_peg else 0
        if stage and not peg_down and not socket_down:
            stage = 2
        if inserted:
            stage = 4 if not peg_down and not socket_down else 3
        return stage / 4

    def _part_end(self, body: str, sign: float) -> np.ndarray:
        """World position of the centre of a part's end face at local x = sign * half length."""
        body_id = self.body_id(body)
        return self.data.xpos[body_id] + self.data.xmat[body_id].reshape(3, 3)[:, 0] * sign * self.PART_HALF_LENGTH

    def expert_plan(self, step: float, commanded: dict[str, np.ndarray] | None = None) -> ExpertPlan:
        left_quat, right_quat = top_grasp_quat("left", None), top_grasp_quat("right", None)
        # Grasp the socket 2.5 cm from its outer end and the peg 3 cm from its outer end.
        socket_hold = self.MEET + [-0.14, 0, 0]
        peg_hold = self.MEET + [0.16, 0, 0]
        if step < self.ALIGN_STEP:
            # Straight down, the finger tips reach 2.4 cm below the pinch point: stay clear of the table.
            socket_grasp = self._part_end("socket", -1) + [0.025, 0, 0.012]
            peg_grasp = self._part_end("peg", 1) + [-0.03, 0, 0.018]
            left = [
                Waypoint(0, as_tuple(self.pinch_position("left")), self.pinch_quat("left"), OPEN),
                Waypoint(40, as_tuple(socket_grasp + [0, 0, 0.08]), left_quat, OPEN),
                Waypoint(65, as_tuple(socket_grasp), left_quat, OPEN),
                Waypoint(80, as_tuple(socket_grasp), left_quat, CLOSED),
                Waypoint(self.ALIGN_STEP - 10, as_tuple(socket_hold), left_quat, CLOSED),
            ]
            right = [
                Waypoint(0, as_tuple(self.pinch_position("right")), self.pinch_quat("right"), OPEN),
                Waypoint(40, as_tuple(peg_grasp + [0, 0, 0.08]), right_quat, OPEN),
                Waypoint(65, as_tuple(peg_grasp), right_quat, OPEN),
                Waypoint(80, as_tuple(peg_grasp), right_quat, CLOSED),
                Waypoint(self.ALIGN_STEP - 10, as_tuple(peg_hold), right_quat, CLOSED),
            ]
            return ExpertPlan(left=left, right=right, replan_at=(self.ALIGN_STEP,))
        # Line the peg's tip up with the socket's mouth as the parts really sit in the hands, then
        # push it in along the socket's axis. The peg is rigid in the right hand, so the pinch
        # point that puts the tip at the mouth is the measured pinch point moved by mouth - tip.
        # Across the axis the servo's steady offset (gravity sag, noise) is added back, taken from
        # the commanded pinch point, so each new plan (every 5 steps) cancels what the last left.
        start = self.ALIGN_STEP
        mouth, tip = self._part_end("socket", 1), self._part_end("peg", -1)
        socket_axis = self.data.xmat[self.body_id("socket")].reshape(3, 3)[:, 0]
        pinch = self.pinch_position("right")
        aligned = pinch + (mouth - tip)
        if commanded is not None:
            offset = commanded["right"] - pinch
            aligned += offset - socket_axis * (socket_axis @ offset)
        left = [
            Waypoint(start, as_tuple(socket_hold), left_quat, CLOSED),
            Waypoint(start + 100, as_tuple(socket_hold), left_quat, CLOSED),
        ]
        right = [
            Waypoint(start, as_tuple(peg_hold), right_quat, CLOSED),
            Waypoint(start + 25, as_tuple(aligned + 0.02 * socket_axis), right_quat, CLOSED),
            Waypoint(start + 35, as_tuple(aligned + 0.02 * socket_axis), right_quat, CLOSED),
            Waypoint(start + 75, as_tuple(aligned - 0.045 * socket_axis), right_quat, CLOSED),
            Waypoint(start + 100, as_tuple(aligned - 0.045 * socket_axis), right_quat, CLOSED),
        ]
        return ExpertPlan(left=left, right=right, replan_at=tuple(range(start + 10, start + 71, 5)))
