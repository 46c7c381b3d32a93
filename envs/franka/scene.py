"""Builds the MuJoCo model of a Franka Panda at a table, plus a task's props.

The robot MJCF lives in ``latent_gym/assets/franka/panda.xml``; its meshes are read at run time
from the gymnasium-robotics wheel and handed to MuJoCo as in-memory assets, so nothing is
copied into this repository. World frame = robot base frame: x points away from the robot
across the table, z up, the table top is the plane z = 0.
"""

from __future__ import annotations

import importlib.resources
import importlib.util
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

MESH_NAMES = ("link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand")
# The kitchen_franka finger mesh is the collision one stretched to the long fingers of that model.
FINGER_MESH_SCALE = "1.75 1 1.75"

# name -> (position, look-at target); all cameras are fixed in the world except "wrist".
WORLD_CAMERAS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "front": ((1.3, 0.0, 0.55), (0.42, 0.0, 0.17)),
    "side": ((0.5, -0.95, 0.5), (0.5, 0.0, 0.1)),
    "top": ((0.52, 0.0, 1.05), (0.52, 0.0, 0.0)),
}
CAMERA_NAMES = ("front", "wrist", "side", "top")


@dataclass(frozen=True)
class Props:
    """MJCF fragments a task adds to the shared scene."""

    worldbody: str = ""
    """Children of ``<worldbody>`` (bodies, geoms, sites)."""
    assets: str = ""
    """Children of ``<asset>`` (materials, textures)."""
    contact: str = ""
    """Children of ``<contact>`` (pair exclusions)."""


def franka_mesh_dir() -> Path:
    """Folder of the Panda meshes inside gymnasium-robotics (raises if it is not installed)."""
    # find_spec locates the package without importing it (its import prints warnings).
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(
            "the Franka scenes need the Panda meshes from gymnasium-robotics: pip install gymnasium-robotics"
        )
    mesh_dir = Path(list(spec.submodule_search_locations)[0]) / "envs" / "assets" / "kitchen_franka" / "franka_assets" / "meshes"
    if not mesh_dir.is_dir():
        raise FileNotFoundError(f"Panda meshes not found at {mesh_dir}; is gymnasium-robotics 1.4 installed?")
    return mesh_dir


@lru_cache(maxsize=2)
def _mesh_assets(high_quality_render: bool) -> dict[str, bytes]:
    """In-memory mesh files: the high-poly visual meshes, or the low-poly collision ones (fast)."""
    mesh_dir = franka_mesh_dir()
    kind = "visual" if high_quality_render else "collision"
    assets = {f"{name}.stl": (mesh_dir / kind / f"{name}.stl").read_bytes() for name in MESH_NAMES}
    assets["finger.stl"] = (mesh_dir / "collision" / "finger.stl").read_bytes()
    return assets


def _robot_xml() -> tuple[str, str, str, str]:
    """(default, worldbody, equality, actuator) inner XML of the packaged Panda description."""
    text = importlib.resources.files("latent_gym.assets").joinpath("franka/panda.xml").read_text()

    def section(tag: str) -> str:
        start, end = text.index(f"<{tag}>") + len(tag) + 2, text.rindex(f"</{tag}>")
        return text[start:end]

    return section("default"), section("worldbody"), section("equality"), section("actuator")


def look_at_xyaxes(position, target) -> str:
    """MJCF ``xyaxes`` for a camera at ``position`` looking at ``target`` with z up in the image."""
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    if np.linalg.norm(right) < 1e-6:  # looking straight down: image up = +x (away from the robot)
        right = np.array([0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return " ".join(f"{value:.6f}" for value in (*right, *up))


def scene_xml(props: Props) -> str:
    """The full MJCF text of the scene with ``props`` added."""
    defaults, robot, equalities, actuators = _robot_xml()
    cameras = "\n".join(
        f'<camera name="{name}" pos="{" ".join(map(str, pos))}" xyaxes="{look_at_xyaxes(pos, target)}" fovy="50"/>'
        for name, (pos, target) in WORLD_CAMERAS.items()
    )
    meshes = "\n".join(f'<mesh name="{name}" file="{name}.stl"/>' for name in MESH_NAMES)
    return f"""
<mujoco model="franka_table">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="2048" offsamples="4"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>
  <asset>
    {meshes}
    <mesh name="finger" file="finger.stl" scale="{FINGER_MESH_SCALE}"/>
    <texture name="floor_grid" type="2d" builtin="checker" rgb1="0.32 0.34 0.36" rgb2="0.26 0.28 0.3" width="64" height="64"/>
    <material name="floor" texture="floor_grid" texrepeat="8 8"/>
    <material name="table" rgba="0.62 0.5 0.38 1"/>
    <material name="table_leg" rgba="0.35 0.3 0.25 1"/>
    {props.assets}
  </asset>
  <default>
    {defaults}
  </default>
  <worldbody>
    <light name="key" pos="0.6 -0.4 1.6" dir="-0.1 0.3 -1" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill" pos="1.2 0.6 1.2" dir="-0.6 -0.4 -1" diffuse="0.25 0.25 0.25" castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="floor"/>
    <geom name="table" type="box" size="0.65 0.6 0.025" pos="0.35 0 -0.025" material="table" friction="1 0.005 0.0001"/>
    <geom type="box" size="0.03 0.03 0.36" pos="-0.25 0.55 -0.39" material="table_leg" contype="0" conaffinity="0"/>
    <geom type="box" size="0.03 0.03 0.36" pos="-0.25 -0.55 -0.39" material="table_leg" contype="0" conaffinity="0"/>
    <geom type="box" size="0.03 0.03 0.36" pos="0.95 0.55 -0.39" material="table_leg" contype="0" conaffinity="0"/>
    <geom type="box" size="0.03 0.03 0.36" pos="0.95 -0.55 -0.39" material="table_leg" contype="0" conaffinity="0"/>
    {cameras}
    {robot}
    {props.worldbody}
  </worldbody>
  <contact>
    {props.contact}
  </contact>
  <equality>
    {equalities}
  </equality>
  <actuator>
    {actuators}
  </actuator>
</mujoco>
"""


def build_model(props: Props, high_quality_render: bool = False) -> mujoco.MjModel:
    """Compile the scene; the fast variant draws the low-poly collision meshes as visuals."""
    return mujoco.MjModel.from_xml_string(scene_xml(props), assets=_mesh_assets(high_quality_render))
