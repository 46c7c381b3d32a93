"""LIBERO-Plus-style perturbations of latent_gym's MuJoCo tasks: seven axes, integer levels 0-3.

Each axis is an env kwarg (``gym.make("latent_gym/FrankaLiftCube-v0", light=2)``); level 0 is the
unperturbed task. Every draw comes from the axis' own generator, seeded from the reset seed
(``np.random.default_rng([seed, SEED_SALT, axis index])``), never from the task's
``np_random``: a perturbed episode starts from the same task state as the unperturbed one with
the same seed, and an axis changes what it names and nothing else.

| axis | what it changes | physics changed? |
|---|---|---|
| ``camera`` | pose and field of view of the fixed world cameras | no |
| ``robot_init`` | extra uniform noise on the robot's initial joint angles | robot joints only |
| ``noise`` | Gaussian sensor noise added to every rendered image | no |
| ``language`` | the instruction: paraphrases, rewordings, irrelevant context | no |
| ``layout`` | distractor objects on the table; from level 2 the task's loose objects are moved | yes |
| ``light`` | direction, intensity and colour of the lights | no |
| ``background`` | colours of table and floor; from level 2 a backdrop wall, from 3 a floor texture | no |

The magnitudes per level live in :data:`MAGNITUDES` (one frozen dataclass per axis); the docs'
perturbation table is written from them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from functools import lru_cache
from statistics import NormalDist
from typing import Any

import mujoco
import numpy as np

AXES = ("camera", "robot_init", "noise", "language", "layout", "light", "background")
"""The seven perturbation axes, in LIBERO-Plus's order (camera, robot, sensor noise, language,
layout, light, background); the index of an axis salts its generator."""
VISUAL_AXES = ("camera", "noise", "light", "background")
"""Axes that change only pixels: the physics state stays that of level 0."""
MAX_LEVEL = 3
"""Highest level of every axis (0 = unperturbed)."""
SEED_SALT = 0x9E3779B9
"""Mixed into every perturbation seed so its streams differ from the task's own."""


@dataclass(frozen=True)
class PerturbationLevels:
    """The level of each axis for one env (the env kwargs of the same names)."""

    camera: int = 0
    """Offsets of the fixed world cameras' pose and field of view (see :class:`CameraLevel`)."""
    robot_init: int = 0
    """Extra noise on the initial robot joint angles (see :class:`RobotInitLevel`)."""
    noise: int = 0
    """Gaussian sensor noise on every rendered image (see :class:`NoiseLevel`)."""
    language: int = 0
    """Paraphrased and reworded instructions (see :class:`LanguageLevel`)."""
    layout: int = 0
    """Distractor objects and moved task objects (see :class:`LayoutLevel`)."""
    light: int = 0
    """Direction, intensity and colour of the lights (see :class:`LightLevel`)."""
    background: int = 0
    """Table, floor and wall colours and textures (see :class:`BackgroundLevel`)."""

    def __post_init__(self):
        for axis in AXES:
            level = getattr(self, axis)
            if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= MAX_LEVEL:
                raise ValueError(f"perturbation {axis!r} must be an integer level 0..{MAX_LEVEL}, got {level!r}")
            object.__setattr__(self, axis, int(level))

    def active(self) -> dict[str, int]:
        """The axes above level 0, with their levels."""
        return {axis: getattr(self, axis) for axis in AXES if getattr(self, axis)}


# ----------------------------------------------------------------------------- magnitudes
@dataclass(frozen=True)
class CameraLevel:
    """Camera pose offsets, drawn per reset for each camera fixed in the world (wrist cameras stay)."""

    shift: float
    """Each position coordinate moves by U(-shift, shift) metres."""
    tilt_deg: float
    """The view turns by U(0, tilt_deg) degrees about a random axis."""
    fovy_deg: float
    """The vertical field of view changes by U(-fovy_deg, fovy_deg) degrees."""


