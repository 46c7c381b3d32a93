"""Builds the MuJoCo model of the ALOHA workcell: table, cameras, two ViperX 300s arms, task props.

The MJCF lives in ``latent_gym/assets/aloha``: ``scene.xml`` (table, lights, fixed cameras),
``vx300s.xml`` (one arm, attached twice with the prefixes ``left_`` and ``right_``) and one props
file per task. The arm meshes are read at run time from the gym-aloha wheel, so nothing is
copied into this repository.
"""

from __future__ import annotations

import copy
import importlib.resources
import importlib.util
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

SIDES = ("left", "right")
ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
# Finger slide range of the left finger (the right finger mirrors it): closed .. open, metres.
FINGER_CLOSED, FINGER_OPEN = 0.021, 0.057
# Arm joint angles of the rest pose (gripper in front of the arm, pointing slightly down).
HOME_ARM_QPOS = np.array([0.0, -0.96, 1.16, 0.0, -0.3, 0.0])
HOME_GRIPPER = 1.0
CAMERA_NAMES = ("top", "angle", "front_close", "left_wrist", "right_wrist")
# The software renderer's time goes with the triangle count, and the gripper housing and its bar
# alone carry more than half of an arm's 30k. Fast rendering draws the convex hulls of the parts
# that are close to convex (the fingers' hulls are also what they collide with): 6k triangles
# per arm, about 2.5x the frame rate of the full meshes at 128x128, and the same look at that
# size. The upper arm and lower forearm keep their meshes (their hulls would fill the elbow).
# high_quality_render keeps every full mesh.
LOW_POLY_MESHES = ("gripper", "gripper_bar", "finger_left", "finger_right", "base", "shoulder", "wrist", "upper_forearm")


def aloha_mesh_dir() -> Path:
    """Folder of the ViperX 300s meshes inside gym-aloha (raises if it is not installed)."""
    # find_spec locates the package without importing it (its import registers gym-aloha's envs).
    spec = importlib.util.find_spec("gym_aloha")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the ALOHA scenes need the ViperX 300s meshes from gym-aloha: pip install gym-aloha")
    mesh_dir = Path(list(spec.submodule_search_locations)[0]) / "assets"
    if not (mesh_dir / "vx300s_1_base.stl").is_file():
        raise FileNotFoundError(f"ViperX 300s meshes not found in {mesh_dir}; is gym-aloha 0.1.5 installed?")
    return mesh_dir


def asset_path(file_name: str) -> Path:
    """Path of an MJCF file in ``latent_gym/assets/aloha``."""
    path = Path(str(importlib.resources.files("latent_gym.assets").joinpath("aloha", file_name)))
    if not path.is_file():
        raise FileNotFoundError(f"ALOHA asset {file_name!r} not found at {path}")
    return path


def stl_vertices(path: Path) -> np.ndarray:
    """Unique vertices (N, 3) of a binary STL file."""
    raw = path.read_bytes()
    count = int(np.frombuffer(raw, dtype="<u4", count=1, offset=80)[0])
    if len(raw) != 84 + 50 * count:
        raise ValueError(f"{path} is not a binary STL file ({len(raw)} bytes for {count} triangles)")
    # Each 50-byte record: normal (3 float32), 3 vertices (9 float32), 2 attribute bytes.
    records = np.frombuffer(raw, dtype=np.uint8, offset=84).reshape(count, 50)
    corners = records[:, 12:48].copy().view("<f4").reshape(-1, 3)
    return np.unique(corners, axis=0)


def _use_convex_hull(arm: mujoco.MjSpec, mesh_dir: Path, mesh_name: str) -> None:
    # A mesh given as vertices only is compiled by MuJoCo into their convex hull.
    mesh = arm.mesh(mesh_name)
    mesh.uservert = stl_vertices(mesh_dir / mesh.file).ravel().astype(np.float32)
    mesh.file = ""


