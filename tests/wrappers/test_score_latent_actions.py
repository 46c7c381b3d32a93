import math
import threading

import cv2
import gymnasium as gym
import numpy as np
import pytest
import torch

from fakes import FakeLAM, PatchEnv, action_sequence, replay_as_sub_env, run_vector
from latent_gym.metrics import mse_gain, ssim_gain
from latent_gym.wrappers import vector
from latent_gym.wrappers.annotate_latent_actions import AnnotateLatentActions
from latent_gym.wrappers.score_latent_actions import ScoreLatentActions


def resized(frame, size=16):
    return cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)[None]


def run_episode(env, actions, seed=0):
    obs, _ = env.reset(seed=seed)
    frames, infos = [obs["pixels"]], []
    for action in actions:
        obs, _, terminated, truncated, info = env.step(action)
        frames.append(obs["pixels"])
        infos.append(info)
        if terminated or truncated:
            break
    return frames, infos


def test_step_gains_follow_the_paper_formulas_on_the_fdm_prediction():
    lam = FakeLAM()
    env = ScoreLatentActions(PatchEnv(episode_length=6), lam, per_step=True)
    frames, infos = run_episode(env, action_sequence(6, 1)[:, 0])
    reference = FakeLAM()
    for step, info in enumerate(infos):
        current, following = resized(frames[step]), resized(frames[step + 1])
        z = reference.encode(current, following)
        predicted = reference.predict(current, z)
        np.testing.assert_array_equal(info["latent_action"], z[0])
        expected_ssim = ssim_gain(current, following, predicted)[0]
        expected_mse = mse_gain(current, following, predicted)[0]
        metrics = info["lam_step_metrics"]
        assert metrics["identical_frames"] == np.array_equal(current, following)
        if metrics["identical_frames"]:
            assert math.isnan(metrics["ssim_gain"]) and math.isnan(metrics["mse_gain"])
        else:
            assert metrics["ssim_gain"] == pytest.approx(expected_ssim, abs=1e-12)
            assert metrics["mse_gain"] == pytest.approx(expected_mse, abs=1e-12)
    # One IDM and one FDM call per step.
    assert lam.encode_batches == [1] * 6 and lam.predict_batches == [1] * 6


def test_episode_end_aggregates_exclude_and_count_identical_frames():
    env = ScoreLatentActions(PatchEnv(episode_length=6), FakeLAM(), per_step=True)
    _, infos = run_episode(env, action_sequence(6, 1)[:, 0])
    assert all("lam_metrics" not in info for info in infos[:-1])
    summary = infos[-1]["lam_metrics"]
    gains = np.array([[info["lam_step_metrics"]["ssim_gain"], info["lam_step_metrics"]["mse_gain"]] for info in infos])
    identical = int(np.isnan(gains[:, 0]).sum())
    assert identical >= 2, "every third action is zero: those steps leave the frame unchanged"
    assert summary["identical_frame_steps"] == identical
    assert summary["scored_steps"] == 6 - identical and summary["steps"] == 6
    assert summary["ssim_gain_mean"] == pytest.approx(np.nanmean(gains[:, 0]))
    assert summary["mse_gain_mean"] == pytest.approx(np.nanmean(gains[:, 1]))
    assert summary["mse_gain_median"] == pytest.approx(np.nanmedian(gains[:, 1]))
    assert summary["mse_gain_std"] == pytest.approx(np.nanstd(gains[:, 1]))
    # The headline gains are pooled: summed numerators over summed denominators (the copy errors).
    for name in ("ssim", "mse"):
        step_gains = np.array([info["lam_step_metrics"][f"{name}_gain"] for info in infos])
        copy_errors = np.array([info["lam_step_metrics"][f"{name}_copy_error"] for info in infos])
        scored = ~np.isnan(step_gains)
        numerators = step_gains[scored] * copy_errors[scored]
        assert summary[f"{name}_gain"] == pytest.approx(numerators.sum() / copy_errors[scored].sum())
    assert env.episode_count == 1 and list(env.metrics_queue) == [summary]


