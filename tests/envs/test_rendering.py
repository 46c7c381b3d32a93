"""Renderers of several libraries in one process, and rendering across fork (envs/rendering.py)."""

import functools
import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import latent_gym  # noqa: F401  (registers the ids)

OURS = "latent_gym/FrankaLiftCube-v0"
SIZE = 48


def fast_render(env: gym.Env) -> gym.Env:
    """Shadow map and multisampling off before the peer's renderer exists (CPU rendering time)."""
    model = env.unwrapped.model
    model.vis.quality.shadowsize, model.vis.quality.offsamples = 0, 0
    return env


def make_peer(name: str) -> gym.Env:
    """A third-party env drawn by its own library's renderer, made as a user of that suite would."""
    if name == "metaworld":
        import metaworld  # noqa: F401

        return fast_render(
            gym.make("Meta-World/MT1", env_name="reach-v3", seed=0, render_mode="rgb_array", width=SIZE, height=SIZE)
        )
    if name == "franka_kitchen":
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        return fast_render(gym.make("FrankaKitchen-v1", render_mode="rgb_array", width=SIZE, height=SIZE))
    import gym_aloha  # noqa: F401  (dm_control renders it)

    return gym.make("gym_aloha/AlohaTransferCube-v0", obs_type="pixels", render_mode="rgb_array")


def peer_frames(env: gym.Env, steps: int, between=lambda: None) -> list[np.ndarray]:
    """Frames after a seeded reset and ``steps`` zero actions, calling ``between`` before each frame."""
    env.reset(seed=3)
    if hasattr(env.unwrapped, "seed"):  # Meta-World ignores reset(seed=...)
        env.unwrapped.seed(3)
        env.reset(seed=3)
    frames = []
    for _ in range(steps + 1):
        between()
        frames.append(np.array(env.render(), copy=True))
        env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
    return frames


def our_frame(env: gym.Env) -> np.ndarray:
    return np.array(env.render(), copy=True)


@functools.cache
def frames_alone(name: str) -> list[np.ndarray]:
    """References: a fresh instance, drawn with nothing else drawing in between."""
    if name == "ours":
        env = gym.make(OURS, render_mode="rgb_array", image_size=SIZE)
        env.reset(seed=0)
        frames = [our_frame(env)]
    else:
        env = make_peer(name)
        frames = peer_frames(env, steps=1)
    env.close()
    return frames


@pytest.mark.parametrize("order", ["peer_created_first", "ours_created_first"])
@pytest.mark.parametrize("peer", ["metaworld", "franka_kitchen", "gym_aloha"])
def test_interleaved_renders_equal_frames_rendered_alone(peer, order):
    if order == "ours_created_first":
        ours = gym.make(OURS, render_mode="rgb_array", image_size=SIZE)
        peer_env = make_peer(peer)
    else:
        peer_env = make_peer(peer)
        ours = gym.make(OURS, render_mode="rgb_array", image_size=SIZE)
    ours.reset(seed=0)
    ours_interleaved = []
    interleaved = peer_frames(peer_env, steps=1, between=lambda: ours_interleaved.append(our_frame(ours)))

    try:
        for frame, reference in zip(interleaved, frames_alone(peer)):
            assert frame.mean() > 10, f"{peer} went black"
            np.testing.assert_array_equal(frame, reference)
        for frame in ours_interleaved:
            np.testing.assert_array_equal(frame, frames_alone("ours")[0])
    finally:
        peer_env.close()
        ours.close()


def test_sync_vector_env_of_our_tasks_beside_metaworld():
    peer_env = make_peer("metaworld")
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(OURS, image_size=SIZE) for _ in range(2)])
    envs.reset(seed=0)
    zeros = np.zeros(envs.action_space.shape, dtype=np.float32)
    interleaved = peer_frames(peer_env, steps=1, between=lambda: envs.step(zeros))
    try:
        for frame, reference in zip(interleaved, frames_alone("metaworld")):
            assert frame.mean() > 10
            np.testing.assert_array_equal(frame, reference)
    finally:
        peer_env.close()
        envs.close()


