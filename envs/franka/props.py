"""MJCF fragments of the task objects: cubes, bowls, a cabinet with one drawer, buttons and a goal marker.

All low-poly primitives (boxes, cylinders, capsules): they render fast on CPU and collide cheaply.
"""

from __future__ import annotations

import numpy as np

from latent_gym.envs.franka.scene import Props


def _rgba(color) -> str:
    return " ".join(f"{c:g}" for c in color)


def cube(name: str, half_size: float, color, mass: float = 0.05) -> Props:
    """A free box of side ``2 * half_size`` metres."""
    return Props(
        worldbody=f"""
    <body name="{name}" pos="0.5 0 {half_size}">
      <freejoint name="{name}_free"/>
      <geom name="{name}_geom" type="box" size="{half_size} {half_size} {half_size}" rgba="{_rgba(color)}"
            mass="{mass}" friction="1.2 0.02 0.001" condim="4"/>
    </body>"""
    )


def _wall_ring(
    name: str | None,
    inner_radius: float,
    thickness: float,
    half_width: float,
    bottom: float,
    height: float,
    walls: int,
    color,
    mass: float,
    extra: str = "",
) -> list[str]:
    """``walls`` thin wall boxes in a ring around the z axis from ``bottom`` up by ``height`` (a
    bowl's side), sharing ``mass``; named ``{name}_wall<i>`` when ``name`` is given."""
    radius = inner_radius + thickness / 2
    geoms = []
    for index in range(walls):
        angle = 2 * np.pi * index / walls
        label = f'name="{name}_wall{index}" ' if name else ""
        geoms.append(
            f'<geom {label}type="box" size="{thickness / 2} {half_width:.4f} {height / 2:.4f}" '
            f'pos="{radius * np.cos(angle):.4f} {radius * np.sin(angle):.4f} {bottom + height / 2:.4f}" '
            f'euler="0 0 {angle:.4f}" rgba="{_rgba(color)}" mass="{mass / walls:.4f}"{extra}/>'
        )
    return geoms


def bowl(name: str, inner_radius: float, height: float, color, walls: int = 14, mass: float = 0.4) -> Props:
    """A flat-bottomed bowl built from a disc and a ring of thin wall boxes.

    It has no joint (tasks place it by moving its body): a free bowl resting on the table would
    add some 60 contacts to every physics step for no behaviour the tasks need.
    """
    thickness = 0.006
    half_width = 1.15 * (inner_radius + thickness) * np.tan(np.pi / walls)
    geoms = [
        f'<geom name="{name}_base" type="cylinder" size="{inner_radius + thickness} 0.004" pos="0 0 0.004" '
        f'rgba="{_rgba(color)}" mass="{mass / 2}"/>'
    ]
    geoms += _wall_ring(None, inner_radius, thickness, half_width, 0.0, height, walls, color, mass / 2)
    body = "\n      ".join(geoms)
    return Props(
        worldbody=f"""
    <body name="{name}" pos="0.5 0.2 0">
      {body}
    </body>"""
    )


def free_bowl(name: str, inner_radius: float, height: float, color, walls: int = 10, mass: float = 0.04) -> Props:
    """A bowl that can be picked up by its rim: a free body with ``walls`` wall boxes on a base.

    The base collides as a square inscribed in the drawn disc (box contacts are stable, a
    cylinder resting on another cylinder rocks on a single contact point), and the walls stand on
    the base so that only the base touches the table.
    """
    thickness, base = 0.008, 0.006
    outer = inner_radius + thickness
    half_width = 1.15 * outer * np.tan(np.pi / walls)
    square = outer / np.sqrt(2)
    geoms = [
        (
            f'<geom name="{name}_base" type="box" size="{square:.4f} {square:.4f} {base / 2}" pos="0 0 {base / 2}" '
            f'group="3" mass="{mass / 2}" friction="1 0.02 0.001"/>'
        ),
        (
            f'<geom type="cylinder" size="{outer:.4f} {base / 2}" pos="0 0 {base / 2}" rgba="{_rgba(color)}" '
            'contype="0" conaffinity="0" mass="0"/>'
        ),
    ]
    geoms += _wall_ring(
        name,
        inner_radius,
        thickness,
        half_width,
        base,
        height - base,
        walls,
        color,
        mass / 2,
        extra=' friction="1.2 0.02 0.001" condim="4"',
    )
    body = "\n      ".join(geoms)
    return Props(
        worldbody=f"""
    <body name="{name}" pos="0.5 -0.2 0">
      <freejoint name="{name}_free"/>
      {body}
    </body>"""
    )


def button(name: str, color, radius: float = 0.025, housing_height: float = 0.03, travel: float = 0.015) -> Props:
    """A push button: a fixed square housing with a round cap on a sprung vertical slide.

    The cap's slide joint ``{name}_press`` reads 0 up and ``travel`` fully pressed; its spring
    returns it when released (preloaded 5 mm, so the cap's own weight does not sag it off the stop).
    """
    housing = radius + 0.012
    cap_height = 0.012
    return Props(
        worldbody=f"""
    <body name="{name}" pos="0.5 0 0">
      <geom name="{name}_housing" type="box" size="{housing} {housing} {housing_height / 2}" pos="0 0 {housing_height / 2}"
            rgba="0.2 0.2 0.22 1"/>
      <body name="{name}_cap" pos="0 0 {housing_height + cap_height / 2}">
        <joint name="{name}_press" type="slide" axis="0 0 -1" range="0 {travel}" stiffness="60" springref="-0.005"
               damping="2" armature="0.01"/>
        <geom name="{name}_cap_geom" type="cylinder" size="{radius} {cap_height / 2}" rgba="{_rgba(color)}" mass="0.02"/>
      </body>
    </body>""",
        # The cap slides inside the housing; their contact would only fight the joint.
        contact=f'<exclude body1="{name}" body2="{name}_cap"/>',
    )