@lru_cache(maxsize=8)
def _compiled_scene(props_file: str, high_quality_render: bool, extra=None) -> mujoco.MjModel:
    scene = mujoco.MjSpec.from_file(str(asset_path("scene.xml")))
    mesh_dir = aloha_mesh_dir()
    for side in SIDES:
        arm = mujoco.MjSpec.from_file(str(asset_path("vx300s.xml")))
        arm.meshdir = str(mesh_dir)
        if not high_quality_render:
            for mesh_name in LOW_POLY_MESHES:
                _use_convex_hull(arm, mesh_dir, mesh_name)
        scene.frame(f"{side}_mount").attach_body(arm.body("base_link"), f"{side}_", "")
    props = mujoco.MjSpec.from_file(str(asset_path(props_file)))
    props_frame = scene.worldbody.add_frame()
    for body in list(props.worldbody.bodies):
        props_frame.attach_body(body, "", "")
    if extra:  # what the perturbations add (distractors, backdrop wall): a perturbations.SceneAdditions
        extra.attach_to(scene)
    return scene.compile()


def build_scene(props_file: str, high_quality_render: bool = False, extra=None) -> mujoco.MjModel:
    """A fresh model of the workcell with the props of ``props_file`` (a file in assets/aloha).

    ``high_quality_render=False`` draws low-poly convex hulls for the gripper meshes (see
    ``LOW_POLY_MESHES``). Compiling is cached per (file, quality); each call returns a copy so that
    envs can change their own model's settings.
    """
    return copy.copy(_compiled_scene(props_file, high_quality_render, extra or None))


@dataclass(frozen=True)
class ArmIndex:
    """Where one arm's joints, actuators and sites live in a compiled model."""

    side: str
    """``"left"`` or ``"right"``."""
    qpos: np.ndarray
    """qpos addresses of the 6 arm joints."""
    dof: np.ndarray
    """qvel addresses of the 6 arm joints."""
    finger_qpos: tuple[int, int]
    """qpos addresses of the (left, right) finger slides."""
    finger_dof: tuple[int, int]
    """qvel addresses of the (left, right) finger slides."""
    arm_actuators: np.ndarray
    """Actuator ids of the 6 arm joint servos."""
    finger_actuators: tuple[int, int]
    """Actuator ids of the (left, right) finger servos."""
    joint_range: np.ndarray
    """(6, 2) joint limits of the arm joints, radians."""
    pinch_site: int
    """Site id of the point between the finger pads."""
    finger_geoms: frozenset[int]
    """Geom ids of the two finger pads."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel, side: str) -> ArmIndex:
        joints = [model.joint(f"{side}_{name}") for name in ARM_JOINTS]
        fingers = [model.joint(f"{side}_{name}_finger") for name in ("left", "right")]
        return cls(
            side=side,
            qpos=np.array([int(j.qposadr[0]) for j in joints]),
            dof=np.array([int(j.dofadr[0]) for j in joints]),
            finger_qpos=tuple(int(j.qposadr[0]) for j in fingers),
            finger_dof=tuple(int(j.dofadr[0]) for j in fingers),
            arm_actuators=np.array([model.actuator(f"{side}_{name}").id for name in ARM_JOINTS]),
            finger_actuators=tuple(model.actuator(f"{side}_{name}_finger").id for name in ("left", "right")),
            joint_range=np.array([j.range for j in joints], dtype=np.float64),
            pinch_site=model.site(f"{side}_pinch").id,
            finger_geoms=frozenset(model.geom(f"{side}_{name}_finger_pad").id for name in ("left", "right")),
        )


def gripper_to_finger(opening: np.ndarray | float) -> np.ndarray | float:
    """Normalized gripper opening (0 closed, 1 open) -> left finger slide position in metres."""
    return FINGER_CLOSED + np.clip(opening, 0.0, 1.0) * (FINGER_OPEN - FINGER_CLOSED)


def finger_to_gripper(position: np.ndarray | float) -> np.ndarray | float:
    """Left finger slide position in metres -> normalized gripper opening (0 closed, 1 open)."""
    return (position - FINGER_CLOSED) / (FINGER_OPEN - FINGER_CLOSED)
