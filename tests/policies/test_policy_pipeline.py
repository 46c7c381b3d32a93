"""train_policy: every strategy trains from tiny data (loss falls), stages resume exactly, and
bad inputs get errors that name them."""

import json

import numpy as np
import pytest

from fakes import record_fake_episodes, tiny_config
from fakes.envs import ENV_ID
from fakes.policies import tiny_policy, tiny_stage
from latent_gym.policies import STRATEGIES, TrainPolicyConfig, load_policy, train_policy


def _config(strategy, out, demos, videos=None, lam=None, **overrides):
    settings = dict(
        strategy=strategy, demos=str(demos), out=str(out), videos=None if videos is None else str(videos),
        lam=None if lam is None else str(lam), policy=tiny_policy(), stage=tiny_stage(), pretrain=tiny_stage(),
    )  # fmt: skip
    settings.update(overrides)
    return TrainPolicyConfig(**settings)


@pytest.mark.parametrize("strategy", STRATEGIES.names())
def test_every_strategy_trains_and_its_loss_falls(tmp_path, strategy, demos, videos, raw_videos, lam_dir):
    entry = STRATEGIES[strategy]
    uses = entry.uses_latents
    video_input = {"annotation": videos, "recording": raw_videos, None: None}[entry.videos]
    result = train_policy(_config(strategy, tmp_path / strategy, demos, video_input, lam_dir if uses else None))
    losses = [record["loss"] for record in result.final.history]
    assert losses[-1] < losses[0]
    policy = load_policy(tmp_path / strategy)
    assert policy.config.head == STRATEGIES[strategy].head
    assert policy.checkpoint_extra["strategy"] == strategy
    assert policy.checkpoint_extra["training"]["steps"] == 20
    assert (result.pretraining is not None) == (STRATEGIES[strategy].pretraining is not None)
    if uses:
        assert policy.checkpoint_extra["lam"]["latent_dim"] == 4
    frames = np.zeros((2, 16, 16, 3), np.uint8)
    assert policy.predict({"pixels": frames})[0].shape == (2, 2)


def test_lap_inherits_the_stage_two_latent_head_and_dap_does_not(tmp_path, demos, videos, lam_dir):
    train_policy(_config("dap", tmp_path / "dap", demos, videos, lam_dir))
    stage_two = load_policy(tmp_path / "dap" / "pretrain")
    lap = _config(
        "lap",
        tmp_path / "lap",
        demos,
        videos,
        lam_dir,
        pretrained=str(tmp_path / "dap" / "pretrain"),
        stage=tiny_stage(steps=1, head_lr=0.0, backbone_lr=0.0),
    )
    train_policy(lap)
    policy = load_policy(tmp_path / "lap")
    for name, value in stage_two.latent_head.state_dict().items():
        np.testing.assert_array_equal(policy.latent_head.state_dict()[name], value)
    assert not (tmp_path / "lap" / "pretrain").exists()  # reused, not retrained


def test_an_interrupted_stage_resumes_to_the_same_weights(tmp_path, demos, monkeypatch):
    import latent_gym.policies.training as training

    stage = tiny_stage(steps=12, save_every=5)
    whole = train_policy(_config("scratch", tmp_path / "whole", demos, stage=stage))
    real_step, calls = training.optimizer_step, []

    def crash_at_step_eight(*args, **kwargs):
        calls.append(1)
        if len(calls) == 8:
            raise KeyboardInterrupt  # killed after the checkpoint at step 5
        return real_step(*args, **kwargs)

    monkeypatch.setattr(training, "optimizer_step", crash_at_step_eight)
    with pytest.raises(KeyboardInterrupt):
        train_policy(_config("scratch", tmp_path / "parts", demos, stage=stage))
    monkeypatch.setattr(training, "optimizer_step", real_step)
    assert json.loads((tmp_path / "parts" / "trainer_state.json").read_text())["step"] == 5
    resumed = train_policy(_config("scratch", tmp_path / "parts", demos, stage=stage))
    assert resumed.final.steps == whole.final.steps == 12
    a, b = load_policy(tmp_path / "whole"), load_policy(tmp_path / "parts")
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
        np.testing.assert_allclose(x, y, atol=1e-6, err_msg=name)


