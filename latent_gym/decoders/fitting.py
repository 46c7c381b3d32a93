"""Fitting decoders on (IDM latent, physical action) pairs and reporting their held-out error."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from latent_gym.decoders.config import DecoderConfig, FitConfig
from latent_gym.decoders.modeling import LatentActionDecoder
from latent_gym.frames import resize_frames
from latent_gym.scoring import score_transitions


@dataclass
class LatentActionPairs:
    """Aligned (z_t, a_t) pairs, with o_t when a decoder is conditioned on it."""

    latents: np.ndarray
    """(N, d_z) float32: IDM(o_t, o_t+1) in the LAM's units."""
    actions: np.ndarray
    """(N, d_a) float32: the physical action a_t taken between o_t and o_t+1."""
    episode: np.ndarray
    """(N,) int64: index of the episode each pair comes from (splits are by episode)."""
    frames: np.ndarray | None = None
    """(N, S, S, 3) uint8 o_t resized for the decoder's conv encoder, or None."""

    def __post_init__(self) -> None:
        n = len(self.latents)
        if self.latents.ndim != 2 or self.actions.ndim != 2:
            raise ValueError(f"latents and actions must be 2-D, got shapes {self.latents.shape} and {self.actions.shape}")
        lengths = {"actions": len(self.actions), "episode": len(self.episode)}
        if self.frames is not None:
            lengths["frames"] = len(self.frames)
        wrong = {name: length for name, length in lengths.items() if length != n}
        if wrong:
            raise ValueError(f"pairs are misaligned: {n} latents but {wrong}")
        for name in ("latents", "actions"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name} contain NaN or inf values")

    def __len__(self) -> int:
        return len(self.latents)

    def subset(self, mask: np.ndarray) -> LatentActionPairs:
        return LatentActionPairs(
            self.latents[mask], self.actions[mask], self.episode[mask], None if self.frames is None else self.frames[mask]
        )


def encode_episode_pairs(
    lam,
    episodes: Sequence[dict[str, Any]],
    batch_size: int = 256,
    frame_size: int | None = None,
    progress: bool = True,
) -> LatentActionPairs:
    """Encode every (o_t, o_t+1) of ``episodes`` with ``lam.encode`` in batches.

    ``episodes`` are dicts with "pixels" (T+1, H, W, 3) uint8 and "actions" (T, d_a), as
    :func:`latent_gym.data.load_episodes` returns. Frames are resized to the LAM's image size
    when they differ. ``frame_size`` also keeps o_t resized to that side (for o_t-conditioned
    decoders).
    """
    from tqdm.auto import tqdm

    if not episodes:
        raise ValueError("no episodes to encode: the dataset is empty")
    latents, actions, episode_ids, frames = [], [], [], []
    for index, episode in enumerate(episodes):
        if "actions" not in episode:
            raise ValueError(
                f"episode {index} has no actions (an action-free recording, collected with --strip-actions): "
                "a decoder learns the recorded actions from the latents"
            )
    total = sum(len(episode["actions"]) for episode in episodes)
    with tqdm(total=total, desc="encoding pairs", unit="pair", disable=not progress) as bar:
        for index, episode in enumerate(episodes):
            pixels, episode_actions = np.asarray(episode["pixels"]), np.asarray(episode["actions"], dtype=np.float32)
            if pixels.ndim != 4 or pixels.shape[-1] != 3:
                raise ValueError(f"episode {index}: pixels must have shape (T+1, H, W, 3), got {pixels.shape}")
            if len(pixels) != len(episode_actions) + 1:
                raise ValueError(
                    f"episode {index}: {len(pixels)} frames for {len(episode_actions)} actions (expected T+1 frames)"
                )
            pixels = resize_frames(pixels, int(lam.image_size))
            latents.append(
                score_transitions(lam, pixels[:-1], pixels[1:], predict=False, batch_size=batch_size, progress=bar.update).latents
            )
            actions.append(episode_actions)
            episode_ids.append(np.full(len(episode_actions), index, dtype=np.int64))
            if frame_size is not None:
                frames.append(resize_frames(pixels[:-1], frame_size))
    return LatentActionPairs(
        latents=np.concatenate(latents),
        actions=np.concatenate(actions),
        episode=np.concatenate(episode_ids),
        frames=np.concatenate(frames) if frame_size is not None else None,
    )


