"""DDP through torchrun: two CPU processes (gloo) running the unchanged train-lam command."""

import json
import os
import subprocess
import sys

import pytest
import torch

import latent_gym.lam as lam
from latent_gym.data import FramePairDataset
from latent_gym.training import TrainConfig, train

# AE is deterministic, so a 2-process run with global batch 8 must follow the 1-process run
# with batch 8: same samples per step (the ranks split each batch), averaged gradients.
TINY_AE = ["--paradigm", "lapo", "--regularizer", "ae", "--latent-dim", "4", "--lam.width", "8", "--lam.depth", "2"]
COMMON = [
    "--steps",
    "12",
    "--batch-size",
    "8",
    "--lr",
    "2e-3",
    "--val-every",
    "6",
    "--save-every",
    "6",
    "--log-every",
    "3",
    "--val-fraction",
    "0.2",
    "--val-samples",
    "10",
    "--no-progress",
]


@pytest.mark.slow
def test_torchrun_two_processes_matches_one_process(square_data, tmp_path):
    out = tmp_path / "ddp"
    command = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node=2",
        "--standalone",
        "-m",
        "latent_gym.cli",
        "train-lam",
        "--data",
        square_data,
        "--out",
        str(out),
        "--device",
        "cpu",
        *TINY_AE,
        *COMMON,
    ]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    finished = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env)
    assert finished.returncode == 0, finished.stderr[-3000:]
    assert finished.stdout.count("trained to step 12") == 1  # only rank 0 reports

    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in records if r["split"] == "val"] == [6, 12]  # one writer, no duplicates
    state = json.loads((out / "trainer_state.json").read_text())
    assert state["world_size"] == 2 and state["step"] == 12
    assert len(state["rng"]) == 2  # both ranks' RNG streams are kept for resumption

    single = train(
        TrainConfig(
            data=square_data,
            out=str(tmp_path / "single"),
            steps=12,
            batch_size=8,
            lr=2e-3,
            val_every=0,
            save_every=0,
            log_every=3,
            val_fraction=0.2,
            val_samples=10,
            progress=False,
        ),
        {"paradigm": "lapo", "regularizer": "ae", "latent_dim": 4, "width": 8, "depth": 2},
    )
    ddp_losses = [r["loss"] for r in records if r["split"] == "train"]
    single_losses = [r["loss"] for r in single.history if r["split"] == "train"]
    assert len(ddp_losses) == len(single_losses) == 4
    torch.testing.assert_close(ddp_losses, single_losses, rtol=1e-4, atol=0)
    assert records[-1]["loss"] == pytest.approx(single.final_validation["loss"], rel=1e-4)

    # Compare what the models compute, not raw weights: Adam turns float noise in the ~zero
    # gradients of conv biases that GroupNorm cancels into visible, harmless weight changes.
    frames = FramePairDataset(square_data, offsets=(1,), split="all")
    obs = torch.stack([frames[i]["obs"] for i in range(0, len(frames), 7)])
    next_obs = torch.stack([frames[i]["next_obs"] for i in range(0, len(frames), 7)])
    ddp_model, single_model = lam.load(out), lam.load(single.out)
    ddp_z, single_z = ddp_model.encode(obs, next_obs), single_model.encode(obs, next_obs)
    torch.testing.assert_close(ddp_z, single_z, rtol=1e-3, atol=1e-4)
    torch.testing.assert_close(ddp_model.predict(obs, ddp_z), single_model.predict(obs, single_z), rtol=1e-3, atol=1e-4)
