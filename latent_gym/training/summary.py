"""What a finished LAM training run reports: the lines ``latent-gym train-lam`` and the demo print."""

from __future__ import annotations

from latent_gym.training.trainer import TrainResult


def format_training(result: TrainResult) -> str:
    """The final step, why the run stopped, where the checkpoint is, then one line per validation metric."""
    lines = [f"trained to step {result.step} ({result.stop_reason}); checkpoint in {result.out}"]
    for name, value in result.final_validation.items():
        lines.append(f"  val {name}: {value:.4g}" if isinstance(value, float) else f"  val {name}: {value}")
    return "\n".join(lines)