@dataclass(frozen=True)
class RobotInitLevel:
    """Initial joint noise on top of the task's own (Franka's ``robot_init_noise``)."""

    joint_noise: float
    """Each arm joint starts U(-joint_noise, joint_noise) radians off its home angle."""


@dataclass(frozen=True)
class NoiseLevel:
    """Sensor noise, added to the rendered pixels (a fresh draw every frame, reproducible by seed)."""

    sigma: float
    """Standard deviation of the per-pixel, per-channel Gaussian noise, in grey levels (0-255;
    drawn from a 256-quantile table, so tails stop at 2.9 sigma)."""


@dataclass(frozen=True)
class LanguageLevel:
    """How the instruction is rewritten (the canonical one is ``instructions[0]``)."""

    paraphrase: bool
    """Pick one of the task's paraphrases (``instructions[1:]``) instead of the canonical text."""
    reword: bool
    """Swap words for synonyms and wrap the sentence in a request template."""
    distractor_sentences: int
    """Irrelevant sentences added before or after the instruction."""


@dataclass(frozen=True)
class LayoutLevel:
    """Clutter: distractor objects on the table, and the task's loose objects moved."""

    distractors: int
    """Free distractor objects (boxes and cylinders, 2-3.5 cm, random colours) placed on the table
    at least ``clearance`` from every other object and the robot."""
    object_shift: float
    """Each free-jointed task object moves by up to this many metres in a random xy direction
    (undone for an object that would then overlap another)."""
    clearance: float = 0.04
    """Smallest gap (m) between a distractor and any other object or robot part."""


@dataclass(frozen=True)
class LightLevel:
    """Changes to every light of the scene and the headlight."""

    intensity: float
    """Diffuse and ambient intensities scale by U(1 - intensity, 1 + intensity)."""
    tilt_deg: float
    """Light directions turn by U(0, tilt_deg) degrees about a random axis."""
    tint: float
    """Each colour channel scales by U(1 - tint, 1 + tint)."""


@dataclass(frozen=True)
class BackgroundLevel:
    """Appearance of the table, its legs, the floor and (from level 2) a backdrop wall."""

    jitter: float
    """Each colour channel of table and floor moves by U(-jitter, jitter) (level 1)."""
    random_colours: bool
    """Table, floor and wall colours are drawn uniformly from [0.1, 0.9]^3 instead."""
    backdrop: bool
    """A wall behind the scene (seen by the default camera), in a random colour."""
    textures: bool
    """Table top, backdrop and floor get random patterns (checker, stripes or tiles) in random colours."""


@dataclass(frozen=True)
class AxisMagnitudes:
    """What levels 1..3 of every axis do (index ``level - 1``)."""

    camera: tuple[CameraLevel, CameraLevel, CameraLevel]
    """Camera pose offsets per level."""
    robot_init: tuple[RobotInitLevel, RobotInitLevel, RobotInitLevel]
    """Initial joint noise per level."""
    noise: tuple[NoiseLevel, NoiseLevel, NoiseLevel]
    """Image noise per level."""
    language: tuple[LanguageLevel, LanguageLevel, LanguageLevel]
    """Instruction rewriting per level."""
    layout: tuple[LayoutLevel, LayoutLevel, LayoutLevel]
    """Clutter per level."""
    light: tuple[LightLevel, LightLevel, LightLevel]
    """Lighting changes per level."""
    background: tuple[BackgroundLevel, BackgroundLevel, BackgroundLevel]
    """Background changes per level."""

    def of(self, axis: str, level: int):
        """The magnitude dataclass of ``axis`` at ``level`` (1..3)."""
        if axis not in AXES:
            raise ValueError(f"unknown perturbation axis {axis!r}; axes: {AXES}")
        if not 1 <= level <= MAX_LEVEL:
            raise ValueError(f"perturbation level must be 1..{MAX_LEVEL} here, got {level!r}")
        return getattr(self, axis)[level - 1]