def split_by_episode(pairs: LatentActionPairs, val_fraction: float, seed: int) -> tuple[LatentActionPairs, LatentActionPairs]:
    """Hold out whole episodes (at least one when there are two or more and val_fraction > 0)."""
    episodes = np.unique(pairs.episode)
    n_val = int(round(val_fraction * len(episodes)))
    if val_fraction > 0 and len(episodes) >= 2:
        n_val = min(max(n_val, 1), len(episodes) - 1)
    else:
        n_val = 0
    val_episodes = np.random.default_rng(seed).permutation(episodes)[:n_val]
    is_val = np.isin(pairs.episode, val_episodes)
    return pairs.subset(~is_val), pairs.subset(is_val)


def action_errors(decoder: LatentActionDecoder, pairs: LatentActionPairs, batch_size: int = 1024) -> dict[str, Any]:
    """Physical-action MSE of the decoder on ``pairs``: overall and per action dim."""
    if len(pairs) == 0:
        return {"mse": float("nan"), "mse_per_dim": [float("nan")] * decoder.action_dim, "pairs": 0}
    squared = []
    for start in range(0, len(pairs), batch_size):
        stop = start + batch_size
        frames = None if pairs.frames is None else pairs.frames[start:stop]
        predicted = decoder.decode_latent(pairs.latents[start:stop], frames)
        squared.append((predicted - pairs.actions[start:stop]) ** 2)
    per_dim = np.concatenate(squared).mean(0)
    return {"mse": float(per_dim.mean()), "mse_per_dim": [float(v) for v in per_dim], "pairs": len(pairs)}


def fit_decoder(
    config: DecoderConfig,
    train: LatentActionPairs,
    val: LatentActionPairs | None = None,
    fit: FitConfig = FitConfig(),
    progress: bool = True,
) -> tuple[LatentActionDecoder, dict[str, Any]]:
    """Fit a decoder with MSE on standardized actions; returns it with its fit report.

    With ``fit.early_stopping_fraction``, some training episodes are set aside and the weights
    of the step with their lowest error are kept (small datasets overfit quickly); ``val`` is
    never used for that. The report holds the physical-action MSE (overall and per dim) on
    ``val`` (held-out episodes) and on ``train``, plus the error of always predicting the mean
    training action as a reference point.
    """
    from latent_gym.training.loop import Schedule, TrainingLoop

    if len(train) == 0:
        raise ValueError("no training pairs to fit the decoder on")
    if train.latents.shape[1] != config.latent_dim:
        raise ValueError(f"decoder latent_dim is {config.latent_dim} but the pairs' latents have {train.latents.shape[1]} dims")
    if train.actions.shape[1] != config.action_dim:
        raise ValueError(f"decoder action_dim is {config.action_dim} but the pairs' actions have {train.actions.shape[1]} dims")
    if config.condition_on_obs and train.frames is None:
        raise ValueError("an o_t-conditioned decoder needs pairs with frames (encode_episode_pairs(..., frame_size=...))")

    torch.manual_seed(fit.seed)
    rng = np.random.default_rng(fit.seed)
    fit_pairs, stop_pairs = train, None
    if fit.early_stopping_fraction > 0 and np.unique(train.episode).size >= 3:
        fit_pairs, stop_pairs = split_by_episode(train, fit.early_stopping_fraction, fit.seed + 1)
    decoder = LatentActionDecoder(config)
    decoder.set_statistics(train.latents, train.actions, fit.range_quantile)
    optimizer = torch.optim.AdamW(decoder.parameters(), lr=fit.lr, weight_decay=fit.weight_decay)
    latents = torch.from_numpy(fit_pairs.latents)
    targets = (torch.from_numpy(fit_pairs.actions) - decoder.action_mean) / decoder.action_std

    def batches():
        while True:
            index = rng.integers(0, len(fit_pairs), size=fit.batch_size)
            batch = {"latents": latents[index], "targets": targets[index]}
            if config.condition_on_obs:
                batch["frames"] = torch.from_numpy(fit_pairs.frames[index]).permute(0, 3, 1, 2).float().div_(255.0)
            yield batch

    def loss(batch):
        decoder.train()  # early stopping evaluates in eval mode
        predicted = (decoder(batch["latents"], batch.get("frames")) - decoder.action_mean) / decoder.action_std
        return torch.mean((predicted - batch["targets"]) ** 2), {}

    best = (float("inf"), 0, None)  # (early-stopping MSE, step, weights)

    def early_stopping(step: int) -> None:
        nonlocal best
        if stop_pairs is None or not (step % fit.eval_every == 0 or step == fit.steps):
            return
        decoder.eval()
        error = action_errors(decoder, stop_pairs)["mse"]
        loop.metrics.log({"split": "val", "step": step, "mse": error})
        if error < best[0]:
            best = (error, step, {k: v.detach().clone() for k, v in decoder.state_dict().items()})
        loop.note(stop_mse=f"{error:.4f}")

    loop = TrainingLoop(loss, optimizer, Schedule.constant(fit.lr), steps=fit.steps, log_every=50,
                        samples_per_step=fit.batch_size, progress=f"fitting {config.kind} decoder" if progress else None)  # fmt: skip
    loop.run(batches(), after_step=early_stopping)
    if best[2] is not None:
        decoder.load_state_dict(best[2])
    decoder.eval()
    mean_action = train.actions.mean(0)
    report = {
        "val": action_errors(decoder, val) if val is not None else None,
        "train": action_errors(decoder, train),
        "val_mean_action_mse": float(((val.actions - mean_action) ** 2).mean()) if val is not None and len(val) else None,
        "fit": {key: value for key, value in vars(fit).items()},
        "early_stopping": None if stop_pairs is None else {"best_step": best[1], "mse": best[0], "pairs": len(stop_pairs)},
    }
    return decoder, report


