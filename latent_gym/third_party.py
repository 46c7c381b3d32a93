"""Third-party suites in the form latent_gym's wrappers expect.

Each ``make_*`` returns a Gymnasium env whose observation is ``{"pixels": HxWx3 uint8 of side
image_size, "state": the suite's own observation}`` and whose info has a bool
``"is_success"``, so ``AnnotateLatentActions``, ``ScoreLatentActions``, ``LatentActionSpace``
and ``RecordFramePairs`` treat it like a latent_gym task:

- :func:`make_metaworld`: Meta-World ``Meta-World/MT1`` (frames flipped upright; ``reset(seed=s)``
  gives the same initial state whatever ran before; success from ``info["success"]``); its
  scripted policies are ``metaworld.policies.ENV_POLICY_MAP``.
- :func:`make_franka_kitchen`: gymnasium-robotics ``FrankaKitchen-v1`` (success when every
  task in ``tasks_to_complete`` is done; fast render settings).
- :func:`make_gym_aloha`: gym-aloha ``gym_aloha/AlohaTransferCube-v0`` (its 480x640 ``top``
  image resized to a square; gym-aloha's own obs size arguments are ignored by its renderer).
- :func:`make_robosuite`: a robosuite 1.5 task (``Lift``, ``Door``, ...) with one single-arm robot
  under OSC_POSE, 7-dim end-effector deltas; the robot's proprioception as state; success from
  the task's own check; frames drawn upright by our renderer (robosuite's own camera
  observations are bottom row first). robosuite is installed apart, see :data:`ROBOSUITE_INSTALL`.

Every adapter takes ``obs_type`` (``"pixels"``: the frame alone; ``"pixels_state"``, the default:
the state under ``state``; ``"pixels_agent_pos"``: under ``agent_pos``, LeRobot's name) and puts
the task's name as the suite writes it in ``info["instruction"]`` at reset (``"reach-v3"``,
``"microwave and kettle"``, ``"transfer_cube"``, ``"Lift"``).

Importing latent_gym registers the adapters as Gymnasium ids under ``latent_gym_third_party/``
(:func:`register_third_party_envs`; :data:`THIRD_PARTY_IDS` lists them), so evaluation, ``latent-gym
collect`` and a study's ``[tasks]`` can name them. Registering imports none of the suites: an id whose
package is missing fails at ``gym.make`` with the command that installs it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from latent_gym.config_checks import is_int
from latent_gym.observations import PIXEL_OBS_TYPES, STATE_KEY_BY_OBS_TYPE

# MuJoCo, OpenCV and the suites are imported where an adapter is made: importing latent_gym imports this
# module to register the ids, and must stay fast.


def _import(module: str, package: str, install: str | None = None):
    """``module``, or an ImportError naming the command that installs it (``pip install package``
    unless ``install`` gives another)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as error:
        command = install or f"pip install {package}"
        raise ImportError(f"{module} is not importable ({error}); install it with `{command}`") from error


def _check_arguments(
    maker: str,
    image_size: Any,
    obs_type: Any = "pixels_state",
    render_mode: Any = None,
    **named: tuple[Any, type | tuple[type, ...]],
) -> None:
    """Name a bad argument of ``maker`` here, before the suite fails on it somewhere deep inside."""
    if not is_int(image_size, 8):
        raise ValueError(f"{maker}: image_size must be an integer >= 8, got {image_size!r}")
    if obs_type not in PIXEL_OBS_TYPES:
        raise ValueError(f"{maker}: obs_type must be one of {PIXEL_OBS_TYPES} (the adapters observe pixels), got {obs_type!r}")
    if render_mode not in (None, "rgb_array"):
        # The frames are drawn every step whatever render_mode says: they are the observation.
        raise ValueError(f"{maker}: render_mode must be 'rgb_array' or None, got {render_mode!r}")
    for name, (value, kind) in named.items():
        if isinstance(value, bool) or not isinstance(value, kind):
            expected = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
            raise TypeError(f"{maker}: {name} must be {expected}, got {value!r} ({type(value).__name__})")


SuitePolicy = Callable[[Any], np.ndarray]
"""A scripted policy of a suite: its own observation (the ``state`` entry) -> action."""