MAGNITUDES = AxisMagnitudes(
    camera=(CameraLevel(0.03, 2.0, 2.0), CameraLevel(0.06, 4.0, 4.0), CameraLevel(0.10, 7.0, 6.0)),
    robot_init=(RobotInitLevel(0.05), RobotInitLevel(0.10), RobotInitLevel(0.18)),
    noise=(NoiseLevel(4.0), NoiseLevel(9.0), NoiseLevel(18.0)),
    language=(LanguageLevel(True, False, 0), LanguageLevel(True, True, 0), LanguageLevel(True, True, 2)),
    layout=(LayoutLevel(2, 0.0), LayoutLevel(4, 0.02), LayoutLevel(6, 0.04)),
    light=(LightLevel(0.2, 15.0, 0.05), LightLevel(0.4, 30.0, 0.15), LightLevel(0.6, 50.0, 0.3)),
    background=(
        BackgroundLevel(0.12, False, False, False),
        BackgroundLevel(0.0, True, True, False),
        BackgroundLevel(0.0, True, True, True),
    ),
)
"""The documented magnitudes of every axis and level."""


def describe_level(axis: str, level: int) -> str:
    """One perturbation-table sentence (docs/tasks.md) for ``axis`` at ``level``."""
    if level == 0:
        return "none"
    m = MAGNITUDES.of(axis, level)
    if axis == "camera":
        return f"position +-{m.shift * 100:g} cm per axis, view turned <= {m.tilt_deg:g} deg, fov +-{m.fovy_deg:g} deg"
    if axis == "robot_init":
        return f"arm joints +-{m.joint_noise:g} rad (uniform) on top of the default noise"
    if axis == "noise":
        return f"Gaussian pixel noise, sigma {m.sigma:g} grey levels"
    if axis == "language":
        parts = ["a paraphrase"] + (["synonyms + request template"] if m.reword else [])
        if m.distractor_sentences:
            parts.append(f"{m.distractor_sentences} irrelevant sentences")
        return ", ".join(parts)
    if axis == "layout":
        text = f"{m.distractors} distractor objects"
        return text + (f", task objects moved <= {m.object_shift * 100:g} cm" if m.object_shift else "")
    if axis == "light":
        return f"intensity x(1+-{m.intensity:g}), direction turned <= {m.tilt_deg:g} deg, colour x(1+-{m.tint:g})"
    parts = [f"table/floor colour +-{m.jitter:g} per channel"] if not m.random_colours else ["random table/floor colours"]
    if m.backdrop:
        parts.append("backdrop wall in a random colour")
    if m.textures:
        parts.append("random textures on table top, wall and floor")
    return ", ".join(parts)


# ------------------------------------------------------------------------------ generators
def axis_generators(seed: int | None) -> dict[str, np.random.Generator]:
    """One generator per axis, from the reset seed (fresh OS entropy when ``seed`` is None)."""
    base = np.random.SeedSequence().entropy if seed is None else int(seed)
    return {axis: np.random.default_rng([base, SEED_SALT, index]) for index, axis in enumerate(AXES)}