def test_probes_on_request_and_every_n_episodes():
    env = ScoreLatentActions(PatchEnv(episode_length=5), FakeLAM(), probe_every=2)
    summaries = []
    for episode in range(4):
        _, infos = run_episode(env, action_sequence(5, 1, seed=episode)[:, 0], seed=episode)
        summaries.append(infos[-1]["lam_metrics"])
    assert ["linear_probe" in summary for summary in summaries] == [False, True, False, True]
    assert summaries[3]["probe_train_pairs"] + summaries[3]["probe_held_out_pairs"] == 20
    assert env.probe_pairs == 20
    probes = env.fit_probes()
    assert probes["linear_probe"] > 0 and probes["mlp_probe"] > 0
    assert probes == env.fit_probes(), "seeded: the same pairs give the same probe metrics"


def test_bad_inputs_are_reported(fake_lam):
    with pytest.raises(ValueError, match="forward dynamics model"):
        ScoreLatentActions(PatchEnv(), FakeLAM(can_predict=False))
    with pytest.raises(ValueError, match="gives no pixels"):
        ScoreLatentActions(PatchEnv(obs_mode="state"), fake_lam)
    with pytest.raises(ValueError, match="probe_every must be None or a positive"):
        ScoreLatentActions(PatchEnv(), fake_lam, probe_every=0)
    env = ScoreLatentActions(PatchEnv(), fake_lam)
    with pytest.raises(ValueError, match="at least 2 collected"):
        env.fit_probes()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2, np.float32))


class BrokenFDM(FakeLAM):
    """A fake LAM whose FDM returns ``output(prediction)`` instead of its prediction."""

    def __init__(self, output):
        super().__init__()
        self.output = output

    def predict(self, obs, z):
        return self.output(super().predict(obs, z))