class SquarePixelObservation(gym.Wrapper):
    """Observation -> ``{"pixels": square uint8 frame}`` plus the state under the key of ``obs_type``;
    info gains ``is_success`` and, at reset, ``instruction``.

    Args:
        env: the suite's env.
        image_size: side of the square frames.
        frame: obs -> HxWx3 frame of the current state (may call ``env.render()``).
        state: obs -> the state entry, with ``state_space`` its space.
        success: info -> bool.
        instruction: the task's instruction (``info["instruction"]`` at reset).
        obs_type: ``"pixels"``, ``"pixels_state"`` (the state under ``state``) or ``"pixels_agent_pos"``
            (under ``agent_pos``).
        expert: ``(noise, seed) ->`` the suite's scripted policy of its own observation, or None
            where it has none; :meth:`make_expert` drives it.
    """

    def __init__(self, env: gym.Env, image_size: int, frame: Callable[[Any], np.ndarray], state: Callable[[Any], Any],
                 state_space: spaces.Space, success: Callable[[dict], bool], instruction: str,
                 obs_type: str = "pixels_state", expert: Callable[[float, int | None], SuitePolicy] | None = None):  # fmt: skip
        super().__init__(env)
        _check_arguments("SquarePixelObservation", image_size, obs_type, instruction=(instruction, str))
        self.image_size, self.instruction = image_size, instruction
        self._frame, self._state, self._success, self._expert = frame, state, success, expert
        self._state_key = STATE_KEY_BY_OBS_TYPE.get(obs_type)
        observed = {"pixels": spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)}
        if self._state_key is not None:
            observed[self._state_key] = state_space
        self.observation_space = spaces.Dict(observed)
        self.metadata = {**env.metadata, "render_modes": ["rgb_array"]}  # render() returns the observed frame
        self._last_frame: np.ndarray | None = None
        self.suite_state: Any = None
        """The state entry of the latest observation (also where ``obs_type`` leaves it out)."""
        self._gl_owner = None

    def _observe(self, obs) -> dict:
        from latent_gym.envs.rendering import gymnasium_mujoco_renderer, release_at_exit
        from latent_gym.frames import resize_frames

        self._last_frame = resize_frames(np.ascontiguousarray(self._frame(obs)), self.image_size)[0]
        if self._gl_owner is None:
            # Gymnasium's renderer makes its GL context on the first frame; freeing it during interpreter
            # teardown prints EGL tracebacks, so close it at exit (see latent_gym.envs.rendering).
            self._gl_owner = gymnasium_mujoco_renderer(self.env)
            if self._gl_owner is not None:
                release_at_exit(self._gl_owner)
        self.suite_state = self._state(obs)
        observed = {"pixels": self._last_frame}
        if self._state_key is not None:
            observed[self._state_key] = self.suite_state
        return observed

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self._observe(obs), {**info, "is_success": bool(self._success(info)), "instruction": self.instruction}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._observe(obs), reward, terminated, truncated, {**info, "is_success": bool(self._success(info))}

    def render(self):
        """The current square frame (what ``obs["pixels"]`` holds)."""
        return self._last_frame

    @property
    def spec(self):
        """The spec ``gym.make`` gave the suite's base env: made from a ``latent_gym_third_party/`` id,
        that id with its kwargs, so ``spec.make()`` makes the adapter again. The suite's own wrappers
        inside are the adapter's workings, not wrappers to add once more (Gymnasium cannot remake them)."""
        return self.unwrapped.spec

    def make_expert(self, noise: float = 0.0, style: str = "human") -> ScriptedSuiteExpert:
        """The suite's scripted policy (``latent_gym.envs.make_expert`` and collection's
        ``policy="expert"`` find it through the wrappers), fed the suite's own observation
        whatever ``obs_type`` shows. ``style`` is unused: a suite's policy has one pace.

        Raises:
            TypeError: the suite has no scripted policy.
        """
        if self._expert is None:
            raise TypeError(f"{type(self.unwrapped).__name__} has no scripted expert")
        return ScriptedSuiteExpert(self, self._expert, noise)

    def close(self):
        if self._gl_owner is not None:
            from latent_gym.envs.rendering import forget_at_exit

            forget_at_exit(self._gl_owner)
        super().close()


class ScriptedSuiteExpert:
    """A suite's scripted policy acting on an adapter: ``__call__(obs)`` ignores ``obs`` and reads the
    adapter's :attr:`~SquarePixelObservation.suite_state`; ``reset(seed=...)`` starts a new episode
    with its action noise seeded."""

    def __init__(self, adapter: SquarePixelObservation, make_policy: Callable[[float, int | None], SuitePolicy],
                 noise: float):  # fmt: skip
        self.adapter, self.make_policy, self.noise = adapter, make_policy, noise
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.policy = self.make_policy(self.noise, seed)

    def __call__(self, obs) -> np.ndarray:
        return self.policy(self.adapter.suite_state)