def random_rotation_quat(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    """Quaternion (w x y z) of a rotation by U(0, max_deg) degrees about a uniformly random axis."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(rng.uniform(0.0, max_deg))
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    return quat


# -------------------------------------------------------------------------------- language
_SYNONYMS: dict[str, tuple[str, ...]] = {
    "pick up": ("grab", "take"),
    "lift": ("raise", "pick up"),
    "put": ("place", "set"),
    "place": ("put", "set"),
    "open": ("pull open",),
    "close": ("shut", "push closed"),
    "block": ("cube",),
    "cube": ("block",),
    "bowl": ("dish",),
    "plate": ("dish",),
    "table": ("tabletop",),
    "move": ("shift",),
    "press": ("push down",),
    "turn": ("twist",),
    "into": ("inside",),
    "on top of": ("onto",),
}
_SYNONYM_PATTERN = re.compile(r"\b(" + "|".join(sorted(map(re.escape, _SYNONYMS), key=len, reverse=True)) + r")\b", re.I)
_TEMPLATES = (
    "Please {}.",
    "Robot, {}.",
    "Your task: {}.",
    "Can you {}?",
    "I need you to {}.",
    "Go ahead and {}.",
    "{}, please.",
)
_DISTRACTOR_SENTENCES = (
    "The lab lights were replaced last week.",
    "There is no rush.",
    "Someone left a coffee mug in the kitchen.",
    "The weather outside is cloudy today.",
    "Ignore the noise from the hallway.",
    "This is the third task of the morning.",
    "The camera was cleaned yesterday.",
)


def _bare(sentence: str) -> str:
    """The sentence without its final punctuation and with a lower-case first letter."""
    text = sentence.strip().rstrip(".!?")
    return text[:1].lower() + text[1:] if text[:1].isupper() and not text[1:2].isupper() else text


def reword_instruction(instructions: tuple[str, ...], level: int, rng: np.random.Generator) -> str:
    """The instruction of the ``language`` perturbation at ``level`` (0 = the canonical one)."""
    if not instructions:
        raise ValueError("the task declares no instructions to perturb")
    if level == 0:
        return instructions[0]
    magnitude: LanguageLevel = MAGNITUDES.of("language", level)
    choices = instructions[1:] or instructions
    text = choices[int(rng.integers(len(choices)))] if magnitude.paraphrase else instructions[0]
    if magnitude.reword:

        def swap(match: re.Match) -> str:
            options = _SYNONYMS[match.group(0).lower()]
            return options[int(rng.integers(len(options)))] if rng.random() < 0.6 else match.group(0)

        body = _SYNONYM_PATTERN.sub(swap, _bare(text))
        template = _TEMPLATES[int(rng.integers(len(_TEMPLATES)))]
        text = template.format(body)
        text = text[:1].upper() + text[1:]
    for _ in range(magnitude.distractor_sentences):
        extra = _DISTRACTOR_SENTENCES[int(rng.integers(len(_DISTRACTOR_SENTENCES)))]
        text = f"{extra} {text}" if rng.random() < 0.5 else f"{text} {extra}"
    return text


# ------------------------------------------------------------------------------ MJCF parts
DISTRACTOR_PREFIX = "distractor_"
BACKDROP_NAME = "perturbation_backdrop"
PATTERN_NAME = "perturbation_pattern"
PATTERN_SIZE = 64
_DISTRACTOR_SHAPES = (
    ("box", (0.025, 0.02, 0.02)),
    ("cylinder", (0.022, 0.03)),
    ("box", (0.018, 0.03, 0.025)),
    ("cylinder", (0.03, 0.02)),
    ("box", (0.035, 0.02, 0.015)),
    ("cylinder", (0.018, 0.035)),
)


def distractor_half_height(index: int) -> float:
    """Half height (m) of distractor ``index``: its centre rests this far above the table."""
    kind, size = _DISTRACTOR_SHAPES[index % len(_DISTRACTOR_SHAPES)]
    return size[2] if kind == "box" else size[1]


@dataclass(frozen=True)
class SceneAdditions:
    """MJCF that the ``layout`` and ``background`` perturbations add to a task's scene."""

    assets: str = ""
    """Children of ``<asset>`` (the pattern texture and material of ``background`` 3)."""
    worldbody: str = ""
    """Children of ``<worldbody>`` (distractor bodies, the backdrop wall)."""

    def __bool__(self) -> bool:
        return bool(self.assets or self.worldbody)

    def attach_to(self, spec: mujoco.MjSpec) -> None:
        """Add the same to an ``MjSpec`` (task families that build their scene with MjSpec).

        The pattern texture and material are added through the spec API: attaching a child spec
        that carries textures to a scene that has its own breaks MuJoCo 3.3's texture ids.
        """
        if self.assets:
            texture = spec.add_texture()
            texture.name, texture.type, texture.builtin = (
                PATTERN_NAME,
                mujoco.mjtTexture.mjTEXTURE_2D,
                mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            )
            texture.width = texture.height = PATTERN_SIZE
            texture.rgb1, texture.rgb2 = (0.7, 0.7, 0.7), (0.4, 0.4, 0.4)
            material = spec.add_material()
            material.name, material.texrepeat, material.texuniform = PATTERN_NAME, (3.0, 3.0), True
            textures = list(material.textures)
            textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = PATTERN_NAME
            material.textures = textures
        if self.worldbody:
            extra = mujoco.MjSpec.from_string(f"<mujoco><worldbody>{self.worldbody}</worldbody></mujoco>")
            frame = spec.worldbody.add_frame()
            for body in list(extra.worldbody.bodies):
                frame.attach_body(body, "", "")


def scene_additions(levels: PerturbationLevels, backdrop: tuple[tuple[float, ...], tuple[float, ...]] | None) -> SceneAdditions:
    """What ``layout`` and ``background`` add to the scene at ``levels`` (empty at level 0).

    ``backdrop``: (centre, half size) of the task family's backdrop wall box.
    """
    parts, assets = [], ""
    if levels.layout:
        count = MAGNITUDES.of("layout", levels.layout).distractors
        for index in range(count):
            kind, size = _DISTRACTOR_SHAPES[index % len(_DISTRACTOR_SHAPES)]
            name = f"{DISTRACTOR_PREFIX}{index}"
            parts.append(
                # Built below the table (placed at every reset): a far-away build pose would grow the
                # model's extent and with it the renderer's near clipping plane.
                f'<body name="{name}" pos="0 0 {-0.3 - 0.08 * index:.2f}"><freejoint name="{name}"/>'
                f'<geom name="{name}" type="{kind}" size="{" ".join(map(str, size))}" mass="0.08" '
                f'rgba="0.5 0.5 0.5 1" friction="1 0.005 0.0001"/></body>'
            )
    background = MAGNITUDES.of("background", levels.background) if levels.background else None
    if background is not None and background.textures:
        assets = (
            f'<texture name="{PATTERN_NAME}" type="2d" builtin="checker" rgb1="0.7 0.7 0.7" rgb2="0.4 0.4 0.4" '
            f'width="{PATTERN_SIZE}" height="{PATTERN_SIZE}"/>'
            f'<material name="{PATTERN_NAME}" texture="{PATTERN_NAME}" texrepeat="3 3" texuniform="true"/>'
        )
    if background is not None and background.backdrop and backdrop is not None:
        centre, half = backdrop
        # With textures the wall wears the pattern material (which also carries it into the model).
        look = f'material="{PATTERN_NAME}"' if background.textures else 'rgba="0.6 0.6 0.6 1"'
        parts.append(
            f'<body name="{BACKDROP_NAME}" pos="{" ".join(map(str, centre))}"><geom name="{BACKDROP_NAME}" type="box" '
            f'size="{" ".join(map(str, half))}" {look} contype="0" conaffinity="0"/></body>'
        )
    return SceneAdditions(assets, "\n".join(parts))


# ------------------------------------------------------------------------- applying them
def _names(model: mujoco.MjModel, kind: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, kind, index) or "" for index in range(count)]