def goal_marker(name: str, radius: float, color) -> Props:
    """A flat disc on the table that marks a goal region (drawn only: nothing collides with it)."""
    return Props(
        worldbody=f"""
    <body name="{name}" pos="0.5 0 0">
      <geom name="{name}_disc" type="cylinder" size="{radius} 0.001" pos="0 0 0.001" rgba="{_rgba(color)}"
            contype="0" conaffinity="0"/>
    </body>"""
    )


# Cabinet geometry (metres). In the cabinet frame the drawer slides out along -x; the cabinet is
# turned so that this is -y in the world, which the front camera sees side-on.
CABINET_HALF = (0.12, 0.16, 0.08)
"""Half extents (depth x, width y, height z) of the cabinet body."""
DRAWER_TRAVEL = 0.16
HANDLE_HEIGHT = 0.125
CABINET_YAW = np.pi / 2
"""Cabinet yaw in the world: its front (-x in its frame) faces the world -y direction."""
HANDLE_STANDOFF = 0.06
"""How far the handle bar stands in front of the drawer face."""


def cabinet(name: str = "cabinet") -> Props:
    """A fixed cabinet (placed by moving its body) with a sliding drawer and a bar handle."""
    hx, hy, hz = CABINET_HALF
    wall = 0.01
    wood = "0.55 0.36 0.24 1"
    front = "0.75 0.2 0.16 1"
    drawer_hx, drawer_hy, drawer_hz = hx - wall, hy - 2 * wall, hz - 2 * wall
    handle_z = HANDLE_HEIGHT - hz  # in the drawer frame, whose origin is at the cabinet centre height
    return Props(
        worldbody=f"""
    <body name="{name}" pos="0.5 0.25 {hz}" euler="0 0 {CABINET_YAW}">
      <geom type="box" size="{hx} {hy} {wall}" pos="0 0 {hz - wall}" rgba="{wood}"/>
      <geom type="box" size="{hx} {hy} {wall}" pos="0 0 {-hz + wall}" rgba="{wood}"/>
      <geom type="box" size="{hx} {wall} {hz}" pos="0 {hy - wall} 0" rgba="{wood}"/>
      <geom type="box" size="{hx} {wall} {hz}" pos="0 {-hy + wall} 0" rgba="{wood}"/>
      <geom type="box" size="{wall} {hy} {hz}" pos="{hx - wall} 0 0" rgba="{wood}"/>
      <body name="{name}_drawer">
        <joint name="{name}_drawer_slide" type="slide" axis="-1 0 0" range="0 {DRAWER_TRAVEL}" damping="8" armature="0.2"/>
        <geom name="{name}_drawer_front" type="box" size="{wall} {hy - wall} {hz - wall}" pos="{-hx + wall} 0 0"
              rgba="{front}" mass="0.3"/>
        <geom type="box" size="{drawer_hx - wall} {drawer_hy} {wall / 2}" pos="0 0 {-drawer_hz}" rgba="{wood}" mass="0.2"/>
        <geom type="box" size="{drawer_hx - wall} {wall / 2} {drawer_hz / 2}" pos="0 {drawer_hy} {-drawer_hz / 2}" rgba="{wood}" mass="0.05"/>
        <geom type="box" size="{drawer_hx - wall} {wall / 2} {drawer_hz / 2}" pos="0 {-drawer_hy} {-drawer_hz / 2}" rgba="{wood}" mass="0.05"/>
        <geom type="box" size="{wall / 2} {drawer_hy} {drawer_hz / 2}" pos="{drawer_hx - wall} 0 {-drawer_hz / 2}" rgba="{wood}" mass="0.05"/>
        <geom type="capsule" size="0.007" fromto="{-hx} 0.05 {handle_z} {-hx - HANDLE_STANDOFF} 0.05 {handle_z}" rgba="0.8 0.8 0.82 1" mass="0.01"/>
        <geom type="capsule" size="0.007" fromto="{-hx} -0.05 {handle_z} {-hx - HANDLE_STANDOFF} -0.05 {handle_z}" rgba="0.8 0.8 0.82 1" mass="0.01"/>
        <geom name="{name}_handle" type="capsule" size="0.01" fromto="{-hx - HANDLE_STANDOFF} 0.07 {handle_z} {-hx - HANDLE_STANDOFF} -0.07 {handle_z}"
              rgba="0.85 0.85 0.88 1" friction="1.5 0.02 0.001" condim="4" mass="0.02"/>
        <site name="{name}_handle_site" pos="{-hx - HANDLE_STANDOFF} 0 {handle_z}" size="0.005" group="4"/>
      </body>
    </body>""",
        # The drawer runs on its slide joint; contacts with the shell would only add friction.
        contact=f'<exclude body1="{name}" body2="{name}_drawer"/>',
    )


def combine(*parts: Props) -> Props:
    """Concatenate several prop fragments."""
    return Props(
        worldbody="\n".join(p.worldbody for p in parts),
        assets="\n".join(p.assets for p in parts),
        contact="\n".join(p.contact for p in parts),
    )