def make_metaworld(task: str = "pick-place-v3", image_size: int = 64, camera: str = "corner", seed: int = 0,
                   obs_type: str = "pixels_state", render_mode: str | None = None) -> gym.Env:  # fmt: skip
    """Meta-World MT1 ``task``; ``seed`` fixes MT1's 50 task variations (see data.policies). Its
    scripted policy (``metaworld.policies``) is the env's expert: ``latent_gym.envs.make_expert(env)``."""
    _check_arguments("make_metaworld", image_size, obs_type, render_mode, task=(task, str), camera=(camera, str),
                     seed=(seed, int))  # fmt: skip
    _import("metaworld", "metaworld==3.1.1")
    from latent_gym.data.policies import MetaworldConventions, MetaworldExpert

    env = MetaworldConventions(gym.make("Meta-World/MT1", env_name=task, seed=seed, render_mode="rgb_array",
                                        camera_name=camera, width=image_size, height=image_size))  # fmt: skip
    return SquarePixelObservation(
        env, image_size, frame=lambda _: env.render(), state=lambda obs: np.array(obs, copy=True),
        # Unbounded: Meta-World's states leave the bounds of its own observation space.
        state_space=spaces.Box(-np.inf, np.inf, env.observation_space.shape, env.observation_space.dtype),
        success=lambda info: bool(info.get("success", 0.0)), instruction=task,
        obs_type=obs_type, expert=lambda noise, seed: MetaworldExpert(task, noise, seed),
    )  # fmt: skip


def make_franka_kitchen(tasks: tuple[str, ...] = ("microwave",), image_size: int = 64, obs_type: str = "pixels_state",
                        render_mode: str | None = None) -> gym.Env:  # fmt: skip
    """gymnasium-robotics FrankaKitchen-v1 with ``tasks_to_complete=tasks`` (no scripted expert)."""
    _check_arguments("make_franka_kitchen", image_size, obs_type, render_mode, tasks=(tasks, (tuple, list)))
    if not tasks or not all(isinstance(task, str) for task in tasks):
        raise TypeError(f"make_franka_kitchen: tasks must be a non-empty sequence of task names, got {tasks!r}")
    robotics = _import("gymnasium_robotics", "gymnasium-robotics==1.4.2")
    from latent_gym.envs.rendering import gymnasium_render

    gym.register_envs(robotics)
    env = gym.make("FrankaKitchen-v1", tasks_to_complete=list(tasks), render_mode="rgb_array",
                   width=image_size, height=image_size)  # fmt: skip
    # Shadow map and multisampling dominate CPU rendering; the renderer is created lazily after this.
    env.unwrapped.model.vis.quality.shadowsize = 0
    env.unwrapped.model.vis.quality.offsamples = 0
    return SquarePixelObservation(
        env, image_size, frame=lambda _: gymnasium_render(env), state=lambda obs: np.array(obs["observation"], copy=True),
        state_space=env.observation_space["observation"],
        success=lambda info: "tasks_to_complete" in info and len(info["tasks_to_complete"]) == 0,
        instruction=" and ".join(tasks), obs_type=obs_type,
    )  # fmt: skip


def make_gym_aloha(env_id: str = "gym_aloha/AlohaTransferCube-v0", image_size: int = 64, obs_type: str = "pixels_state",
                   render_mode: str | None = None) -> gym.Env:  # fmt: skip
    """gym-aloha with its ``top`` camera as square pixels and the 14 joint positions as state (no scripted expert)."""
    _check_arguments("make_gym_aloha", image_size, obs_type, render_mode, env_id=(env_id, str))
    _import("gym_aloha", "gym-aloha==0.1.5")
    env = gym.make(env_id, obs_type="pixels_agent_pos")
    return SquarePixelObservation(
        env, image_size, frame=lambda obs: obs["pixels"]["top"], state=lambda obs: np.array(obs["agent_pos"], copy=True),
        state_space=env.observation_space["agent_pos"], success=lambda info: bool(info.get("is_success", False)),
        instruction=env.unwrapped.task, obs_type=obs_type,
    )  # fmt: skip


