"""The real trainer on the real LAM (tiny conv) and FramePairDataset (16x16 moving square)."""

import json
import os
import signal

import numpy as np
import pytest
import torch

import latent_gym.lam as lam
from latent_gym.stops import Stopped
from latent_gym.training import CheckpointError, Components, TrainConfig, learning_rate, train

TINY_LAM = {"paradigm": "lapo", "regularizer": "vae", "latent_dim": 4, "width": 8, "depth": 2}


def config(data, out, **overrides):
    values = dict(
        data=data,
        out=str(out),
        steps=24,
        batch_size=8,
        lr=2e-3,
        val_every=12,
        save_every=12,
        log_every=4,
        val_fraction=0.2,
        val_samples=16,
        progress=False,
    )
    values.update(overrides)
    return TrainConfig(**values)


def weights(folder):
    return lam.load(folder).state_dict()


def same_weights(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_loss_falls_and_outputs_are_written(square_data, tmp_path):
    result = train(config(square_data, tmp_path, steps=40), TINY_LAM)
    train_losses = [r["loss"] for r in result.history if r["split"] == "train"]
    assert result.stop_reason == "completed" and result.step == 40
    assert sum(train_losses[-2:]) < 0.8 * sum(train_losses[:2])
    for name in (
        "model.safetensors",
        "config.json",
        "trainer_state.json",
        "trainer_state.safetensors",
        "metrics.jsonl",
        "training_curve.png",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    assert (tmp_path / "training_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    records = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert records == result.history
    validation = [r for r in records if r["split"] == "val"]
    assert [r["step"] for r in validation] == [12, 24, 36, 40]
    final = result.final_validation
    assert {"loss", "recon_loss", "ssim_gain", "mse_gain", "gain_scored", "gain_excluded"} <= set(final)
    assert final["gain_scored"] + final["gain_excluded"] == final["samples"]
    model = lam.load(tmp_path)
    assert model.checkpoint_extra["training"]["step"] == 40


def test_same_seed_gives_the_same_weights_and_another_seed_does_not(square_data, tmp_path):
    runs = {
        name: train(config(square_data, tmp_path / name, steps=8, val_every=0, save_every=0, seed=seed), TINY_LAM).out
        for name, seed in (("a", 0), ("b", 0), ("c", 1))
    }
    assert same_weights(weights(runs["a"]), weights(runs["b"]))
    assert not same_weights(weights(runs["a"]), weights(runs["c"]))


def test_resumed_run_equals_an_uninterrupted_one(square_data, tmp_path):
    # VAE sampling and mid-epoch resumption both have to line up for the weights to match.
    whole = train(config(square_data, tmp_path / "whole", steps=30), TINY_LAM)
    train(config(square_data, tmp_path / "split", steps=17), TINY_LAM)
    resumed = train(config(square_data, tmp_path / "split", steps=30, resume=True), TINY_LAM)
    assert resumed.step == 30
    assert same_weights(weights(whole.out), weights(resumed.out))
    assert whole.final_validation == resumed.final_validation
    train_steps = [r["step"] for r in resumed.history if r["split"] == "train"]
    assert train_steps == sorted(train_steps)


def test_resuming_a_finished_run_rewrites_nothing(square_data, tmp_path):
    first = train(config(square_data, tmp_path, steps=12), TINY_LAM)

    def contents() -> dict:
        return {path.name: path.read_bytes() for path in tmp_path.iterdir()}

    def checkpoint_times() -> dict:  # the checkpoint itself is not written again
        return {path.name: path.stat().st_mtime_ns for path in tmp_path.glob("*") if path.name != "metrics.jsonl"}

    files, times = contents(), checkpoint_times()
    again = train(config(square_data, tmp_path, steps=12, resume=True), TINY_LAM)
    assert again.step == 12 and again.stop_reason == "completed"
    assert again.final_validation == first.final_validation
    assert contents() == files and checkpoint_times() == times


def test_output_folder_with_a_checkpoint_needs_resume(square_data, tmp_path):
    train(config(square_data, tmp_path, steps=4, val_every=0), TINY_LAM)
    with pytest.raises(ValueError, match="already holds a checkpoint"):
        train(config(square_data, tmp_path, steps=8), TINY_LAM)
    with pytest.raises(ValueError, match="lr: saved 0.002, now 0.01"):
        train(config(square_data, tmp_path, steps=8, lr=1e-2, resume=True), TINY_LAM)
    with pytest.raises(ValueError, match="latent_dim"):
        train(config(square_data, tmp_path, steps=8, resume=True), dict(TINY_LAM, latent_dim=6))


def test_a_run_saved_with_flat_regularizer_fields_resumes(square_data, tmp_path):
    vq = dict(TINY_LAM, regularizer="vq", regularizer_options={"codebook_size": 8})
    train(config(square_data, tmp_path, steps=4, val_every=0), vq)
    state_path = tmp_path / "trainer_state.json"
    state = json.loads(state_path.read_text())
    del state["lam_config"]["regularizer_options"]  # how version 1 of LAMConfig was saved
    state["lam_config"].update(vq_codebook_size=8, vq_beta=0.25, sigreg_t_max=3.0)
    state_path.write_text(json.dumps(state, indent=1))
    assert train(config(square_data, tmp_path, steps=6, val_every=0, resume=True), vq).step == 6


def test_corrupt_checkpoint_on_resume_is_a_clear_error(square_data, tmp_path):
    train(config(square_data, tmp_path, steps=4, val_every=0), TINY_LAM)
    weights_file = tmp_path / "model.safetensors"
    weights_file.write_bytes(weights_file.read_bytes()[:100])
    with pytest.raises(CheckpointError, match="model.safetensors"):
        train(config(square_data, tmp_path, steps=8, resume=True), TINY_LAM)


def test_missing_data_path_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no/such/recording"):
        train(config(str(tmp_path / "no/such/recording"), tmp_path / "out"), TINY_LAM)


def test_batch_larger_than_the_training_split_is_explained(square_data, tmp_path):
    with pytest.raises(ValueError, match="fewer than one batch"):
        train(config(square_data, tmp_path, batch_size=4096), TINY_LAM)


def test_sigterm_checkpoints_and_stops(square_data, tmp_path):
    def loss_then_signal(model, batch):
        loss_then_signal.calls += 1
        if loss_then_signal.calls == 5:
            os.kill(os.getpid(), signal.SIGTERM)
        return model.compute_loss(batch["obs"], batch["next_obs"])

    loss_then_signal.calls = 0

    with pytest.raises(Stopped, match="LAM training at step 5 of 100 stopped by SIGTERM"):
        train(config(square_data, tmp_path, steps=100), TINY_LAM, Components(compute_loss=loss_then_signal))
    state = json.loads((tmp_path / "trainer_state.json").read_text())
    assert state["step"] == 5
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers are restored


def test_time_budget_stops_with_a_validated_checkpoint(square_data, tmp_path):
    result = train(config(square_data, tmp_path, steps=10_000, max_minutes=1e-4), TINY_LAM)
    assert result.stop_reason == "time_budget"
    assert 0 < result.step < 10_000
    assert result.final_validation["loss"] > 0
    assert json.loads((tmp_path / "trainer_state.json").read_text())["step"] == result.step


def test_paradigm_without_fdm_validates_without_gains(square_data, tmp_path):
    result = train(config(square_data, tmp_path, steps=6, val_every=0), dict(TINY_LAM, paradigm="cfd_ae", regularizer="sparsity"))
    assert "delta_loss" in result.final_validation
    assert "ssim_gain" not in result.final_validation


def test_frames_are_resized_to_the_model_image_size(square_data, tmp_path):
    result = train(config(square_data, tmp_path, steps=4, val_every=0), dict(TINY_LAM, image_size=12))
    assert lam.load(result.out).image_size == 12
    assert result.final_validation["samples"] > 0


@pytest.mark.parametrize(
    "regularizer, final_train_loss, final_val_loss",
    [
        # Recorded with the trainer and LAM before issue 10 (float statistics, the closure-built loop).
        ("vae", 0.03862442076206207, 0.03046410083770752),
        ("vq", 0.18730969727039337, 0.33796372413635256),
    ],
)
def test_a_fixed_seed_run_reproduces_the_recorded_losses(square_data, tmp_path, regularizer, final_train_loss, final_val_loss):
    result = train(config(square_data, tmp_path, steps=12, val_every=0, save_every=0), dict(TINY_LAM, regularizer=regularizer))
    train_records = [r for r in result.history if r["split"] == "train"]
    assert [r["step"] for r in train_records] == [4, 8, 12]
    assert train_records[-1]["loss"] == pytest.approx(final_train_loss, rel=1e-6)
    assert result.final_validation["loss"] == pytest.approx(final_val_loss, rel=1e-6)


def test_a_regularizer_registered_here_trains_by_name(square_data, tmp_path):
    from latent_gym.lam import REGULARIZERS
    from latent_gym.lam.regularizers import AERegularizer, NoOptions

    class L1Regularizer(AERegularizer):
        def forward(self, h):
            z, info = super().forward(h)
            return z, {"loss": h.abs().mean(), "magnitude": h.abs().mean().detach()}

    REGULARIZERS.register("l1_toy", config=NoOptions, recommended_weight=0.5)(L1Regularizer)
    try:
        result = train(config(square_data, tmp_path, steps=4, val_every=0), dict(TINY_LAM, regularizer="l1_toy"))
        assert result.history[0]["l1_toy/magnitude"] > 0 and result.history[0]["reg_weight"] == 0.5
        assert isinstance(lam.load(result.out).regularizer, L1Regularizer)
    finally:
        REGULARIZERS.unregister("l1_toy")


def test_statistics_must_be_scalar_tensors(square_data, tmp_path):
    def float_statistics(model, batch):
        loss, stats = model.compute_loss(batch["obs"], batch["next_obs"])
        return loss, {name: float(value) for name, value in stats.items()}

    with pytest.raises(TypeError, match=r"statistics \[.*'loss'.*\] are not scalar tensors"):
        train(config(square_data, tmp_path, steps=2), TINY_LAM, Components(compute_loss=float_statistics))


def test_learning_rate_warmup_and_cosine():
    cfg = TrainConfig(out="x", steps=110, lr=1.0, warmup_steps=10, lr_schedule="cosine", min_lr_ratio=0.0)
    assert learning_rate(cfg, 0) == pytest.approx(0.1)
    assert learning_rate(cfg, 10) == pytest.approx(1.0)
    assert learning_rate(cfg, 60) == pytest.approx(0.5)
    assert learning_rate(cfg, 110) == pytest.approx(0.0, abs=1e-12)


def test_dataloader_workers_do_not_change_the_result(square_data, tmp_path):
    quiet = dict(steps=6, val_every=0, save_every=0)
    in_process = train(config(square_data, tmp_path / "w0", **quiet), TINY_LAM)
    with_workers = train(config(square_data, tmp_path / "w2", num_workers=2, **quiet), TINY_LAM)
    assert same_weights(weights(in_process.out), weights(with_workers.out))


def test_restored_optimizer_moments_take_their_parameters_memory_layout():
    from latent_gym.training.loop import match_parameter_layouts

    conv = torch.nn.Conv2d(3, 4, 3).to(memory_format=torch.channels_last)
    optimizer = torch.optim.AdamW(conv.parameters())
    conv(torch.rand(2, 3, 8, 8)).sum().backward()
    optimizer.step()
    state = optimizer.state_dict()
    for moments in state["state"].values():  # what a checkpoint holds: contiguous tensors
        moments.update({key: value.contiguous() for key, value in moments.items()})
    optimizer.load_state_dict(state)
    weight_state = optimizer.state[conv.weight]
    assert weight_state["exp_avg"].stride() != conv.weight.stride()
    expected = {key: value.clone() for key, value in weight_state.items()}
    match_parameter_layouts(optimizer)
    for key in ("exp_avg", "exp_avg_sq"):
        assert weight_state[key].stride() == conv.weight.stride()
        assert torch.equal(weight_state[key], expected[key])


def test_seed_rank_gives_each_rank_and_each_resume_step_its_own_stream():
    import torch

    from latent_gym.training.loop import seed_rank

    def first_draws(rank: int, step: int) -> torch.Tensor:
        seed_rank(7, rank, step)
        return torch.rand(4)

    assert torch.equal(first_draws(0, 0), first_draws(0, 0))  # reproducible
    assert not torch.equal(first_draws(0, 0), first_draws(1, 0))  # ranks differ
    assert not torch.equal(first_draws(0, 0), first_draws(0, 12))  # a resume does not replay step 0's order


# Recorded from the pre-refactor trainer (commit 47b3109, its own loop) on this machine: the loss of
# every optimizer step, the logged train windows (means of 2 steps) and the validation losses.
LAM_REFERENCE = {
    "steps": [
        0.06031796336174011,
        0.05049595609307289,
        0.03487395495176315,
        0.04637850448489189,
        0.052382692694664,
        0.04904633015394211,
    ],
    "train": [0.05540695786476135, 0.04062622785568237, 0.050714511424303055],
    "val": [0.02715173289179802, 0.02610616534948349],
}


def test_the_shared_loop_leaves_a_fixed_seed_lam_run_unchanged(square_data, tmp_path, monkeypatch):
    """A VAE LAM (noise from the global RNG) trains to the very losses the pre-refactor trainer gave
    (reference recorded from commit 47b3109 on this machine)."""
    from fakes.losses import record_losses

    losses = record_losses(monkeypatch)
    result = train(config(square_data, tmp_path, steps=6, val_every=3, save_every=0, log_every=2), TINY_LAM)
    observed = {
        "steps": losses,
        "train": [r["loss"] for r in result.history if r["split"] == "train"],
        "val": [r["loss"] for r in result.history if r["split"] == "val"],
    }
    assert observed["steps"] == LAM_REFERENCE["steps"]
    assert observed["val"] == LAM_REFERENCE["val"]
    np.testing.assert_allclose(observed["train"], LAM_REFERENCE["train"], rtol=0, atol=1e-7)