@pytest.mark.parametrize("stop_at", [3, 8], ids=["in-pretraining", "in-final-stage"])
def test_a_stop_in_either_stage_ends_the_run_and_resumes_to_the_same_weights(
    tmp_path, demos, videos, lam_dir, monkeypatch, stop_at
):
    import latent_gym.policies.training as training
    from fakes.signals import signal_at_call
    from latent_gym.policies.strategy_training import PRETRAIN_DIR
    from latent_gym.stops import Stopped

    stages = dict(pretrain=tiny_stage(steps=6), stage=tiny_stage(steps=4))  # optimizer steps 1-6, then 7-10
    train_policy(_config("dap", tmp_path / "whole", demos, videos, lam_dir, **stages))
    signal_at_call(monkeypatch, training, "optimizer_step", stop_at)
    in_pretraining = stop_at <= 6
    expected = "dap: pretraining at step 3 of 6" if in_pretraining else "dap at step 2 of 4"
    with pytest.raises(Stopped, match=expected):
        train_policy(_config("dap", tmp_path / "parts", demos, videos, lam_dir, **stages))
    monkeypatch.undo()
    pretrain_state = json.loads((tmp_path / "parts" / PRETRAIN_DIR / "trainer_state.json").read_text())
    assert pretrain_state["step"] == (3 if in_pretraining else 6)
    # Nothing downstream of a stopped pretraining: the final stage has not started.
    assert (tmp_path / "parts" / "trainer_state.json").is_file() != in_pretraining
    resumed = train_policy(_config("dap", tmp_path / "parts", demos, videos, lam_dir, **stages))
    assert resumed.final.steps == 4
    for folder in (PRETRAIN_DIR, "."):
        a, b = load_policy(tmp_path / "whole" / folder), load_policy(tmp_path / "parts" / folder)
        for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
            np.testing.assert_array_equal(x, y, err_msg=f"{folder}: {name}")


def test_resuming_with_other_settings_is_refused(tmp_path, demos):
    train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=2)))
    with pytest.raises(ValueError, match="other settings"):
        train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=4, random_shift=0)))


def test_latent_strategies_need_videos_and_a_lam(tmp_path, demos):
    with pytest.raises(ValueError, match="pass --videos"):
        _config("lap", tmp_path / "p", demos)
    with pytest.raises(ValueError, match="has no pretraining"):
        _config("scratch", tmp_path / "p", demos, pretrained=str(tmp_path))


def test_action_free_demos_are_refused(tmp_path, raw_videos):
    with pytest.raises(ValueError, match="is action-free"):
        train_policy(_config("scratch", tmp_path / "p", raw_videos))


def test_videos_with_actions_are_refused(tmp_path, demos, lam_dir):
    from latent_gym.data import AnnotateConfig, annotate
    from latent_gym.data.annotation import lam_fingerprint

    with pytest.raises(ValueError, match="holds action-labelled episodes"):
        annotate(AnnotateConfig(lam=str(lam_dir), data=str(demos), out=str(tmp_path / "ann"), show_progress=False))
    # An annotation whose source recording carries actions (written by hand) is refused by train-policy too.
    forged = tmp_path / "forged"
    forged.mkdir()
    header = {
        "format": "latent_gym.annotation",
        "version": 1,
        "source": str(demos),
        "lam": lam_fingerprint(lam_dir),
        "episodes": 0,
    }
    (forged / "annotation.json").write_text(json.dumps(header))
    with pytest.raises(ValueError, match="holds action-labelled episodes"):
        train_policy(_config("dap", tmp_path / "p", demos, forged, lam_dir))


def test_a_lam_whose_latent_size_differs_is_refused(tmp_path, demos, videos):
    from latent_gym.lam import build, save

    other = save(build(tiny_config(latent_dim=6)), tmp_path / "lam6")
    with pytest.raises(ValueError, match="latent_dim 6 but --videos .* holds 4-dim latents"):
        train_policy(_config("dap", tmp_path / "p", demos, videos, other))


def test_pretrained_of_the_wrong_kind_is_refused(tmp_path, demos, videos, lam_dir):
    train_policy(_config("scratch", tmp_path / "scratch", demos, stage=tiny_stage(steps=1)))
    with pytest.raises(ValueError, match="starts from a Stage II model"):
        train_policy(_config("lap", tmp_path / "lap", demos, videos, lam_dir, pretrained=str(tmp_path / "scratch")))


def test_a_policy_for_another_action_size_is_refused_by_evaluation(tmp_path, demos):
    from latent_gym.evaluation import evaluate

    train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=1)))
    with pytest.raises(ValueError, match="outputs 2-dim actions but latent_gym/FrankaLiftCube-v0"):
        evaluate(
            load_policy(tmp_path / "p"),
            "latent_gym/FrankaLiftCube-v0",
            episodes=1,
            num_envs=1,
            vectorization_mode="sync",
            show_progress=False,
        )