ROBOSUITE_INSTALL = 'pip install "latent-gym[robosuite]" && pip install --no-deps robosuite==1.5.2'
"""How to install robosuite beside latent_gym. A plain ``pip install robosuite==1.5.2`` would
replace numpy 2 with 1.26 (robosuite pins ``mink==0.0.5``, which needs ``numpy<2``) and add
``opencv-python`` beside the headless build and ``pynput`` (an ``evdev`` C build); none of those
is needed to simulate and render, so robosuite goes in without its dependencies and the extra
brings the two it imports that latent_gym does not already have (numba, termcolor)."""

# Arguments of robosuite.make that the adapter sets itself: our renderer draws the frames (robosuite's
# makes its GL context current only once, draws shadows and writes rows bottom first), OSC_POSE is the
# action contract, a soft reset keeps the model (and so our renderer) across episodes, and seeding
# goes through model_seed and reset(seed=...).
_ROBOSUITE_OWNED_KWARGS = frozenset({
    "controller_configs", "has_renderer", "has_offscreen_renderer", "use_camera_obs", "camera_names",
    "camera_heights", "camera_widths", "camera_depths", "hard_reset", "seed",
})  # fmt: skip


def _osc_pose_controller_config(robot: str) -> dict:
    """``robot``'s default composite controller with robosuite's OSC_POSE part controller on its arm.

    robosuite 1.5's default Panda config is OSC_POSE already (delta inputs in the base frame, 0.05 m
    and 0.5 rad per unit); naming it keeps the action meaning fixed whatever another robot's default
    or a later release's is.
    """
    from robosuite.controllers import load_part_controller_config
    from robosuite.controllers.composite.composite_controller_factory import refactor_composite_controller_config

    return refactor_composite_controller_config(load_part_controller_config(default_controller="OSC_POSE"), robot, ["right"])