@pytest.mark.parametrize(
    ("output", "message"),
    [
        (lambda p: np.where(p > 0.5, np.nan, p), "NaN or infinite pixels"),
        (lambda p: p[:, :8], r"frames of shape \(1, 3, 8, 16\)"),
        (lambda p: p[..., 0], "expected a batch of frames"),
    ],
)
def test_a_broken_fdm_output_is_named(output, message):
    env = ScoreLatentActions(PatchEnv(), BrokenFDM(output), per_step=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(np.ones(2, np.float32))


def test_an_inner_annotator_with_the_same_lam_is_reused():
    lam = FakeLAM()
    env = ScoreLatentActions(AnnotateLatentActions(PatchEnv(episode_length=3), lam), lam)
    _, infos = run_episode(env, action_sequence(3, 1)[:, 0])
    assert lam.encode_batches == [1, 1, 1], "the IDM runs once per step, not once per wrapper"
    assert all(np.isfinite(info["latent_action"]).all() for info in infos)


def single_env_step_metrics(seed, actions, episode_length):
    """Per vector step, a sub-env's (ssim_gain, mse_gain) or None on NEXT_STEP reset steps,
    plus its episode summaries, from the single-env wrapper."""
    env = ScoreLatentActions(PatchEnv(episode_length), FakeLAM(), per_step=True)
    infos = replay_as_sub_env(env, seed, actions)
    per_step = [
        None if info is None else (info["lam_step_metrics"]["ssim_gain"], info["lam_step_metrics"]["mse_gain"]) for info in infos
    ]
    return per_step, [info["lam_metrics"] for info in infos if info is not None and "lam_metrics" in info]


@pytest.mark.parametrize("vector_class", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_vector_env_matches_single_envs_with_one_batched_call_per_step(vector_class):
    num_envs, episode_length, steps = 3, 4, 11
    lam = FakeLAM()
    wrapped, actions, step_infos = run_vector(
        lambda envs: vector.ScoreLatentActions(envs, lam, per_step=True), vector_class, num_envs, episode_length, steps
    )
    assert isinstance(wrapped, vector.ScoreLatentActions)
    masks = np.array([info["_lam_step_metrics"] for info in step_infos])
    valid_steps = [int(mask.sum()) for mask in masks if mask.any()]
    assert lam.encode_batches == valid_steps and lam.predict_batches == valid_steps
    assert not masks[episode_length].any(), "the reset step after the first done is never scored"
    for index in range(num_envs):
        expected, summaries = single_env_step_metrics(index, actions[:, index], episode_length)
        for step, values in enumerate(expected):
            assert masks[step][index] == (values is not None)
            if values is not None:
                metrics = step_infos[step]["lam_step_metrics"]
                np.testing.assert_allclose([metrics["ssim_gain"][index], metrics["mse_gain"][index]], values, atol=1e-9)
        ended = [info["lam_metrics"] for info in step_infos if "lam_metrics" in info and info["_lam_metrics"][index]]
        assert len(ended) == len(summaries) == 2
        for vector_summary, summary in zip(ended, summaries):
            for key, value in summary.items():
                np.testing.assert_allclose(vector_summary[key][index], value, atol=1e-9)
            assert vector_summary["steps"][index] == episode_length
    assert wrapped.episode_count == 2 * num_envs
    assert wrapped.probe_pairs == int(masks.sum())


def test_same_step_autoreset_scores_the_final_frame_from_info():
    episode_length = 3
    envs = gym.vector.SyncVectorEnv(
        [lambda: PatchEnv(episode_length) for _ in range(2)], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
    )
    wrapped = vector.ScoreLatentActions(envs, FakeLAM(), per_step=True)
    wrapped.reset(seed=[0, 1])
    actions = action_sequence(2 * episode_length, 2)
    infos = [wrapped.step(step_actions)[-1] for step_actions in actions]
    envs.close()
    assert all(info["_lam_step_metrics"].all() for info in infos), "no step is skipped under SAME_STEP"
    expected, _ = single_env_step_metrics(0, np.insert(actions[:, 0], episode_length, 0, axis=0), episode_length)
    scored = [values for values in expected if values is not None]
    for step, values in enumerate(scored):
        np.testing.assert_allclose(
            [infos[step]["lam_step_metrics"]["ssim_gain"][0], infos[step]["lam_step_metrics"]["mse_gain"][0]], values, atol=1e-9
        )
    assert infos[episode_length - 1]["lam_metrics"]["steps"][0] == episode_length


def test_same_step_autoreset_with_rendered_frames_scores_until_a_done_names_the_limit():
    # Rendered frames are fine on ordinary steps; only a done step needs info["final_obs"].
    episode_length = 3
    envs = gym.vector.SyncVectorEnv(
        [lambda: PatchEnv(episode_length, obs_mode="state", render_mode="rgb_array") for _ in range(2)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    wrapped = vector.ScoreLatentActions(envs, FakeLAM(), per_step=True)
    wrapped.reset(seed=[0, 1])
    actions = action_sequence(episode_length, 2)
    try:
        for step_actions in actions[:-1]:
            assert wrapped.step(step_actions)[-1]["_lam_step_metrics"].all()
        with pytest.raises(ValueError, match="use pixel observations"):
            wrapped.step(actions[-1])
    finally:
        envs.close()


# ----------------------------------------------------------------- with a real (tiny) LAM
@pytest.fixture(scope="module")
def tiny_lam():
    from latent_gym.lam import LAMConfig, build

    return build(LAMConfig(paradigm="lapo", regularizer="ae", latent_dim=4, image_size=16, width=4, depth=2)).eval()


def test_real_lam_batched_in_a_vector_env_matches_the_single_env(tiny_lam):
    episode_length, steps = 3, 7
    envs = gym.vector.SyncVectorEnv([lambda: PatchEnv(episode_length) for _ in range(2)])
    wrapped = vector.ScoreLatentActions(vector.AnnotateLatentActions(envs, tiny_lam), tiny_lam, per_step=True)
    wrapped.reset(seed=[0, 1])
    actions = action_sequence(steps, 2)
    infos = [wrapped.step(step_actions)[-1] for step_actions in actions]
    envs.close()
    for index in range(2):
        expected = replay_as_sub_env(
            ScoreLatentActions(PatchEnv(episode_length), tiny_lam, per_step=True), index, actions[:, index]
        )
        for step, info in enumerate(expected):
            assert infos[step]["_lam_step_metrics"][index] == (info is not None)
            if info is None:
                continue
            np.testing.assert_allclose(infos[step]["latent_action"][index], info["latent_action"], atol=1e-5)
            for key in ("ssim_gain", "mse_gain"):
                np.testing.assert_allclose(infos[step]["lam_step_metrics"][key][index], info["lam_step_metrics"][key], atol=1e-5)


def test_real_lam_step_gains_equal_the_metrics_on_its_own_prediction(tiny_lam):
    # The wrapper hands a torch LAM tensors and keeps its prediction on the LAM's device; the
    # gains must equal the public numpy route: encode, predict, ssim_gain / mse_gain.
    env = ScoreLatentActions(PatchEnv(episode_length=5), tiny_lam, per_step=True)
    frames, infos = run_episode(env, action_sequence(5, 1)[:, 0])
    for before, after, info in zip(frames, frames[1:], infos):
        obs, next_obs = resized(before), resized(after)
        z = tiny_lam.encode(obs, next_obs)
        np.testing.assert_allclose(info["latent_action"], z[0], atol=1e-6)
        prediction = tiny_lam.predict(obs, z)
        for key, gain in (("ssim_gain", ssim_gain), ("mse_gain", mse_gain)):
            np.testing.assert_allclose(info["lam_step_metrics"][key], gain(obs, next_obs, prediction)[0], atol=1e-6)
    assert sum(info["lam_step_metrics"]["identical_frames"] for info in infos) >= 1  # zero actions


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_a_lam_on_cuda_scores_like_the_same_lam_on_cpu(tiny_lam):
    import copy

    cuda_lam = copy.deepcopy(tiny_lam).to("cuda")

    def make(lam, **options):
        return ScoreLatentActions(AnnotateLatentActions(PatchEnv(episode_length=5), lam), lam, **options)

    actions = action_sequence(5, 1)[:, 0]
    _, on_cpu = run_episode(make(tiny_lam, per_step=True), actions)
    _, on_gpu = run_episode(make(cuda_lam, per_step=True), actions)
    for cpu_info, gpu_info in zip(on_cpu, on_gpu):
        np.testing.assert_allclose(gpu_info["latent_action"], cpu_info["latent_action"], atol=1e-4)
        for key in ("ssim_gain", "mse_gain"):
            np.testing.assert_allclose(gpu_info["lam_step_metrics"][key], cpu_info["lam_step_metrics"][key], atol=1e-4)
    # The default mode runs the CUDA LAM in the worker thread.
    cpu_default, gpu_default = make(tiny_lam, batch_steps=2), make(cuda_lam, batch_steps=2)
    try:
        for cpu_summary, gpu_summary in zip(episode_summaries(cpu_default, 2, 5), episode_summaries(gpu_default, 2, 5)):
            for key in ("ssim_gain", "mse_gain"):
                np.testing.assert_allclose(gpu_summary[key], cpu_summary[key], atol=1e-4)
    finally:
        cpu_default.close()
        gpu_default.close()


class ProtocolModule(torch.nn.Module):
    """A user's own torch LAM written to the protocol: numpy uint8 frames in, numpy out."""

    def __init__(self):
        super().__init__()
        self.fake = FakeLAM()
        self.latent_dim, self.image_size, self.can_predict = self.fake.latent_dim, self.fake.image_size, True
        self.scale = torch.nn.Parameter(torch.ones(()))

    def encode(self, obs, next_obs):
        return self.fake.encode(obs, next_obs)

    def predict(self, obs, z):
        assert isinstance(z, np.ndarray) and z.dtype == np.float32
        return self.fake.predict(obs, z)


def test_a_foreign_torch_lam_gets_the_protocols_numpy_frames():
    actions = action_sequence(4, 1)[:, 0]
    _, infos = run_episode(ScoreLatentActions(PatchEnv(episode_length=4), ProtocolModule(), per_step=True), actions)
    _, expected = run_episode(ScoreLatentActions(PatchEnv(episode_length=4), FakeLAM(), per_step=True), actions)
    for info, reference in zip(infos, expected):
        np.testing.assert_array_equal(info["latent_action"], reference["latent_action"])
        np.testing.assert_array_equal(info["lam_step_metrics"]["mse_gain"], reference["lam_step_metrics"]["mse_gain"])


def test_real_lam_on_a_latent_gym_task(tiny_lam):
    import latent_gym.envs  # noqa: F401  (registers the ids)
    from latent_gym.envs.franka import FRANKA_TASKS

    if not FRANKA_TASKS:
        pytest.skip("no Franka task registered yet")
    env = gym.make(f"latent_gym/{FRANKA_TASKS[0][0]}", obs_type="pixels", image_size=32)
    env = ScoreLatentActions(AnnotateLatentActions(env, tiny_lam), tiny_lam, probe_every=1, per_step=True)
    try:
        env.action_space.seed(0)
        for episode in range(2):  # the probes hold out whole episodes: two short ones
            env.reset(seed=episode)
            for _ in range(2):
                _, _, _, _, info = env.step(env.action_space.sample())
                assert info["latent_action"].shape == (4,)
                assert np.isfinite(info["lam_step_metrics"]["mse_gain"]) or info["lam_step_metrics"]["identical_frames"]
        probes = env.fit_probes()
        assert (probes["probe_train_pairs"], probes["probe_held_out_pairs"]) == (2, 2)
    finally:
        env.close()


def test_real_lam_on_metaworld_frames_from_render(tiny_lam):
    pytest.importorskip("metaworld")
    from latent_gym.data.policies import MetaworldConventions

    env = MetaworldConventions(gym.make("Meta-World/MT1", env_name="reach-v3", render_mode="rgb_array", width=32, height=32))
    env = ScoreLatentActions(env, tiny_lam, per_step=True)
    try:
        assert env.frame_source.kind == "render"
        env.reset(seed=0)
        env.action_space.seed(0)
        for _ in range(2):
            _, _, _, _, info = env.step(env.action_space.sample())
        assert info["latent_action"].shape == (4,) and set(info["lam_step_metrics"]) == {
            "ssim_gain",
            "mse_gain",
            "ssim_copy_error",
            "mse_copy_error",
            "identical_frames",
        }
    finally:
        env.close()


def test_a_rendered_frame_gone_black_is_warned_about_once_naming_the_env():
    from fakes import BLACKOUT_ENV_ID
    from latent_gym.wrappers._constant_frames import ConstantFrameWarning

    env = gym.make(BLACKOUT_ENV_ID, black_after=2, episode_length=6, obs_mode="state", render_mode="rgb_array")
    env = ScoreLatentActions(env, FakeLAM())
    assert env.frame_source.kind == "render"
    env.reset(seed=0)
    with pytest.warns(ConstantFrameWarning, match=f"ScoreLatentActions: env {BLACKOUT_ENV_ID} .*constant frame") as caught:
        for _ in range(6):
            env.step(np.full(2, 0.5, np.float32))
    assert sum(issubclass(warning.category, ConstantFrameWarning) for warning in caught) == 1


@pytest.fixture
def probe_split(monkeypatch):
    """The (z_train, z_val) every probe fit of the score wrappers is given."""
    import latent_gym.wrappers._scoring as scoring

    calls, real = [], scoring.fit_probes

    def spy(z_train, a_train, z_val, a_val, seed=0):
        calls.append((np.asarray(z_train), np.asarray(z_val)))
        return real(z_train, a_train, z_val, a_val, seed=seed)

    monkeypatch.setattr(scoring, "fit_probes", spy)
    return calls


def sides_of_episodes(latents_by_episode: dict, z_train: np.ndarray, z_val: np.ndarray) -> dict:
    """episode -> the set of sides ("train", "val") its latents landed on (zero latents, of
    identical frames, say nothing about their episode and are skipped)."""
    sides = {}
    for episode, latents in latents_by_episode.items():
        for z in latents:
            if not z.any():
                continue
            for side, part in (("train", z_train), ("val", z_val)):
                if (part == z).all(axis=1).any():
                    sides.setdefault(episode, set()).add(side)
    return sides


def test_probes_hold_out_whole_episodes(probe_split):
    env = ScoreLatentActions(PatchEnv(episode_length=6), FakeLAM(), probe_val_fraction=0.3, per_step=True)
    rng = np.random.default_rng(0)
    latents_by_episode = {}
    for episode in range(8):
        _, infos = run_episode(env, rng.uniform(0.2, 1.0, (6, 2)).astype(np.float32) * rng.choice([-1, 1], 2), seed=episode)
        latents_by_episode[episode] = [info["latent_action"] for info in infos]
    probes = env.fit_probes()
    z_train, z_val = probe_split[-1]
    sides = sides_of_episodes(latents_by_episode, z_train, z_val)
    assert len(sides) == 8 and all(len(side) == 1 for side in sides.values()), f"an episode on both sides: {sides}"
    held_out = sorted(episode for episode, side in sides.items() if side == {"val"})
    from latent_gym.data import split_episodes

    assert held_out == split_episodes(8, 0.3, 0)[1].tolist(), "the episode splitter of latent-gym score"
    assert probes["probe_held_out_episodes"] == len(held_out) == 2
    assert probes["probe_held_out_pairs"] == len(z_val) and probes["probe_train_pairs"] == len(z_train)


def test_vector_probes_hold_out_whole_sub_env_episodes(probe_split):
    num_envs, episode_length, steps = 3, 4, 30
    wrapped, _, infos = run_vector(
        lambda envs: vector.ScoreLatentActions(envs, FakeLAM(), per_step=True),
        gym.vector.SyncVectorEnv,
        num_envs,
        episode_length,
        steps,
    )
    latents_by_episode = {}
    for step, info in enumerate(infos):
        for index in np.flatnonzero(info["_latent_action"]):
            # NEXT_STEP: each episode is episode_length steps, then one reset step.
            latents_by_episode.setdefault((index, step // (episode_length + 1)), []).append(info["latent_action"][index])
    wrapped.fit_probes()
    z_train, z_val = probe_split[-1]
    sides = sides_of_episodes(latents_by_episode, z_train, z_val)
    assert len(sides) == len(latents_by_episode) and all(len(side) == 1 for side in sides.values()), sides
    assert {"train"} in sides.values() and {"val"} in sides.values()


def test_probes_need_two_episodes():
    env = ScoreLatentActions(PatchEnv(episode_length=6), FakeLAM(), probe_every=1)
    _, infos = run_episode(env, np.full((6, 2), 0.5, np.float32))
    assert "linear_probe" not in infos[-1]["lam_metrics"], "one episode cannot be split by episode"
    with pytest.raises(ValueError, match="at least 2 episodes"):
        env.fit_probes()
    _, infos = run_episode(env, np.full((6, 2), -0.5, np.float32), seed=1)
    assert infos[-1]["lam_metrics"]["probe_held_out_episodes"] == 1


# ----------------------------------------------------------------------------- deferred scoring
def episode_summaries(env, episodes: int, episode_length: int) -> list[dict]:
    actions = action_sequence(episodes * episode_length, 1)[:, 0]
    summaries = []
    for episode in range(episodes):
        _, infos = run_episode(env, actions[episode * episode_length : (episode + 1) * episode_length], seed=episode)
        summaries.append(infos[-1]["lam_metrics"])
    return summaries


def assert_same_summaries(first: list[dict], second: list[dict]) -> None:
    assert [sorted(s) for s in first] == [sorted(s) for s in second]
    for a, b in zip(first, second):
        for key in a:
            np.testing.assert_allclose(a[key], b[key], rtol=1e-6, equal_nan=True, err_msg=key)


@pytest.mark.parametrize("background", [False, True])
@pytest.mark.parametrize("batch_steps", [1, 4, 64])
def test_deferred_scoring_gives_the_per_step_episode_metrics(background, batch_steps):
    per_step = ScoreLatentActions(PatchEnv(episode_length=7), FakeLAM(), per_step=True)
    lam = FakeLAM()
    deferred = ScoreLatentActions(PatchEnv(episode_length=7), lam, batch_steps=batch_steps, background=background)
    expected, got = episode_summaries(per_step, 3, 7), episode_summaries(deferred, 3, 7)
    assert_same_summaries(expected, got)
    assert per_step.fit_probes() == deferred.fit_probes()
    # Batched off the step path: a 7-step episode makes ceil(7 / batch_steps) FDM calls, not 7.
    assert len(lam.predict_batches) == 3 * math.ceil(7 / batch_steps)
    deferred.close()


def test_deferred_step_infos_are_the_envs_own():
    env = ScoreLatentActions(PatchEnv(episode_length=4), FakeLAM(), batch_steps=2)
    _, infos = run_episode(env, action_sequence(4, 1)[:, 0])
    assert all("lam_step_metrics" not in info and "latent_action" not in info for info in infos)
    assert infos[-1]["lam_metrics"]["steps"] == 4


def test_deferred_scoring_with_a_real_lam_and_an_annotator_matches_per_step(tiny_lam):
    def make(**options):
        return ScoreLatentActions(AnnotateLatentActions(PatchEnv(episode_length=5), tiny_lam), tiny_lam, **options)

    expected = episode_summaries(make(per_step=True), 2, 5)
    deferred = make(batch_steps=3, background=True)
    got = episode_summaries(deferred, 2, 5)
    deferred.close()
    assert_same_summaries(expected, got)


@pytest.mark.parametrize("vector_class", [gym.vector.SyncVectorEnv])
def test_deferred_vector_scoring_gives_the_per_step_episode_metrics(vector_class):
    num_envs, episode_length, steps = 3, 4, 14
    lam = FakeLAM()
    _, _, expected = run_vector(
        lambda envs: vector.ScoreLatentActions(envs, FakeLAM(), per_step=True), vector_class, num_envs, episode_length, steps
    )
    _, _, got = run_vector(
        lambda envs: vector.ScoreLatentActions(envs, lam, batch_steps=5), vector_class, num_envs, episode_length, steps
    )
    ends = [(e["lam_metrics"], e["_lam_metrics"]) for e in expected if "lam_metrics" in e]
    assert len(ends) == len([g for g in got if "lam_metrics" in g]) > 0
    for (metrics, mask), step in zip(ends, [g for g in got if "lam_metrics" in g]):
        np.testing.assert_array_equal(mask, step["_lam_metrics"])
        for key, values in metrics.items():
            np.testing.assert_allclose(values, step["lam_metrics"][key], rtol=1e-6, equal_nan=True, err_msg=key)
    assert max(lam.predict_batches) > num_envs  # batches span several vector steps


def test_sampled_deferred_scoring_reports_an_interval_around_the_full_figure():
    full = episode_summaries(ScoreLatentActions(PatchEnv(episode_length=60), FakeLAM(), per_step=True), 1, 60)[0]
    env = ScoreLatentActions(PatchEnv(episode_length=60), FakeLAM(), sample_fraction=0.5, sample_seed=3)
    sampled = episode_summaries(env, 1, 60)[0]
    assert sampled["steps"] == 60 and 15 <= sampled["sampled_steps"] <= 45
    for name in ("ssim_gain", "mse_gain"):
        low, high = sampled[f"{name}_interval"]
        assert low <= sampled[name] <= high and low < high
        assert low <= full[name] <= high, (name, low, full[name], high)


@pytest.mark.parametrize(
    "options, problem",
    [
        ({"batch_steps": 0}, "batch_steps"),
        ({"sample_fraction": 0.0}, "sample_fraction"),
        ({"per_step": True, "sample_fraction": 0.5}, "deferred scoring"),
        ({"per_step": True, "background": True}, "deferred scoring"),
        ({"background": "yes"}, "background must be"),
    ],
)
def test_bad_scoring_modes_are_named(options, problem):
    with pytest.raises(ValueError, match=problem):
        ScoreLatentActions(PatchEnv(), FakeLAM(), **options)


# ------------------------------------------------------------ the worker thread (the default)
class ThreadRecordingLAM(FakeLAM):
    """A FakeLAM that records the thread of each FDM call."""

    def __init__(self):
        super().__init__()
        self.predict_threads: list[threading.Thread] = []

    def predict(self, obs, z):
        self.predict_threads.append(threading.current_thread())
        return super().predict(obs, z)


def test_the_default_scores_deferred_batches_in_a_worker_thread():
    lam = ThreadRecordingLAM()
    env = ScoreLatentActions(PatchEnv(episode_length=6), lam, batch_steps=4)
    assert env.background and not env.per_step
    assert ScoreLatentActions(PatchEnv(), FakeLAM(), per_step=True).background is False
    assert ScoreLatentActions(PatchEnv(), FakeLAM(), background=False).background is False
    envs = gym.vector.SyncVectorEnv([lambda: PatchEnv() for _ in range(2)])
    assert vector.ScoreLatentActions(envs, FakeLAM()).background
    envs.close()
    try:
        episode_summaries(env, 2, 6)
    finally:
        env.close()
    assert len(lam.predict_threads) == 4  # 2 episodes of 6 steps: one full batch of 4 and the end of each
    assert all(thread is not threading.main_thread() for thread in lam.predict_threads)
    assert {thread.name.split("_")[0] for thread in lam.predict_threads} == {"score-latent-actions"}

    inline = ThreadRecordingLAM()
    episode_summaries(ScoreLatentActions(PatchEnv(episode_length=6), inline, batch_steps=4, background=False), 2, 6)
    assert inline.predict_threads == [threading.main_thread()] * 4


def assert_identical_summaries(first: list[dict], second: list[dict]) -> None:
    assert [list(s) for s in first] == [list(s) for s in second]
    for a, b in zip(first, second):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)  # exactly, NaN == NaN


@pytest.mark.parametrize("batch_steps", [1, 3, 64])
@pytest.mark.parametrize("options", [{}, {"sample_fraction": 0.5, "probe_every": 2}])
def test_thread_and_inline_deferred_scoring_give_identical_metrics(batch_steps, options):
    thread = ScoreLatentActions(PatchEnv(episode_length=7), FakeLAM(), batch_steps=batch_steps, **options)
    inline = ScoreLatentActions(PatchEnv(episode_length=7), FakeLAM(), batch_steps=batch_steps, background=False, **options)
    try:
        assert_identical_summaries(episode_summaries(thread, 4, 7), episode_summaries(inline, 4, 7))
        assert_identical_summaries(list(thread.metrics_queue), list(inline.metrics_queue))
        assert thread.fit_probes() == inline.fit_probes()
    finally:
        thread.close()


def test_thread_and_inline_deferred_vector_scoring_give_identical_metrics():
    def run(**mode):
        return run_vector(
            lambda envs: vector.ScoreLatentActions(envs, FakeLAM(), batch_steps=5, probe_every=3, **mode),
            gym.vector.SyncVectorEnv,
            num_envs=3,
            episode_length=4,
            steps=14,
        )

    (thread_env, _, thread_infos), (inline_env, _, inline_infos) = run(), run(background=False)
    assert thread_env.background and not inline_env.background
    ends = [(t, i) for t, i in zip(thread_infos, inline_infos) if "lam_metrics" in t or "lam_metrics" in i]
    assert len(ends) == 3
    for thread_info, inline_info in ends:
        np.testing.assert_array_equal(thread_info["_lam_metrics"], inline_info["_lam_metrics"])
        assert list(thread_info["lam_metrics"]) == list(inline_info["lam_metrics"])
        for key, values in thread_info["lam_metrics"].items():
            np.testing.assert_array_equal(values, inline_info["lam_metrics"][key], err_msg=key)
    assert "linear_probe" in ends[-1][0]["lam_metrics"]
    assert thread_env.fit_probes() == inline_env.fit_probes()
    thread_env.close()


def test_thread_and_inline_give_identical_metrics_with_a_real_lam(tiny_lam):
    def make(**options):
        return ScoreLatentActions(AnnotateLatentActions(PatchEnv(episode_length=5), tiny_lam), tiny_lam, batch_steps=3, **options)

    thread, inline = make(), make(background=False)
    try:
        assert_identical_summaries(episode_summaries(thread, 2, 5), episode_summaries(inline, 2, 5))
    finally:
        thread.close()


def test_close_stops_the_worker_thread():
    lam = ThreadRecordingLAM()
    env = ScoreLatentActions(PatchEnv(episode_length=50), lam, batch_steps=2)
    env.reset(seed=0)
    for action in action_sequence(5, 1)[:, 0]:  # two batches, one transition left waiting
        env.step(action)
    (worker,) = set(lam.predict_threads)
    assert worker.is_alive()
    env.close()
    assert not worker.is_alive()
    env.close()  # twice is fine


def test_an_error_of_the_lam_in_the_worker_is_raised_by_the_episode_end():
    env = ScoreLatentActions(PatchEnv(episode_length=3), BrokenFDM(lambda p: p * np.nan), batch_steps=64)
    env.reset(seed=0)
    try:
        for _ in range(2):
            env.step(np.ones(2, np.float32))
        with pytest.raises(ValueError, match="NaN or infinite pixels"):
            env.step(np.ones(2, np.float32))
    finally:
        env.close()


UNCLOSED_SCORER = """
import threading

from fakes import PatchEnv, action_sequence
from latent_gym.lam import LAMConfig, build
from latent_gym.wrappers import ScoreLatentActions

lam = build(LAMConfig(paradigm="lapo", regularizer="ae", latent_dim=4, image_size=16, width=4, depth=2)).eval()
env = ScoreLatentActions(PatchEnv(episode_length=100), lam, batch_steps=4)
env.reset(seed=0)
for action in action_sequence(9, 1)[:, 0]:  # the last batch is submitted by the 8th step
    env.step(action)
assert any(thread.name.startswith("score-latent-actions") for thread in threading.enumerate())
print("stepped", flush=True)
# no env.close(): the interpreter must still exit promptly and quietly
"""


def test_an_unclosed_scorer_exits_promptly_with_empty_stderr():
    import subprocess
    import sys
    import time

    from fakes import child_env

    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-c", UNCLOSED_SCORER], capture_output=True, text=True, env=child_env(), timeout=300)
    elapsed = time.perf_counter() - start
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    assert result.stdout == "stepped\n"
    assert elapsed < 120, f"{elapsed:.1f} s"  # imports included, on a loaded 2-core machine