def test_evaluation_of_a_policy_reproduces_with_its_seeds(tmp_path):
    from latent_gym.evaluation import evaluate

    demos = record_fake_episodes(tmp_path / "pixel-demos", range(3), image_size=16)
    train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=2)))
    policy = load_policy(tmp_path / "p")
    runs = [evaluate(policy, ENV_ID, episodes=3, num_envs=2, vectorization_mode="sync", show_progress=False) for _ in range(2)]
    assert [e.seed for e in runs[0].episodes] == [1_000_000, 1_000_001, 1_000_002]
    assert runs[0].episodes == runs[1].episodes
    assert runs[0].eval_info()["per_task"] == runs[1].eval_info()["per_task"]


def test_proprio_policies_read_the_recorded_state(tmp_path, lam_dir, demos):
    from latent_gym.data import AnnotateConfig, annotate

    videos = record_fake_episodes(tmp_path / "videos", range(3), strip_actions=True, image_size=16, obs_type="pixels_state")
    labelled = record_fake_episodes(tmp_path / "demos", range(100, 103), image_size=16, obs_type="pixels_state")
    annotate(AnnotateConfig(lam=str(lam_dir), data=str(videos), out=str(tmp_path / "ann"), show_progress=False))
    train_policy(_config("jap", tmp_path / "p", labelled, tmp_path / "ann", lam_dir, proprio=True))
    policy = load_policy(tmp_path / "p")
    assert policy.config.proprio_dim == 2 and policy.env_kwargs()["obs_type"] == "pixels_state"
    frames = np.zeros((1, 16, 16, 3), np.uint8)
    near, _ = policy.predict({"pixels": frames, "state": np.zeros((1, 2))}, episode_start=np.ones(1, bool))
    far, _ = policy.predict({"pixels": frames, "state": np.full((1, 2), 50.0)}, episode_start=np.ones(1, bool))
    assert not np.allclose(near, far)
    lerobot_style, _ = policy.predict({"pixels": frames, "agent_pos": np.full((1, 2), 50.0)}, episode_start=np.ones(1, bool))
    np.testing.assert_array_equal(lerobot_style, far)  # LeRobot's key for the same state
    with pytest.raises(ValueError, match="obs_type='pixels_state'"):
        policy.predict({"pixels": frames})
    with pytest.raises(ValueError, match="has no state vectors"):
        train_policy(_config("scratch", tmp_path / "q", demos, proprio=True))


def test_acting_settings_may_change_when_a_stage_resumes(tmp_path, demos):
    import dataclasses

    train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=2)))
    ensemble = dataclasses.replace(tiny_policy(), execution="ensemble", action_steps=2)
    result = train_policy(_config("scratch", tmp_path / "p", demos, policy=ensemble, stage=tiny_stage(steps=4)))
    assert result.final.steps == 4


# Recorded from the pre-refactor stage trainer (commit 47b3109, its own loop) on this machine: the
# loss of every optimizer step of JAP-DAP's joint pretraining and final stage, and the logged windows.
POLICY_REFERENCE = {
    "steps": [2.5639312267303467, 2.987450122833252, 3.1625921726226807, 2.373589515686035,
              1.8525199890136719, 1.8817663192749023, 2.292712688446045, 2.3319380283355713],
    "pretrain": [2.7756906747817993, 2.768090844154358],
    "final": [1.867143154144287, 2.312325358390808],
}  # fmt: skip


def test_the_shared_loop_leaves_a_fixed_seed_policy_run_unchanged(tmp_path, demos, raw_videos, monkeypatch):
    """JAP-DAP (L_latent + L_act, then L_act; warm-up, random shift) trains to the very losses of the
    pre-refactor stage trainer (reference recorded from commit 47b3109 on this machine)."""
    import torch

    from fakes.losses import record_losses
    from latent_gym.data import AnnotateConfig, annotate
    from latent_gym.lam import build, save

    torch.manual_seed(0)  # the session's LAM fixture depends on the tests run before it
    lam_dir = save(build(tiny_config()), tmp_path / "lam")
    videos = tmp_path / "videos"
    annotate(AnnotateConfig(lam=str(lam_dir), data=str(raw_videos), out=str(videos), show_progress=False))
    losses = record_losses(monkeypatch)
    stages = dict(pretrain=tiny_stage(steps=4, log_every=2, warmup_steps=2), stage=tiny_stage(steps=4, log_every=2))
    result = train_policy(_config("jap-dap", tmp_path / "jap-dap", demos, videos, lam_dir, **stages))
    observed = {
        "steps": losses,
        "pretrain": [r["loss"] for r in result.pretraining.history],
        "final": [r["loss"] for r in result.final.history],
    }
    assert observed["steps"] == POLICY_REFERENCE["steps"]
    for name in ("pretrain", "final"):
        np.testing.assert_allclose(observed[name], POLICY_REFERENCE[name], rtol=0, atol=1e-7)