class RobosuiteEnv(gym.Env):
    """A robosuite env in Gymnasium's API: the robot's proprioception as observation, the
    ``camera`` view from ``render()``, ``info["is_success"]`` from the task's success check.

    ``reset(seed=s)`` re-seeds robosuite's generator (object placements, joint noise) from
    ``self.np_random``, so a seed repeats its initial state whatever ran before. Episodes end only
    by truncation at robosuite's ``horizon``, as robosuite's own do.

    Args:
        robosuite_env: made with ``has_offscreen_renderer=False`` and ``hard_reset=False``.
        camera: a camera of its model.
        image_size: side of the square frames.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, robosuite_env, camera: str, image_size: int):
        import mujoco

        self.robosuite_env = robosuite_env
        self.camera, self.image_size = camera, image_size
        self.render_mode = "rgb_array"
        self.metadata = {**self.metadata, "render_fps": robosuite_env.control_freq}
        low, high = robosuite_env.action_spec
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._proprio_key = f"{robosuite_env.robots[0].robot_model.naming_prefix}proprio-state"
        size = np.shape(robosuite_env.observation_spec()[self._proprio_key])
        self.observation_space = spaces.Box(-np.inf, np.inf, size, np.float32)
        self._model, self._data = robosuite_env.sim.model._model, robosuite_env.sim.data._data
        if mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            cameras = [mujoco.mj_id2name(self._model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(self._model.ncam)]
            raise ValueError(f"make_robosuite: camera must be one of {cameras}, got {camera!r}")
        # Shadow map and multisampling off, as for our tasks: half the CPU render time of a 64 px frame.
        self._model.vis.quality.shadowsize, self._model.vis.quality.offsamples = 0, 0
        buffer = self._model.vis.global_  # mujoco.Renderer needs an offscreen buffer as large as its frames
        buffer.offwidth, buffer.offheight = max(buffer.offwidth, image_size), max(buffer.offheight, image_size)
        # Group 0 holds robosuite's collision meshes, which its own cameras leave out.
        self._scene_option = mujoco.MjvOption()
        self._scene_option.geomgroup[0] = 0
        self._renderer = None

    def _observe(self, observations) -> np.ndarray:
        return np.asarray(observations[self._proprio_key], np.float32)

    def _success(self) -> bool:
        # Every robosuite task implements _check_success(); its reward and robomimic's rollouts use it too.
        return bool(self.robosuite_env._check_success())

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Placement samplers keep a reference to this generator, so it is re-seeded in place.
        generator = self.robosuite_env.rng.bit_generator
        generator.state = type(generator)(int(self.np_random.integers(2**63))).state
        observations = self.robosuite_env.reset()
        return self._observe(observations), {"is_success": self._success()}

    def step(self, action):
        observations, reward, done, info = self.robosuite_env.step(np.asarray(action, np.float64))
        return self._observe(observations), float(reward), False, bool(done), {**info, "is_success": self._success()}

    def render(self) -> np.ndarray:
        """The ``camera`` view, HxWx3 uint8, top row first."""
        if self._renderer is None:
            from latent_gym.envs.rendering import TaskRenderer

            self._renderer = TaskRenderer(self._model, self.image_size)
        return self._renderer.render(self._data, self.camera, self._scene_option)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if getattr(self.robosuite_env, "sim", None) is not None:
            self.robosuite_env.close()


def make_robosuite(env_name: str = "Lift", robots: str = "Panda", image_size: int = 64, camera: str = "agentview",
                   horizon: int = 1000, model_seed: int = 0, obs_type: str = "pixels_state", render_mode: str | None = None,
                   **robosuite_kwargs: Any) -> gym.Env:  # fmt: skip
    """robosuite ``env_name`` with one single-arm robot under OSC_POSE: ``Box(-1, 1, (7,))`` actions
    [dx, dy, dz, droll, dpitch, dyaw, gripper], a full-scale delta moving the goal 0.05 m or 0.5 rad.

    ``horizon`` is robosuite's (its default, 1000 steps at 20 Hz). ``model_seed`` seeds the draws
    robosuite makes once, when it builds the scene (Lift's cube size), so that two envs made alike
    give the same initial state for a ``reset(seed=...)``. ``robosuite_kwargs`` go to
    ``robosuite.make`` (``reward_shaping=True``, ``control_freq``, ...) except the ones this adapter
    sets (controller, cameras, rendering, reset mode, seed).
    """
    _check_arguments("make_robosuite", image_size, obs_type, render_mode, env_name=(env_name, str), robots=(robots, str),
                     camera=(camera, str), horizon=(horizon, int), model_seed=(model_seed, int))  # fmt: skip
    if horizon < 1:
        raise ValueError(f"make_robosuite: horizon must be >= 1, got {horizon!r}")
    owned = sorted(set(robosuite_kwargs) & _ROBOSUITE_OWNED_KWARGS)
    if owned:
        raise TypeError(
            f"make_robosuite: {', '.join(owned)} {'is' if len(owned) == 1 else 'are'} set by the adapter"
            + (" (seed it with model_seed= and reset(seed=...))" if "seed" in owned else "")
        )
    suite = _import("robosuite", "robosuite==1.5.2", install=ROBOSUITE_INSTALL)
    if env_name not in suite.ALL_ENVIRONMENTS:
        raise ValueError(f"make_robosuite: env_name must be one of {sorted(suite.ALL_ENVIRONMENTS)}, got {env_name!r}")
    if robots not in suite.ALL_ROBOTS:
        raise ValueError(f"make_robosuite: robots must be one of {sorted(suite.ALL_ROBOTS)}, got {robots!r}")
    robosuite_env = suite.make(
        env_name, robots=robots, controller_configs=_osc_pose_controller_config(robots), horizon=horizon,
        has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, hard_reset=False, seed=model_seed,
        **robosuite_kwargs,
    )  # fmt: skip
    try:
        if robosuite_env.action_dim != 7:
            raise ValueError(
                f"make_robosuite: {robots} on {env_name} takes {robosuite_env.action_dim}-dim actions; the adapter is "
                "for one single-arm robot (6 OSC_POSE deltas and a gripper)"
            )
        env = RobosuiteEnv(robosuite_env, camera, image_size)
    except Exception:
        robosuite_env.close()
        raise
    return SquarePixelObservation(
        env, image_size, frame=lambda _: env.render(), state=lambda obs: obs, state_space=env.observation_space,
        success=lambda info: info["is_success"], instruction=env_name, obs_type=obs_type,
    )  # fmt: skip


_MAKERS: dict[str, Callable[..., gym.Env]] = {
    "metaworld": make_metaworld,
    "franka_kitchen": make_franka_kitchen,
    "gym_aloha": make_gym_aloha,
    "robosuite": make_robosuite,
}
SUITES = tuple(_MAKERS)
"""Names :func:`make_third_party_env` accepts."""


def make_third_party_env(suite: str, image_size: int = 64, **kwargs: Any) -> gym.Env:
    """``make_<suite>(image_size=..., **kwargs)`` for a suite in :data:`SUITES`."""
    if suite not in _MAKERS:
        raise ValueError(f"suite must be one of {SUITES}, got {suite!r}")
    return _MAKERS[suite](image_size=image_size, **kwargs)


def scripted_or_random_policy(env: gym.Env, seed: int = 0, noise: float = 0.1) -> Callable[[dict], np.ndarray]:
    """The suite's scripted policy where it has one (Meta-World's, with action noise ``noise``);
    uniform actions elsewhere."""
    from latent_gym.data.policies import seed_expert
    from latent_gym.envs import make_expert

    try:
        return seed_expert(make_expert(env, noise), seed)
    except TypeError:  # the suite has no scripted policy
        space = env.action_space
        space.seed(seed)
        return lambda obs: space.sample()


THIRD_PARTY_NAMESPACE = "latent_gym_third_party"
"""The namespace of the adapters' Gymnasium ids (apart from ``latent_gym/``, whose ids are latent_gym's own tasks)."""

METAWORLD_TASKS = (
    "assembly-v3", "basketball-v3", "bin-picking-v3", "box-close-v3", "button-press-topdown-v3",
    "button-press-topdown-wall-v3", "button-press-v3", "button-press-wall-v3", "coffee-button-v3", "coffee-pull-v3",
    "coffee-push-v3", "dial-turn-v3", "disassemble-v3", "door-close-v3", "door-lock-v3", "door-open-v3",
    "door-unlock-v3", "hand-insert-v3", "drawer-close-v3", "drawer-open-v3", "faucet-open-v3", "faucet-close-v3",
    "hammer-v3", "handle-press-side-v3", "handle-press-v3", "handle-pull-side-v3", "handle-pull-v3", "lever-pull-v3",
    "pick-place-wall-v3", "pick-out-of-hole-v3", "pick-place-v3", "plate-slide-v3", "plate-slide-side-v3",
    "plate-slide-back-v3", "plate-slide-back-side-v3", "peg-insert-side-v3", "peg-unplug-side-v3", "soccer-v3",
    "stick-push-v3", "stick-pull-v3", "push-v3", "push-wall-v3", "push-back-v3", "reach-v3", "reach-wall-v3",
    "shelf-place-v3", "sweep-into-v3", "sweep-v3", "window-open-v3", "window-close-v3",
)  # fmt: skip
"""Meta-World 3.1's 50 tasks (``metaworld.env_dict.ALL_V3_ENVIRONMENTS``), written out so that
registering their ids imports no Meta-World; a test checks the list against Meta-World's."""