def fit_decoder_on_dataset(
    lam,
    data,
    kind: str = "mlp",
    hidden_sizes: Sequence[int] = (256, 256),
    condition_on_obs: bool = False,
    obs_image_size: int = 64,
    fit: FitConfig = FitConfig(),
    encode_batch_size: int = 256,
    progress: bool = True,
    env_action_shape: tuple[int, ...] | None = None,
) -> tuple[LatentActionDecoder, dict[str, Any]]:
    """What ``latent-gym fit-decoder`` does, minus saving: encode the recording at ``data``
    with ``lam`` (a checkpoint directory or a loaded model), hold out episodes, fit, report.

    ``env_action_shape``: the action shape of the env the decoder is meant for; a dataset whose
    actions differ is rejected before fitting.
    """
    from pathlib import Path

    from latent_gym.data import load_episodes
    from latent_gym.data.action_labels import require_labelled

    require_labelled(data, "--data", reason="a decoder learns the recorded actions from the latents")
    if isinstance(lam, (str, Path)):
        from latent_gym.lam import load

        lam_path, lam = str(Path(lam).resolve()), load(lam)
    else:
        lam_path = None
    episodes = load_episodes(data)
    pairs = encode_episode_pairs(lam, episodes, encode_batch_size, obs_image_size if condition_on_obs else None, progress)
    if env_action_shape is not None and tuple(env_action_shape) != pairs.actions.shape[1:]:
        raise ValueError(
            f"the dataset's actions have {pairs.actions.shape[1]} dims but the env takes actions of shape {tuple(env_action_shape)}"
        )
    config = DecoderConfig(
        latent_dim=int(lam.latent_dim), action_dim=int(pairs.actions.shape[1]), kind=kind,
        hidden_sizes=tuple(hidden_sizes), condition_on_obs=condition_on_obs, obs_image_size=obs_image_size,
    )  # fmt: skip
    train, val = split_by_episode(pairs, fit.val_fraction, fit.seed)
    decoder, report = fit_decoder(config, train, val if len(val) else None, fit, progress)
    report.update(
        lam=lam_path,
        data=str(Path(data).resolve()),
        episodes={"train": int(np.unique(train.episode).size), "val": int(np.unique(val.episode).size)},
    )
    return decoder, report
