"""Latent-action versions of every latent_gym task id, made with one ``gym.make``.

``register_latent_envs()`` adds ``latent_gym/Latent-<Task>`` for each registered
``latent_gym/<Task>``::

    env = gym.make("latent_gym/Latent-FrankaLiftCube-v0", lam="runs/lam", decoder="runs/decoder",
                   obs_type="state")
    env = gym.make("latent_gym/Latent-FrankaLiftCube-v0", lam="runs/lam", decoder="runs/decoder",
                   basis="runs/basis", hold_steps=4, obs_type="state")   # a PCA box, a latent held for 4 steps

The task is built with the remaining keyword arguments, optionally wrapped in
``AnnotateLatentActions``/``ScoreLatentActions`` (which see physical actions and frames), then in
:class:`~latent_gym.wrappers.latent_action_space.LatentActionSpace` (through a
:class:`~latent_gym.decoders.LatentBasis` if one is given) and, holding each latent for several
steps, :class:`~latent_gym.wrappers.hold_action.HoldAction`.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym

from latent_gym.config_checks import check_int

NAMESPACE = "latent_gym"
LATENT_PREFIX = "Latent-"
_ENTRY_POINT = "latent_gym.latent_envs:make_latent_env"


def latent_env_id(task_id: str) -> str:
    """``latent_gym/FrankaLiftCube-v0`` -> ``latent_gym/Latent-FrankaLiftCube-v0``."""
    namespace, _, name = task_id.rpartition("/")
    if namespace != NAMESPACE or not name or name.startswith(LATENT_PREFIX):
        raise ValueError(f"{task_id!r} is not a latent_gym task id (expected '{NAMESPACE}/<Task>-v<N>')")
    return f"{NAMESPACE}/{LATENT_PREFIX}{name}"


def task_ids() -> list[str]:
    """The registered ``latent_gym/`` task ids, sorted, without the ``latent_gym/Latent-`` ones."""
    return sorted(
        env_id for env_id, spec in list(gym.registry.items())
        if spec.namespace == NAMESPACE and not spec.name.startswith(LATENT_PREFIX)
    )  # fmt: skip


def register_latent_envs() -> list[str]:
    """Register a latent id for every ``latent_gym/`` task id registered so far (idempotent).

    Returns the latent ids that are registered after the call.
    """
    latent_ids = []
    for task_id in task_ids():
        latent_id = latent_env_id(task_id)
        if latent_id not in gym.registry:
            # No time limit here: the inner gym.make(task_id) already applies the task's own.
            gym.register(id=latent_id, entry_point=_ENTRY_POINT, kwargs={"task_id": task_id})
        latent_ids.append(latent_id)
    return latent_ids


def _load_lam(lam: Any):
    if isinstance(lam, (str, Path)):
        from latent_gym.lam import load

        if not Path(lam).exists():
            raise FileNotFoundError(f"LAM checkpoint directory {str(lam)!r} does not exist")
        return load(lam)
    if not all(hasattr(lam, name) for name in ("encode", "latent_dim", "image_size")):
        raise TypeError(f"lam must be a checkpoint directory or a LatentActionModel, got {type(lam).__name__}")
    return lam


def _load_lam_and_decoder(what: str, lam: Any, decoder: Any):
    """Load both (paths or models) and check that the decoder reads this LAM's latents."""
    from latent_gym.decoders.checkpoint import load_decoder

    if lam is None or decoder is None:
        missing = " and ".join(name for name, value in (("lam", lam), ("decoder", decoder)) if value is None)
        raise ValueError(
            f"{what} needs {missing}: pass lam='path/to/lam_dir' (a LAM checkpoint) and "
            "decoder='path/to/decoder_dir' (from latent-gym fit-decoder)"
        )
    lam_model = _load_lam(lam)
    decoder_model = load_decoder(decoder) if isinstance(decoder, (str, Path)) else decoder
    if decoder_model.latent_dim != lam_model.latent_dim:
        raise ValueError(
            f"the decoder reads {decoder_model.latent_dim}-dim latents but the LAM's latent_dim is "
            f"{lam_model.latent_dim}: fit the decoder on this LAM's latents"
        )
    return lam_model, decoder_model


def _render_if_state(task_kwargs: dict, needs_frames: bool) -> None:
    """Default ``render_mode="rgb_array"`` for ``obs_type="state"`` tasks when frames are needed."""
    if needs_frames and task_kwargs.get("obs_type") == "state":
        task_kwargs.setdefault("render_mode", "rgb_array")