@pytest.mark.parametrize("suite", ["metaworld", "franka_kitchen"])
def test_adapters_draw_in_their_own_context_after_a_foreign_renderer(suite):
    """A bare mujoco.Renderer (not ours, so it restores nothing) draws between two adapter frames."""
    import mujoco

    from latent_gym.third_party import make_third_party_env

    env = make_third_party_env(suite, image_size=SIZE)
    obs, _ = env.reset(seed=1)
    first = obs["pixels"].copy()
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><light pos='0 0 2'/><geom size='.2'/></worldbody></mujoco>")
    foreign = mujoco.Renderer(model, height=16, width=16)
    foreign.update_scene(mujoco.MjData(model))
    foreign.render()
    try:
        again = env.render()
        assert again.mean() > 10
        np.testing.assert_array_equal(again, first)
    finally:
        foreign.close()
        env.close()


def run_script(*parts: str, timeout: float = 240) -> subprocess.CompletedProcess:
    script = "import gymnasium as gym, numpy as np, latent_gym\n" + "".join(textwrap.dedent(part) for part in parts)
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout)


RENDER_IN_PARENT = f"""
first = gym.make("{OURS}", image_size=16)
first.reset(seed=0)
first.close()
"""


def test_a_fork_after_rendering_fails_fast_with_a_message_naming_the_fix():
    result = run_script(
        RENDER_IN_PARENT,
        f"""
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("{OURS}", image_size=16)] * 2, context="fork")
    try:
        envs.reset(seed=0)
    except Exception as error:
        print("RAISED", type(error).__name__, error)
    envs.close(terminate=True)
    """,
        timeout=120,
    )
    assert "RAISED" in result.stdout, result.stderr[-2000:]
    assert "InheritedGLContextError" in result.stdout and "context='spawn'" in result.stdout


def test_state_only_sub_envs_still_fork_after_rendering():
    result = run_script(
        RENDER_IN_PARENT,
        f"""
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("{OURS}", obs_type="state")] * 2, context="fork")
    obs, _ = envs.reset(seed=0)
    print("OK", obs.shape[0], obs.shape[1:] == envs.single_observation_space.shape)
    envs.close()
    """,
        timeout=120,
    )
    assert "OK 2 True" in result.stdout, result.stderr[-2000:]


def test_render_then_make_latent_vec_env_async_finishes(tmp_path):
    from latent_gym.decoders import DecoderConfig, LatentActionDecoder, save_decoder
    from latent_gym.lam import LAMConfig, build, save

    lam_dir = save(build(LAMConfig(latent_dim=4, image_size=16, width=4, depth=2)), tmp_path / "lam")
    decoder = save_decoder(LatentActionDecoder(DecoderConfig(latent_dim=4, action_dim=7, kind="linear")), tmp_path / "d")
    result = run_script(
        RENDER_IN_PARENT,
        f"""
    from latent_gym.latent_envs import make_latent_vec_env
    envs = make_latent_vec_env("{OURS}", 2, lam={str(lam_dir)!r}, decoder={str(decoder)!r},
                               vectorization_mode="async", image_size=16)
    obs, _ = envs.reset(seed=0)
    obs, *_ = envs.step(np.zeros((2, 4), dtype=np.float32))
    print("OK", obs["pixels"].shape, int(obs["pixels"].max() > 0))
    envs.close()
    """,
    )
    assert "OK (2, 16, 16, 3) 1" in result.stdout, result.stderr[-2000:]


BACKENDS = ("egl", "osmesa", "glfw")


def backend_env(backend: str) -> dict[str, str]:
    env = {**os.environ, "MUJOCO_GL": backend}
    # MuJoCo's EGL module set this in the test process; a child on another backend must pick its own.
    env.pop("PYOPENGL_PLATFORM", None)
    return env