class PerturbationState:
    """The defaults a perturbed env's model started with, and the code that changes them per reset."""

    def __init__(self, model: mujoco.MjModel, levels: PerturbationLevels):
        self.levels = levels
        self.cameras = np.flatnonzero(model.cam_bodyid == 0)
        """Cameras fixed in the world (the ones ``camera`` moves)."""
        self.cam_pos, self.cam_quat, self.cam_fovy = model.cam_pos.copy(), model.cam_quat.copy(), model.cam_fovy.copy()
        self.light = {name: getattr(model, name).copy() for name in ("light_dir", "light_diffuse", "light_ambient")}
        self.headlight = (model.vis.headlight.ambient.copy(), model.vis.headlight.diffuse.copy())
        geom_names = _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
        body_of_geom = model.geom_bodyid
        self.distractor_bodies = [
            i for i, n in enumerate(_names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)) if n.startswith(DISTRACTOR_PREFIX)
        ]
        distractor_set = set(self.distractor_bodies)
        self.distractor_geoms = [int(np.flatnonzero(body_of_geom == body)[0]) for body in self.distractor_bodies]
        self.distractor_qpos = [int(model.jnt_qposadr[model.body_jntadr[body]]) for body in self.distractor_bodies]
        background = [i for i, n in enumerate(geom_names) if n.startswith(("table", "floor")) or n == BACKDROP_NAME]
        # Unnamed geoms that share a table/floor material (Franka's table legs) count as background too.
        material_names = _names(model, mujoco.mjtObj.mjOBJ_MATERIAL, model.nmat)
        background_materials = {i for i, n in enumerate(material_names) if n.startswith(("table", "floor"))}
        background += [i for i in range(model.ngeom) if model.geom_matid[i] in background_materials and i not in background]
        self.background_geoms = sorted(set(background))
        self.geom_rgba, self.mat_rgba = model.geom_rgba.copy(), model.mat_rgba.copy()
        # Geoms a distractor must keep clear of: everything but the world's static geoms, the
        # table/floor/backdrop and the distractors themselves.
        self.obstacle_geoms = [
            i for i in range(model.ngeom)
            if body_of_geom[i] != 0 and i not in self.background_geoms and body_of_geom[i] not in distractor_set
            and model.geom_contype[i] | model.geom_conaffinity[i]
        ]  # fmt: skip
        self.loose_bodies = [
            int(model.jnt_bodyid[j]) for j in range(model.njnt)
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and int(model.jnt_bodyid[j]) not in distractor_set
        ]  # fmt: skip
        self.pattern_material = material_names.index(PATTERN_NAME) if PATTERN_NAME in material_names else -1
        self.textured_geoms = [i for i, n in enumerate(geom_names) if n in ("table", BACKDROP_NAME)]
        """Geoms that wear the pattern material at the textures level (table top, backdrop)."""
        self.geom_matid = model.geom_matid.copy()
        pattern_textures = (
            [] if self.pattern_material < 0 else [int(t) for t in np.atleast_1d(model.mat_texid[self.pattern_material]) if t >= 0]
        )
        self.patterned_textures = self._floor_textures(model, material_names) + pattern_textures
        """Textures the textures level rewrites each reset (the floor's and the pattern material's)."""
        self.changed_textures: list[int] = []
        """Textures rewritten at the last reset (the renderer must upload them again)."""

    @staticmethod
    def _tex_slice(model: mujoco.MjModel, tex: int) -> slice:
        start = int(model.tex_adr[tex])
        return slice(start, start + int(model.tex_height[tex] * model.tex_width[tex] * model.tex_nchannel[tex]))

    @staticmethod
    def _floor_textures(model: mujoco.MjModel, material_names: list[str]) -> list[int]:
        textures = []
        for mat, name in enumerate(material_names):
            if name.startswith("floor"):
                ids = np.atleast_1d(model.mat_texid[mat])
                textures += [int(t) for t in ids if t >= 0 and model.tex_nchannel[t] == 3]
        return sorted(set(textures))

    # ------------------------------------------------------------------ per-reset changes
    def apply_appearance(self, model: mujoco.MjModel, rngs: dict[str, np.random.Generator]) -> None:
        """Camera, light and background changes for a new episode (model fields only)."""
        levels = self.levels
        if levels.camera:
            self._apply_camera(model, rngs["camera"], MAGNITUDES.of("camera", levels.camera))
        if levels.light:
            self._apply_light(model, rngs["light"], MAGNITUDES.of("light", levels.light))
        if levels.background:
            self._apply_background(model, rngs["background"], MAGNITUDES.of("background", levels.background))

    def _apply_camera(self, model, rng, m: CameraLevel) -> None:
        for cam in self.cameras:
            model.cam_pos[cam] = self.cam_pos[cam] + rng.uniform(-m.shift, m.shift, 3)
            quat = np.empty(4)
            mujoco.mju_mulQuat(quat, self.cam_quat[cam], random_rotation_quat(rng, m.tilt_deg))
            model.cam_quat[cam] = quat
            model.cam_fovy[cam] = self.cam_fovy[cam] + rng.uniform(-m.fovy_deg, m.fovy_deg)

    def _apply_light(self, model, rng, m: LightLevel) -> None:
        scale = rng.uniform(1 - m.intensity, 1 + m.intensity)
        tint = rng.uniform(1 - m.tint, 1 + m.tint, 3)
        factor = scale * tint
        for light in range(model.nlight):
            direction = np.empty(3)
            mujoco.mju_rotVecQuat(direction, self.light["light_dir"][light], random_rotation_quat(rng, m.tilt_deg))
            if direction[2] > -0.2:  # keep the light shining downwards
                direction[2] = -0.2
            model.light_dir[light] = direction / np.linalg.norm(direction)
            model.light_diffuse[light] = np.clip(self.light["light_diffuse"][light] * factor, 0, 1)
            model.light_ambient[light] = np.clip(self.light["light_ambient"][light] * factor, 0, 1)
        ambient, diffuse = self.headlight
        model.vis.headlight.ambient = np.clip(ambient * factor, 0, 1)
        model.vis.headlight.diffuse = np.clip(diffuse * factor, 0, 1)

    def _apply_background(self, model, rng, m: BackgroundLevel) -> None:
        model.geom_rgba[:] = self.geom_rgba
        model.geom_matid[:] = self.geom_matid
        model.mat_rgba[:] = self.mat_rgba
        for geom in self.background_geoms:
            material = int(model.geom_matid[geom])
            current = (self.mat_rgba[material] if material >= 0 else self.geom_rgba[geom])[:3]
            colour = (
                rng.uniform(0.1, 0.9, 3) if m.random_colours else np.clip(current + rng.uniform(-m.jitter, m.jitter, 3), 0, 1)
            )
            if material >= 0:
                model.mat_rgba[material, :3] = colour
            else:
                model.geom_rgba[geom, :3] = colour
        self.changed_textures = []
        if not m.textures:
            return
        if self.pattern_material >= 0:
            model.geom_matid[self.textured_geoms] = self.pattern_material
            model.mat_rgba[self.pattern_material] = (1.0, 1.0, 1.0, 1.0)
        for tex in self.patterned_textures:
            height, width = int(model.tex_height[tex]), int(model.tex_width[tex])
            model.tex_data[self._tex_slice(model, tex)] = _random_pattern(rng, height, width).reshape(-1)
            self.changed_textures.append(tex)
        for geom in self.background_geoms:  # show the patterns' own colours
            material = int(model.geom_matid[geom])
            if material >= 0 and set(np.atleast_1d(model.mat_texid[material]).tolist()) & set(self.patterned_textures):
                model.mat_rgba[material, :3] = 1.0

    def apply_layout(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator, region) -> None:
        """Move the loose task objects and place the distractors (after the task's own reset)."""
        if not self.levels.layout:
            return
        m: LayoutLevel = MAGNITUDES.of("layout", self.levels.layout)
        mujoco.mj_kinematics(model, data)
        if m.object_shift:
            for body in self.loose_bodies:
                address = int(model.jnt_qposadr[model.body_jntadr[body]])
                before = data.qpos[address : address + 2].copy()
                angle, radius = rng.uniform(0, 2 * np.pi), m.object_shift * np.sqrt(rng.uniform())
                data.qpos[address : address + 2] = before + radius * np.array([np.cos(angle), np.sin(angle)])
                mujoco.mj_kinematics(model, data)
                geoms = np.flatnonzero(model.geom_bodyid == body)
                others = [g for g in self.obstacle_geoms if model.geom_bodyid[g] != body]
                if self._too_close(model, data, geoms, others, 0.0):
                    data.qpos[address : address + 2] = before
                    mujoco.mj_kinematics(model, data)
        (x_low, x_high), (y_low, y_high) = region
        placed: list[int] = []
        for index, (geom, address) in enumerate(zip(self.distractor_geoms, self.distractor_qpos)):
            model.geom_rgba[geom] = (*rng.uniform(0.05, 0.95, 3), 1.0)
            half_height = distractor_half_height(index)
            for _ in range(60):
                yaw = rng.uniform(-np.pi, np.pi)
                data.qpos[address : address + 7] = (
                    rng.uniform(x_low, x_high), rng.uniform(y_low, y_high), half_height + 0.001,
                    np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2),
                )  # fmt: skip
                mujoco.mj_kinematics(model, data)
                if not self._too_close(model, data, [geom], self.obstacle_geoms + placed, m.clearance):
                    placed.append(geom)
                    break
            else:  # no free spot: park it far away, out of every camera's view
                data.qpos[address : address + 7] = (100.0 + 2 * index, 100.0, half_height, 1.0, 0.0, 0.0, 0.0)
        for body in self.distractor_bodies:
            start = int(model.jnt_dofadr[model.body_jntadr[body]])
            data.qvel[start : start + 6] = 0.0

    @staticmethod
    def _too_close(model, data, geoms, others, clearance: float) -> bool:
        fromto = np.zeros(6)
        for geom in geoms:
            for other in others:
                if mujoco.mj_geomDistance(model, data, int(geom), int(other), clearance + 0.01, fromto) < clearance:
                    return True
        return False


