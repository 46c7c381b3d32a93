"""A policy: the backbone h_t = Backbone(o_t, l) and the heads of its layout, acting as a standard
agent (stable-baselines3's ``predict``), saved as a checkpoint directory.

Heads (``PolicyConfig.head``), each an MLP of ``head_hidden``:

- ``latent``: ẑ_t = Head_z(h_t) (the Stage II model).
- ``action``: a chunk â_t:t+k = Head_a(h_t) (scratch, DAP, JAP-DAP).
- ``latent-action``: ẑ_t = Head_z(h_t), â = Head_a(ẑ_t) (LAP, JAP-LAP); when acting, ẑ_t is clamped
  to the latent range seen in annotation (in training too with ``clamp_in_training``; the paper
  does not clamp, and a clamped dimension passes no gradient), so the latent head is an agent in the unit box of
  :class:`~latent_gym.wrappers.LatentActionSpace` and Head_a its decoder (:meth:`Policy.latent_agent`,
  :meth:`Policy.action_decoder`).
- ``joint``: [ẑ_t, â] = Head_z,a(h_t) (JAP).
- ``frame``: ô_t+1 = Head_f(h_t), the next frame at ``frame_size`` (the video-pretraining control:
  pretraining on the same videos with an objective that uses no latent actions).

Latents are predicted in "target space": the LAM's units, or standardized with the annotated
latents' mean/std when ``normalize_latents``. Actions are predicted standardized with the labelled
demos' mean/std and returned in physical units.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from latent_gym.checkpoints import CheckpointMixin
from latent_gym.decoders.heads import mlp
from latent_gym.frames import frames_to_tensor, resize_frames
from latent_gym.observations import observed_state
from latent_gym.policies.acting import ChunkExecutor
from latent_gym.policies.backbone import Backbone
from latent_gym.policies.config import PolicyConfig

RANGE_MARGIN = 0.1
"""Fraction of the annotated latent range added on each side of the LAP clamp range."""


class Policy(CheckpointMixin, nn.Module):
    """Backbone + heads; ``predict(obs, state, episode_start, deterministic)`` acts in envs."""

    checkpoint_format = "latent_gym.policy"
    checkpoint_version = 1
    config_class = PolicyConfig

    def __init__(self, config: PolicyConfig):
        super().__init__()
        config.check_sizes()
        self.config = config
        self.checkpoint_extra: dict[str, Any] = {}
        d_z, d_a, codes, hidden = config.latent_dim, config.action_dim, config.codebook_size, config.head_hidden
        chunk_out = config.chunk_size * d_a
        self.backbone = Backbone(config)
        if config.head in ("latent", "latent-action"):
            self.latent_head = mlp(config.feature_dim, hidden, d_z + codes)
        if config.head in ("action", "latent-action"):
            self.action_head = mlp(d_z if config.head == "latent-action" else config.feature_dim, hidden, chunk_out)
        if config.head == "joint":
            self.joint_head = mlp(config.feature_dim, hidden, d_z + codes + chunk_out)
        if config.head == "frame":
            self.frame_head = mlp(config.feature_dim, hidden, 3 * config.frame_size**2)
        for name, size in (("latent", d_z), ("action", d_a), ("state", config.proprio_dim)):
            self.register_buffer(f"{name}_mean", torch.zeros(size))
            self.register_buffer(f"{name}_std", torch.ones(size))
        self.register_buffer("latent_low", -torch.ones(d_z))
        self.register_buffer("latent_high", torch.ones(d_z))
        self._executor = ChunkExecutor(config.execution, config.executed_steps, config.ensemble_decay)
        self._instructions: list[str] | None = None

    @property
    def action_dim(self) -> int:
        """d_a of the actions ``predict`` returns (evaluators check it against the env)."""
        return self.config.action_dim

    # ------------------------------------------------------------------ statistics
    @torch.no_grad()
    def set_latent_statistics(self, latents: np.ndarray) -> None:
        """Normalization (when ``normalize_latents``) and the LAP clamp range from annotated latents (N, d_z)."""
        z = torch.as_tensor(np.asarray(latents, dtype=np.float32))
        if self.config.normalize_latents:
            self.latent_mean.copy_(z.mean(0))
            self.latent_std.copy_(z.std(0, unbiased=False).clamp_min(1e-6))
        low, high = z.min(0).values, z.max(0).values
        margin = RANGE_MARGIN * (high - low).clamp_min(1e-3)
        self.latent_low.copy_(low - margin)
        self.latent_high.copy_(high + margin)

    @torch.no_grad()
    def set_action_statistics(self, actions: np.ndarray) -> None:
        a = torch.as_tensor(np.asarray(actions, dtype=np.float32))
        self.action_mean.copy_(a.mean(0))
        self.action_std.copy_(a.std(0, unbiased=False).clamp_min(1e-6))

    @torch.no_grad()
    def set_state_statistics(self, states: np.ndarray) -> None:
        s = torch.as_tensor(np.asarray(states, dtype=np.float32))
        self.state_mean.copy_(s.mean(0))
        self.state_std.copy_(s.std(0, unbiased=False).clamp_min(1e-6))

    def to_target_latents(self, latents: torch.Tensor) -> torch.Tensor:
        """LAM-unit latents -> the space the latent head predicts in."""
        return (latents - self.latent_mean) / self.latent_std

    def target_range(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.to_target_latents(self.latent_low), self.to_target_latents(self.latent_high)

    # ---------------------------------------------------------------------- model
    def tokenize(self, instructions: list[str]) -> torch.Tensor:
        return self.backbone.text.tokenize(instructions).to(self.latent_mean.device)

    def forward(self, images: torch.Tensor, tokens: torch.Tensor, state: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Images (B, 3, S, S) in [0, 1], tokens (B, L), optional raw state -> a dict of
        ``latents`` (B, d_z, target space), ``code_logits`` (B, K) for a VQ LAM, ``actions``
        (B, chunk, d_a, standardized) and ``next_frames`` (B, 3, F, F), as the head layout predicts them."""
        config = self.config
        d_z, codes = config.latent_dim, config.codebook_size
        if state is not None and config.proprio_dim:
            state = (state - self.state_mean) / self.state_std
        h = self.backbone(images, tokens, state)
        out: dict[str, torch.Tensor] = {}
        if config.head == "frame":
            return {"next_frames": self.frame_head(h).view(-1, 3, config.frame_size, config.frame_size)}
        if config.head == "joint":
            joint = self.joint_head(h)
            out["latents"], logits, actions = joint[:, :d_z], joint[:, d_z : d_z + codes], joint[:, d_z + codes :]
        else:
            actions = logits = None
            if config.head in ("latent", "latent-action"):
                latent = self.latent_head(h)
                out["latents"], logits = latent[:, :d_z], latent[:, d_z:]
            if config.head == "action":
                actions = self.action_head(h)
            elif config.head == "latent-action":
                latents = out["latents"]
                if not self.training or config.clamp_in_training:
                    low, high = self.target_range()
                    latents = torch.maximum(torch.minimum(latents, high), low)
                actions = self.action_head(latents)
        if codes and logits is not None:
            out["code_logits"] = logits
        if actions is not None:
            out["actions"] = actions.view(-1, config.chunk_size, config.action_dim)
        return out

    def latent_loss(
        self, out: dict[str, torch.Tensor], targets: torch.Tensor, codes: torch.Tensor | None = None, per_dimension: bool = False
    ):
        """L_latent = ||z_t - ẑ_t||² (summed over d_z, mean over the batch; ``per_dimension``: mean
        over d_z, so its scale does not grow with d_z) on target-space latents; plus the
        cross-entropy over code indices for a VQ LAM."""
        squared = (out["latents"] - targets).square()
        loss = (squared.mean(-1) if per_dimension else squared.sum(-1)).mean()
        stats = {"latent_mse": loss.detach()}
        if "code_logits" in out and codes is not None:
            ce = F.cross_entropy(out["code_logits"], codes)
            stats["code_ce"] = ce.detach()
            loss = loss + ce
        return loss, stats

    def frame_loss(self, out: dict[str, torch.Tensor], next_frames: torch.Tensor):
        """L_frame = mean squared error of the predicted next frame (B, 3, F, F) in [0, 1]."""
        loss = (out["next_frames"] - next_frames).square().mean()
        return loss, {"frame_mse": loss.detach()}

    def action_loss(self, out: dict[str, torch.Tensor], actions: torch.Tensor, mask: torch.Tensor):
        """L_act = ||a - â||² over the chunk's standardized actions (summed over d_a, mean over
        the chunk steps that exist in the demo, and over the batch)."""
        targets = (actions - self.action_mean) / self.action_std
        per_step = (out["actions"] - targets).square().sum(-1)
        loss = (per_step * mask).sum() / mask.sum().clamp_min(1.0)
        return loss, {"act_mse": loss.detach()}

    # --------------------------------------------------------------------- acting
    def set_instructions(self, instructions: list[str] | str | None) -> None:
        """The instruction of each env (one string: every env); None: the training instruction."""
        self._instructions = (
            [instructions] if isinstance(instructions, str) else (None if instructions is None else list(instructions))
        )

    def reset(self) -> None:
        """Forget queued actions (call between episodes when not passing ``episode_start``)."""
        self._executor.clear()

    def set_execution(
        self, execution: str | None = None, action_steps: int | None = None, ensemble_decay: float | None = None
    ) -> None:
        """Change how chunks run when acting (``PolicyConfig.execution``, ``action_steps``,
        ``ensemble_decay``; None keeps a setting). Training does not depend on them."""
        changes = {
            name: value
            for name, value in (("execution", execution), ("action_steps", action_steps), ("ensemble_decay", ensemble_decay))
            if value is not None
        }
        self.config = dataclasses.replace(self.config, **changes)
        config = self.config
        self._executor = ChunkExecutor(config.execution, config.executed_steps, config.ensemble_decay)

    def env_kwargs(self) -> dict[str, Any]:
        """``gym.make`` keyword arguments that give this policy the observations it was trained on."""
        kwargs: dict[str, Any] = {"obs_type": "pixels_state" if self.config.proprio_dim else "pixels"}
        if "data_image_size" in self.checkpoint_extra:
            kwargs["image_size"] = int(self.checkpoint_extra["data_image_size"])
        return kwargs

    def _inputs(self, obs) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """(frames (B, H, W, 3), state (B, d_s) or None, whether obs was batched)."""
        pixels, state = (obs.get("pixels"), observed_state(obs)) if isinstance(obs, dict) else (obs, None)
        if isinstance(pixels, dict):
            pixels = next(iter(pixels.values()))
        if pixels is None:
            raise ValueError("the policy reads front-view frames: pass obs['pixels'] (make the env with obs_type='pixels')")
        array = np.asarray(pixels)
        batched = array.ndim == 4
        if self.config.proprio_dim and state is None:
            raise ValueError(
                "this policy reads proprioception: make the env with obs_type='pixels_state' (or 'pixels_agent_pos')"
            )
        if state is not None and self.config.proprio_dim:
            state = np.asarray(state, dtype=np.float32).reshape(len(array) if batched else 1, -1)
        return resize_frames(array, self.config.image_size, "obs['pixels']"), state if self.config.proprio_dim else None, batched

    def _instructions_for(self, count: int) -> list[str]:
        instructions = self._instructions
        if instructions is None:
            if len(self.config.instructions) != 1:
                raise ValueError(
                    f"this policy was trained on {len(self.config.instructions)} instructions: call "
                    "set_instructions(...) with each env's info['instruction']"
                )
            return list(self.config.instructions) * count
        if len(instructions) == 1:
            return instructions * count
        if len(instructions) != count:
            raise ValueError(f"set_instructions gave {len(instructions)} instructions for {count} envs")
        return instructions

    @torch.no_grad()
    def predict_outputs(
        self, frames: np.ndarray, instructions: list[str], state: np.ndarray | None = None
    ) -> dict[str, torch.Tensor]:
        """The heads' outputs for uint8 frames (B, S, S, 3) at ``image_size``."""
        device = self.latent_mean.device
        images = frames_to_tensor(frames, device)
        state_tensor = None if state is None else torch.as_tensor(state, device=device)
        return self(images, self.tokenize(instructions), state_tensor)

    def predict_chunks(self, frames: np.ndarray, instructions: list[str], state: np.ndarray | None = None) -> np.ndarray:
        """Action chunks (B, chunk, d_a) in physical units."""
        if not self.config.predicts_actions:
            what = {"latent": "latent actions", "frame": "the next frame"}[self.config.head]
            raise ValueError(
                f"this is a pretraining model (a Stage II model, head {self.config.head!r}): it predicts {what}, not actions"
            )
        actions = self.predict_outputs(frames, instructions, state)["actions"]
        return (actions * self.action_std + self.action_mean).cpu().numpy()

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """stable-baselines3's signature: the action for one observation or a batch (one per
        sub-env), and ``None`` for the recurrent state. ``episode_start`` (bool per env) clears
        the envs whose episodes begin; the policy is deterministic either way."""
        frames, proprio, batched = self._inputs(obs)
        count = len(frames)
        self._executor.resize(count)
        if episode_start is not None:
            self._executor.clear(np.flatnonzero(np.asarray(episode_start, dtype=bool).reshape(-1)))
        instructions = self._instructions_for(count)
        envs = self._executor.needs()
        if envs:
            chunks = self.predict_chunks(
                frames[envs], [instructions[i] for i in envs], None if proprio is None else proprio[envs]
            )
            self._executor.push(envs, chunks)
        actions = self._executor.pop()
        return (actions if batched else actions[0]), None

    # --------------------------------------------------------------------- export
    def _check_lap(self, what: str) -> None:
        if self.config.head != "latent-action":
            raise ValueError(
                f"{what} needs a LAP policy (head 'latent-action': strategies lap, jap-lap), not head {self.config.head!r}"
            )

    def latent_agent(self) -> LatentAgent:
        """The latent head as an agent in the unit box of ``Latent-<Task>`` (see :class:`LatentAgent`)."""
        self._check_lap("latent_agent()")
        return LatentAgent(self)

    def action_decoder(self):
        """The action head as a :class:`~latent_gym.decoders.LatentActionDecoder` that decodes
        unit-box latents into the first action of the chunk (``save(dir)`` it for ``gym.make``)."""
        from latent_gym.decoders.config import DecoderConfig
        from latent_gym.decoders.modeling import LatentActionDecoder

        self._check_lap("action_decoder()")
        config = self.config
        decoder = LatentActionDecoder(
            DecoderConfig(latent_dim=config.latent_dim, action_dim=config.action_dim, kind="mlp", hidden_sizes=config.head_hidden)
        )
        state = {key: value.clone() for key, value in self.action_head.state_dict().items()}
        last = str(len(self.action_head) - 1)
        state[f"{last}.weight"] = state[f"{last}.weight"][: config.action_dim]
        state[f"{last}.bias"] = state[f"{last}.bias"][: config.action_dim]
        decoder.head.load_state_dict(state)
        with torch.no_grad():
            for name in ("latent_mean", "latent_std", "latent_low", "latent_high", "action_mean", "action_std"):
                getattr(decoder, name).copy_(getattr(self, name))
        decoder.checkpoint_extra = {"exported_from": "latent_gym.policy", "policy": dict(self.checkpoint_extra)}
        return decoder.eval()


