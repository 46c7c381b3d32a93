"""train-policy under torchrun: two CPU processes (gloo) train one policy; rank 0 writes it."""

import json
import os
import subprocess
import sys

import pytest

from latent_gym.policies import load_policy

TINY = [
    "--policy.image-size", "16", "--policy.width", "4", "--policy.feature-dim", "16", "--policy.head-hidden", "16",
    "--policy.chunk-size", "2", "--stage.steps", "4", "--stage.batch-size", "4", "--stage.log-every", "2",
    "--stage.no-show-progress",
]  # fmt: skip


@pytest.mark.slow
def test_torchrun_two_processes_train_one_policy(demos, tmp_path):
    out = tmp_path / "ddp"
    command = [
        sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--standalone",
        "-m", "latent_gym.cli", "train-policy", "--strategy", "scratch", "--demos", str(demos), "--out", str(out), *TINY,
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=240, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert result.returncode == 0, result.stderr[-3000:]
    state = json.loads((out / "trainer_state.json").read_text())
    assert state["step"] == 4 and len(state["history"]) == 2
    assert load_policy(out).checkpoint_extra["training"]["steps"] == 4