@functools.cache
def backend_unusable(backend: str) -> str | None:
    """Why a bare mujoco.Renderer cannot draw with ``backend`` here (None: it can)."""
    probe = "import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); mujoco.Renderer(m, 8, 8).close()"
    result = subprocess.run([sys.executable, "-c", probe], env=backend_env(backend), capture_output=True, text=True, timeout=60)
    if result.returncode == 0:
        return None
    errors = [line.strip() for line in result.stderr.splitlines() if "Error:" in line]
    return (errors or result.stderr.strip().splitlines() or ["no output"])[0][:300]


def exit_without_close(backend: str, script: str) -> subprocess.CompletedProcess:
    """Run ``script`` (which leaves its envs open) with ``backend``; skip where that backend cannot draw."""
    reason = backend_unusable(backend)
    if reason:
        pytest.skip(f"MUJOCO_GL={backend} cannot render here: {reason}")
    return subprocess.run([sys.executable, "-W", "ignore", "-c", script], env=backend_env(backend),
                          capture_output=True, text=True, timeout=240)  # fmt: skip


LATENT_CHECKPOINTS = """
    from latent_gym.decoders import DecoderConfig, LatentActionDecoder, save_decoder
    from latent_gym.lam import LAMConfig, build, save
    lam = save(build(LAMConfig(latent_dim=4, image_size=16, width=4, depth=2)), folder + "/lam")
    decoder = save_decoder(LatentActionDecoder(DecoderConfig(latent_dim=4, action_dim=7, kind="linear")), folder + "/decoder")
"""

NEVER_CLOSED = {
    # Each case runs alone: a vector env's own __del__ closes its sub-envs early enough, and that
    # also hid the failure of the other envs in the same script.
    "franka_and_aloha": f"""
    franka = gym.make("{OURS}", image_size=16)
    franka.reset(seed=0)
    aloha = gym.make("latent_gym/AlohaTransferCube-v0", image_size=16)
    aloha.reset(seed=0)
    closed_twice = gym.make("{OURS}", image_size=16)
    closed_twice.reset(seed=0)
    closed_twice.close()
    closed_twice.close()
    """,
    "latent_scored": LATENT_CHECKPOINTS
    + """
    scored = gym.make("latent_gym/Latent-FrankaLiftCube-v0", lam=str(lam), decoder=str(decoder), score=True, image_size=16)
    scored.reset(seed=0)
    scored.step(np.zeros(4, dtype=np.float32))
    """,
    "sync_vector": f"""
    vector = gym.vector.SyncVectorEnv([lambda: gym.make("{OURS}", image_size=16)] * 2)
    vector.reset(seed=0)
    """,
}


@pytest.mark.parametrize("case", NEVER_CLOSED)
@pytest.mark.parametrize("backend", BACKENDS)
def test_envs_never_closed_exit_without_gl_errors(backend, case, tmp_path):
    header = f"import gymnasium as gym, numpy as np, latent_gym\nfolder = {str(tmp_path)!r}\n"
    script = header + textwrap.dedent(NEVER_CLOSED[case]) + "print('OK')\n"
    result = exit_without_close(backend, script)
    assert (result.returncode, result.stdout, result.stderr) == (0, "OK\n", "")


@pytest.mark.parametrize("backend", BACKENDS)
def test_third_party_adapters_never_closed_exit_without_gl_errors(backend):
    result = exit_without_close(
        backend,
        textwrap.dedent("""
        from latent_gym.third_party import make_third_party_env
        suites = [make_third_party_env(suite, image_size=16) for suite in ("metaworld", "franka_kitchen")]
        for env in suites:
            env.reset(seed=0)
        print("OK")
        """),
    )
    # gymnasium-robotics prints a notice about its Adroit envs to stderr on import: not ours to silence.
    assert (result.returncode, result.stdout) == (0, "OK\n"), result.stderr[-3000:]
    assert "Exception ignored" not in result.stderr and "Traceback" not in result.stderr, result.stderr[-3000:]