ROBOSUITE_TASKS = ("Lift", "Door")
"""robosuite tasks with an id: those the adapter is tested on (register others with ``gym.register``)."""


def _third_party_specs() -> dict[str, tuple[str, dict[str, Any]]]:
    """Id -> (its suite in :data:`SUITES`, the kwargs its maker gets)."""
    names = {f"MetaWorld-{task}": ("metaworld", {"task": task}) for task in METAWORLD_TASKS}
    names["FrankaKitchen-v1"] = ("franka_kitchen", {})  # tasks=[...] picks the tasks to complete
    for task in ("TransferCube", "Insertion"):
        names[f"Aloha{task}-v0"] = ("gym_aloha", {"env_id": f"gym_aloha/Aloha{task}-v0"})
    for task in ROBOSUITE_TASKS:
        names[f"Robosuite-{task}-v0"] = ("robosuite", {"env_name": task})
    return {f"{THIRD_PARTY_NAMESPACE}/{name}": spec for name, spec in names.items()}


THIRD_PARTY_IDS = tuple(_third_party_specs())
"""The ids :func:`register_third_party_envs` registers."""


def register_third_party_envs() -> None:
    """Register :data:`THIRD_PARTY_IDS` (idempotent; imports none of the suites).

    The entry point is the suite's ``make_*``, so ``gym.make(id, ...)`` takes its arguments
    (``image_size``, ``obs_type``, ``render_mode``, ...). No time limit is registered: an episode
    ends at the suite's own (Meta-World 500 steps, FrankaKitchen 280, gym-aloha 300, robosuite's
    ``horizon``), and ``max_episode_steps`` shortens it.
    """
    for env_id, (suite, kwargs) in _third_party_specs().items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=f"{__name__}:{_MAKERS[suite].__name__}", kwargs=kwargs)