class LatentAgent:
    """A LAP policy's latent head acting in ``Box(-1, 1, (d_z,))``: it predicts ẑ_t every step and
    returns it in the unit box that :class:`~latent_gym.wrappers.LatentActionSpace` maps onto the
    annotated latent range. With :meth:`Policy.action_decoder` as the env's decoder it sends the
    same physical actions as the fused policy run with ``action_steps=1`` (a new chunk every step)."""

    def __init__(self, policy: Policy):
        self.policy = policy
        self.action_dim = policy.config.latent_dim
        """Its actions are latent actions: the size of ``Latent-<Task>``'s action space."""

    def set_instructions(self, instructions) -> None:
        self.policy.set_instructions(instructions)

    def reset(self) -> None:
        self.policy.reset()

    def env_kwargs(self) -> dict[str, Any]:
        return self.policy.env_kwargs()

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        policy = self.policy
        frames, proprio, batched = policy._inputs(obs)
        latents = policy.predict_outputs(frames, policy._instructions_for(len(frames)), proprio)["latents"]
        low, high = policy.latent_low, policy.latent_high
        z = torch.maximum(torch.minimum(latents * policy.latent_std + policy.latent_mean, high), low)
        unit = (2.0 * (z - low) / (high - low) - 1.0).cpu().numpy().astype(np.float32)
        return (unit if batched else unit[0]), None


def load_policy(directory, device: str | torch.device = "cpu") -> Policy:
    """A saved policy in eval mode (``Policy.load``)."""
    return Policy.load(directory, device)