def _random_pattern(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """An (H, W, 3) uint8 texture: a checker, stripes or random tiles in random colours."""
    colours = rng.integers(20, 236, size=(2, 3))
    cell = int(rng.choice([4, 8, 16]))
    rows, cols = np.arange(height)[:, None] // cell, np.arange(width)[None, :] // cell
    kind = int(rng.integers(3))
    if kind == 0:
        mask = (rows + cols) % 2
    elif kind == 1:
        mask = np.broadcast_to(cols % 2, (height, width))
    else:
        tiles = rng.integers(0, 2, size=(height // cell + 1, width // cell + 1))
        mask = tiles[rows, cols]
    return colours[np.asarray(mask, dtype=int)].astype(np.uint8)


@lru_cache(maxsize=8)
def _noise_tables(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """(positive part, negative part) as uint8 lookup tables of 256 equiprobable Gaussian values.

    Entry ``i`` is the ``(i + 0.5) / 256`` quantile of N(0, sigma^2), rounded: a random byte then
    indexes a Gaussian sample (tails cut at 2.9 sigma).
    """
    quantiles = np.array([NormalDist().inv_cdf((i + 0.5) / 256) for i in range(256)]) * sigma
    values = np.round(quantiles)
    return np.clip(values, 0, 255).astype(np.uint8), np.clip(-values, 0, 255).astype(np.uint8)


def add_sensor_noise(image: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """``image`` (HxWx3 uint8) plus Gaussian noise of std ``sigma`` grey levels, as a new uint8 array.

    One random byte per pixel and channel picks a quantile of the Gaussian (see
    :func:`_noise_tables`); OpenCV's saturating add/subtract clip at 0 and 255. About 8x faster
    than drawing float normals, so a noisy frame costs a fraction of a render.
    """
    import cv2

    positive, negative = _noise_tables(float(sigma))
    index = np.frombuffer(rng.bytes(image.size), np.uint8).reshape(image.shape)
    return cv2.subtract(cv2.add(np.ascontiguousarray(image), cv2.LUT(index, positive)), cv2.LUT(index, negative))


def levels_from_kwargs(kwargs: dict[str, Any]) -> PerturbationLevels:
    """:class:`PerturbationLevels` from env kwargs of the axis names (others are ignored)."""
    return PerturbationLevels(**{f.name: kwargs[f.name] for f in fields(PerturbationLevels) if f.name in kwargs})