def test_a_stage_resumed_in_another_world_size_does_not_replay_step_zeros_order(tmp_path, demos, monkeypatch):
    """Saved by 2 processes, resumed by 1: the saved RNG streams cannot be replayed, so the stage
    reseeds with the step as the LAM trainer does (seed_rank(seed, rank, step)), not as at step 0."""
    import torch

    import latent_gym.policies.training as training
    from latent_gym.training.loop import seed_rank

    real, drawn = training.batch_images, []

    def recording(samples, index, shift, device):
        drawn.append((len(samples), index.clone()))
        return real(samples, index, shift, device)

    monkeypatch.setattr(training, "batch_images", recording)
    train_policy(_config("scratch", tmp_path / "whole", demos, stage=tiny_stage(steps=4)))
    whole = [index for _, index in drawn]

    def first_draw_resumed(name: str, saved_world_size: int) -> tuple[int, torch.Tensor]:
        """(samples, first batch index) of a 4-step stage resumed from a step-2 checkpoint."""
        train_policy(_config("scratch", tmp_path / name, demos, stage=tiny_stage(steps=2)))
        state_path = tmp_path / name / "trainer_state.json"
        state_path.write_text(json.dumps({**json.loads(state_path.read_text()), "world_size": saved_world_size}))
        drawn.clear()
        train_policy(_config("scratch", tmp_path / name, demos, stage=tiny_stage(steps=4)))
        return drawn[0]

    assert torch.equal(first_draw_resumed("same", 1)[1], whole[2])  # the saved stream goes on
    count, first = first_draw_resumed("other", 2)

    def first_draw(step: int) -> torch.Tensor:
        seed_rank(0, 0, step)
        return torch.randint(0, count, (len(first),))

    assert torch.equal(whole[0], first_draw(0)) and torch.equal(first, first_draw(2))
    assert not torch.equal(first, whole[0])


def test_a_finished_stage_is_returned_as_it_is(tmp_path, demos):
    first = train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=4)))
    times = {path.name: path.stat().st_mtime_ns for path in (tmp_path / "p").iterdir()}
    again = train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=4)))
    assert again.final.steps == 4 and again.final.history == first.final.history
    assert {path.name: path.stat().st_mtime_ns for path in (tmp_path / "p").iterdir() if path.name != "metrics.jsonl"} == {
        name: time for name, time in times.items() if name != "metrics.jsonl"
    }


def test_the_video_pretraining_control_learns_the_next_frame_without_latents(tmp_path, demos, raw_videos, videos, lam_dir):
    result = train_policy(_config("video-dap", tmp_path / "control", demos, raw_videos, pretrain=tiny_stage(steps=10)))
    frames = [record["frame_mse"] for record in result.pretraining.history]
    assert frames[-1] < frames[0]
    pretrained = load_policy(tmp_path / "control" / "pretrain")
    assert pretrained.config.head == "frame" and pretrained.config.latent_dim == 0
    policy = load_policy(tmp_path / "control")
    for name, value in pretrained.backbone.state_dict().items():  # inherited, then trained on: not equal, same shape
        assert policy.backbone.state_dict()[name].shape == value.shape
    assert policy.checkpoint_extra["lam"] is None
    with pytest.raises(ValueError, match="pass --videos"):
        _config("video-dap", tmp_path / "x", demos)
    with pytest.raises(ValueError, match="action-free|actions"):  # an annotation is not a recording of frames
        train_policy(_config("video-dap", tmp_path / "y", demos, demos))


def test_jap_logs_its_two_loss_terms_apart(tmp_path, demos, videos, lam_dir):
    result = train_policy(
        _config("jap", tmp_path / "jap", demos, videos, lam_dir, stage=tiny_stage(latent_loss_per_dimension=True))
    )
    record = result.final.history[-1]
    assert {"latent_mse", "act_mse"} <= set(record)
    assert record["loss"] == pytest.approx(record["latent_mse"] + record["act_mse"], rel=1e-4)


def test_a_policy_stage_logs_to_tensorboard_when_asked(tmp_path, demos):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    result = train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=10, log="tensorboard")))
    events = EventAccumulator(str(tmp_path / "p" / "tensorboard"))
    events.Reload()
    assert [event.step for event in events.Scalars("train/act_mse")] == [r["step"] for r in result.final.history]
    # the tracker is a run setting: resuming with it off is not "other settings"
    assert train_policy(_config("scratch", tmp_path / "p", demos, stage=tiny_stage(steps=10))).final.steps == 10