def make_latent_env(
    task_id: str,
    lam: Any = None,
    decoder: Any = None,
    annotate: bool = False,
    score: bool = False,
    basis: Any = None,
    hold_steps: int = 1,
    **task_kwargs: Any,
) -> gym.Env:
    """Build ``task_id`` acting in the latent action space of ``lam`` through ``decoder``.

    Args:
        task_id: the physical task, for example ``"latent_gym/FrankaLiftCube-v0"``.
        lam: a LAM checkpoint directory (``latent_gym.lam.load``) or a loaded model; its
            latent_dim must equal the decoder's.
        decoder: a decoder checkpoint path (``latent-gym fit-decoder --out``) or a loaded decoder.
        annotate: also wrap in ``AnnotateLatentActions(env, lam)`` (info["latent_action"]).
        score: also wrap in ``ScoreLatentActions(env, lam)`` (info["lam_metrics"]).
        basis: a :class:`~latent_gym.decoders.LatentBasis` fitted to the decoder's annotated
            latents, or its directory: the agent acts in its ``Box(-1, 1, (k,))``.
        hold_steps: env steps each latent action is held for (decoded again at every one), the
            rewards summed (:class:`~latent_gym.wrappers.hold_action.HoldAction`); 1: every step.
            The task's own time limit still counts env steps; a ``max_episode_steps`` given to
            ``gym.make`` of the latent id counts the agent's decisions.
        task_kwargs: passed to ``gym.make(task_id, ...)`` (obs_type, image_size, ...). A decoder
            that reads o_t, or annotation/scoring, with ``obs_type="state"`` gets
            ``render_mode="rgb_array"`` so frames exist.
    """
    from latent_gym.envs.registration import check_env_kwargs, make_env
    from latent_gym.wrappers.hold_action import HoldAction
    from latent_gym.wrappers.latent_action_space import LatentActionSpace

    check_env_kwargs(task_id, task_kwargs)  # before the models load
    check_int("hold_steps", hold_steps)
    lam_model, decoder_model = _load_lam_and_decoder(f"gym.make({latent_env_id(task_id)!r})", lam, decoder)
    _render_if_state(task_kwargs, annotate or score or decoder_model.condition_on_obs)
    env = make_env(task_id, **task_kwargs)
    if annotate or score:
        from latent_gym import wrappers

        if annotate:
            env = wrappers.AnnotateLatentActions(env, lam_model)
        if score:
            env = wrappers.ScoreLatentActions(env, lam_model)
    env = LatentActionSpace(env, decoder_model, basis=basis)
    if hold_steps > 1:
        env = HoldAction(env, hold_steps)
    env.lam = lam_model
    return env


def make_latent_vec_env(
    task_id: str,
    num_envs: int,
    lam: Any = None,
    decoder: Any = None,
    vectorization_mode: str = "sync",
    vector_kwargs: dict[str, Any] | None = None,
    basis: Any = None,
    hold_steps: int = 1,
    **task_kwargs: Any,
) -> gym.vector.VectorEnv:
    """A vector env of ``task_id`` whose latent actions are decoded for all sub-envs in one batch.

    ``basis`` and ``hold_steps`` as in :func:`make_latent_env`; with ``hold_steps`` > 1 each
    sub-env repeats the physical action decoded at the start of the hold, so the decoder must not
    read o_t (``gym.make_vec("latent_gym/Latent-...", hold_steps=...)`` decodes every step in each sub-env).

    ``vector_kwargs`` go to the vector env class; ``"async"`` starts its workers with
    ``context="spawn"`` unless they say otherwise, because a worker forked after this process
    has rendered hangs on its first frame (see ``latent_gym.envs.rendering``).
    (``gym.make_vec("latent_gym/Latent-...", ...)`` also works; it decodes inside each sub-env.)
    """
    from latent_gym.envs.rendering import fork_safe_vector_kwargs
    from latent_gym.wrappers.hold_action import HoldAction
    from latent_gym.wrappers.vector import LatentActionSpace

    check_int("hold_steps", hold_steps)
    what = f"make_latent_vec_env({task_id!r})"
    _, decoder_model = _load_lam_and_decoder(what, lam, decoder)
    if hold_steps > 1 and decoder_model.condition_on_obs:
        raise ValueError(
            f"{what}: a decoder that reads o_t decodes every held step from its frame, which a batched decoder "
            f"cannot: use gym.make_vec({latent_env_id(task_id)!r}, ..., hold_steps={hold_steps})"
        )
    _render_if_state(task_kwargs, decoder_model.condition_on_obs)
    if vectorization_mode == "async":
        vector_kwargs = fork_safe_vector_kwargs(vector_kwargs)
    holds = [partial(HoldAction, hold_steps=hold_steps)] if hold_steps > 1 else []
    envs = gym.make_vec(task_id, num_envs=num_envs, vectorization_mode=vectorization_mode,
                        vector_kwargs=vector_kwargs, wrappers=holds, **task_kwargs)  # fmt: skip
    return LatentActionSpace(envs, decoder_model, basis=basis)  # one batched decoder call for all sub-envs
