"""Latent action models: the IDM-FDM family (LAPO, LAOF, CoMo) and CFD-AE.

Every model is an ``nn.Module`` implementing ``latent_gym.lam.protocol.LatentActionModel``:
``compute_loss`` for training on float (B, 3, H, W) batches in [0, 1], and batched ``encode``
/ ``predict`` for env loops that also accept numpy uint8 (B, H, W, 3).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from latent_gym.checkpoints import CheckpointMixin
from latent_gym.lam import regularizers
from latent_gym.lam.backbones import LatentToMapDecoder
from latent_gym.lam.config import LAMConfig
from latent_gym.lam.deltas import FlowEstimator, build_delta
from latent_gym.lam.deltas import flow_target as _flow_target
from latent_gym.lam.inputs import check_pair, to_model_images, to_model_latents
from latent_gym.lam.registries import BACKBONES, FEATURE_ENCODERS, PARADIGMS
from latent_gym.lam.regularizers.base import evaluating


class LatentActionModelModule(CheckpointMixin, nn.Module):
    """Base: input checking/conversion, regularizer, the L = L_method + lambda_reg L_reg sum,
    and ``save(dir)`` / ``load(dir)`` (:class:`~latent_gym.checkpoints.CheckpointMixin`)."""

    can_predict = False
    checkpoint_format = "latent_gym.lam"
    checkpoint_version = 2
    config_class = LAMConfig

    def __init__(self, config: LAMConfig) -> None:
        super().__init__()
        self.config = config
        self.latent_dim, self.image_size = config.latent_dim, config.image_size
        self.reg_weight = config.effective_reg_weight
        self.regularizer = regularizers.build(config.regularizer, config.latent_dim, config.seed, **config.regularizer_options)

    def squared_error(self, prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """||target - prediction||^2 per sample, reduced as ``config.recon_reduction`` says ("mean"
        or "sum" over the sample's elements), averaged over the batch."""
        if self.config.recon_reduction == "mean":
            return F.mse_loss(prediction, target)
        return (prediction - target).square().flatten(1).sum(dim=1).mean()

    @property
    def reconstruction_elements(self) -> int:
        """Elements per sample of the main reconstruction target (3 H W for a frame, channels x
        side^2 for a Delta_t)."""
        raise NotImplementedError

    @property
    def effective_reg_strength(self) -> float:
        """lambda_reg as it weighs against a per-sample summed reconstruction error (the paper's
        ||.||_2^2): ``reg_weight`` under ``recon_reduction="sum"``, ``reg_weight`` times
        :attr:`reconstruction_elements` under "mean" (dividing L by the element count leaves the
        optimum unchanged)."""
        if self.config.recon_reduction == "sum":
            return float(self.reg_weight)
        return float(self.reg_weight) * self.reconstruction_elements

    # -- subclass hooks -----------------------------------------------------------------------
    def encoder_input(self, obs, next_obs, flow=None) -> torch.Tensor:
        """What the IDM / encoder reads, channel-stacked at image resolution."""
        raise NotImplementedError

    def loss_terms(self, obs, next_obs, flow=None):
        """(L_method, its named terms, regularizer info) for one batch."""
        raise NotImplementedError

    # -- training -----------------------------------------------------------------------------
    def infer_latent(self, obs: torch.Tensor, next_obs: torch.Tensor, flow: torch.Tensor | None = None):
        """IDM on float tensors: (z, regularizer info). Training mode samples (VAE) and updates
        the codebook (VQ); eval mode is deterministic."""
        return self.regularizer(self.encoder(self.encoder_input(obs, next_obs, flow)))

    def compute_loss(self, obs, next_obs, flow: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """L = L_method + lambda_reg * L_reg for a batch of pairs (float (B, 3, H, W) in [0, 1]).

        ``flow`` optionally passes precomputed optical flow (B, 2, H, W) in pixels for LAOF /
        flow-delta models (otherwise it is estimated from the frames here). Returns the loss
        tensor and detached scalar-tensor statistics (reduced by the trainer once per log
        interval, never synchronized here): ``loss``, ``method_loss``, the paradigm's terms
        (``recon_loss``, ``flow_loss``, ``delta_loss``), ``reg_loss``, ``reg_weight`` and the
        regularizer's statistics prefixed with its name (e.g. ``vq/perplexity``)."""
        device = self.device
        obs, _ = to_model_images(obs, self.image_size, "obs", device)
        next_obs, _ = to_model_images(next_obs, self.image_size, "next_obs", device)
        check_pair(obs, next_obs)
        method, terms, reg_info = self.loss_terms(obs, next_obs, flow)
        reg_loss = reg_info.pop("loss")
        loss = method + self.reg_weight * reg_loss
        stats = {"loss": loss, "method_loss": method, "reg_loss": reg_loss, **terms}
        stats.update({f"{self.config.regularizer}/{key}": value for key, value in reg_info.items()})
        stats = {key: value.detach() for key, value in stats.items()}
        stats["reg_weight"] = loss.new_tensor(self.reg_weight)
        return loss, stats

    def forward(self, obs, next_obs, flow: torch.Tensor | None = None):
        """Same as ``compute_loss``: lets DistributedDataParallel wrap the model and sync grads."""
        return self.compute_loss(obs, next_obs, flow)

    # -- inference ----------------------------------------------------------------------------
    def encode(self, obs, next_obs):
        """Latent actions z (B, d_z) for frame pairs; deterministic (VAE mean, VQ code).
        numpy in -> numpy float32 out; torch in -> torch out."""
        device = self.device
        obs_tensor, from_numpy = to_model_images(obs, self.image_size, "obs", device)
        next_tensor, _ = to_model_images(next_obs, self.image_size, "next_obs", device)
        check_pair(obs_tensor, next_tensor)
        with torch.no_grad(), evaluating(self):
            z = self.regularizer.latent(self.encoder(self.encoder_input(obs_tensor, next_tensor)))
        return z.cpu().numpy().astype("float32") if from_numpy else z

    def predict(self, obs, z):
        predicting = [entry.name for entry in PARADIGMS if entry.target.can_predict]
        raise ValueError(
            f"paradigm {self.config.paradigm!r} has no forward dynamics model, so it cannot "
            f"predict frames (can_predict is False); use one of {predicting}"
        )

    @property
    def resolved_components(self) -> dict[str, str]:
        """The frozen feature encoder / flow backend this model runs
        (:meth:`LAMConfig.resolved_components`)."""
        return self.config.resolved_components()

    @property
    def device(self) -> torch.device:
        """Where the weights live."""
        return next(self.parameters()).device

    # -- checkpoints --------------------------------------------------------------------------
    @classmethod
    def from_config(cls, config: LAMConfig) -> LatentActionModelModule:
        return build(config)

    def checkpoint_state(self) -> dict[str, torch.Tensor]:
        """All of the state except pretrained frozen feature weights (DINOv2: loaded again from
        their own file)."""
        state = self.state_dict()
        if not FEATURE_ENCODERS[self.config.effective_feature_encoder].weights_in_checkpoint:
            state = {key: value for key, value in state.items() if not key.startswith("delta.features.")}
        return state

    def checkpoint_fields(self) -> dict[str, dict]:
        # What "auto" became (e.g. a random-conv stand-in for DINOv2), and how strong lambda_reg
        # really is, for readers.
        return {
            "resolved_components": self.resolved_components,
            "loss_scale": {
                "recon_reduction": self.config.recon_reduction,
                "reconstruction_elements": self.reconstruction_elements,
                "effective_reg_strength": self.effective_reg_strength,
            },
        }

    @classmethod
    def upgrade_document(cls, document, path):
        # Version 1 named its version "format_version"; LAMConfig.from_dict reads its flat fields.
        if document.get("format_version") == 1 and "version" not in document:
            return {**document, "version": cls.checkpoint_version}
        return super().upgrade_document(document, path)


def _at_frame_size(delta: torch.Tensor, image_size: int) -> torch.Tensor:
    """Delta maps resized to the frame side (feature grids are coarser than the frames)."""
    if delta.shape[-1] != image_size:
        delta = F.interpolate(delta, size=(image_size, image_size), mode="bilinear", align_corners=False)
    return delta


def _make_encoder(config: LAMConfig, frame_channels: list[int], out_dim: int) -> nn.Module:
    return BACKBONES[config.backbone].target.encoder(config, frame_channels, out_dim)


def _map_decoder(config: LAMConfig, channels: int, size: int) -> LatentToMapDecoder:
    # z-only decoders are convolutional whatever the backbone; with another backbone they take
    # the conv backbone's default width and depth.
    conv = BACKBONES["conv"]
    width, depth = (
        (config.effective_width, config.effective_depth)
        if config.backbone == conv.name
        else (conv.default_width, conv.default_depth)
    )
    return LatentToMapDecoder(config.latent_dim, channels, size, width, depth)


class IDMFDMModel(LatentActionModelModule):
    """z = IDM(o_t, o_t+1) (LAPO, LAOF) or IDM(o_t, Delta_t) (CoMo); o_hat = FDM(o_t, z);
    L_recon = ||o_t+1 - o_hat||^2 (mean or sum over pixels, ``recon_reduction``). LAOF adds L_flow = ||f - FlowDecoder(z)||^2
    with f the estimated optical flow (units of the image side)."""

    can_predict = True

    def __init__(self, config: LAMConfig) -> None:
        super().__init__(config)
        self.delta = build_delta(config.effective_delta, config) if config.effective_delta else None
        second_channels = self.delta.channels if self.delta is not None else 3
        self.encoder = _make_encoder(config, [3, second_channels], self.regularizer.input_dim)
        self.fdm = BACKBONES[config.backbone].target.fdm(config)
        targets_flow = PARADIGMS[config.paradigm].targets_flow
        self.flow_decoder = _map_decoder(config, 2, config.image_size) if targets_flow else None
        self.flow_estimator = FlowEstimator(config.flow_backend, config.raft_weights, config.raft_model) if targets_flow else None

    @property
    def reconstruction_elements(self) -> int:
        return 3 * self.image_size**2

    def encoder_input(self, obs, next_obs, flow=None):
        if self.delta is None:
            return torch.cat([obs, next_obs], dim=1)
        return torch.cat([obs, _at_frame_size(self.delta(obs, next_obs), self.image_size)], dim=1)

    def loss_terms(self, obs, next_obs, flow=None):
        z, reg_info = self.infer_latent(obs, next_obs)
        recon = self.squared_error(self.fdm(obs, z), next_obs)
        terms = {"recon_loss": recon}
        if self.flow_decoder is None:
            return recon, terms, reg_info
        target = _flow_target(self.flow_estimator, obs, next_obs, flow)
        terms["flow_loss"] = self.squared_error(self.flow_decoder(z), target)
        return recon + terms["flow_loss"], terms, reg_info

    def predict(self, obs, z):
        """FDM: predicted next frames in [0, 1]; numpy in -> numpy (B, H, W, 3) float32."""
        device = self.device
        obs_tensor, from_numpy = to_model_images(obs, self.image_size, "obs", device)
        z_tensor = to_model_latents(z, self.latent_dim, obs_tensor.shape[0], device)
        with torch.no_grad(), evaluating(self):
            predicted = self.fdm(obs_tensor, z_tensor).clamp(0.0, 1.0)
        return predicted.permute(0, 2, 3, 1).cpu().numpy() if from_numpy else predicted

    def predict_flow(self, z: torch.Tensor) -> torch.Tensor:
        """LAOF's FlowDecoder(z): (B, 2, H, W) flow in pixels."""
        if self.flow_decoder is None:
            raise ValueError(f"paradigm {self.config.paradigm!r} has no flow decoder (only laof)")
        return self.flow_decoder(z) * self.image_size


PARADIGMS.register("lapo", deltas=())(IDMFDMModel)
PARADIGMS.register("laof", deltas=(), targets_flow=True)(IDMFDMModel)
PARADIGMS.register("como", deltas=("dino", "rgb"), default_delta="dino")(IDMFDMModel)


@PARADIGMS.register("cfd_ae", deltas=None, default_delta="rgb")
class CFDAEModel(LatentActionModelModule):
    """CFD-AE: z = Encoder(Delta_t), Delta_hat = Decoder(z), L_delta = ||Delta_t - Delta_hat||^2
    (reduced as ``recon_reduction``), Delta in {rgb, dino, flow}. It has no FDM: ``predict`` raises."""

    can_predict = False

    def __init__(self, config: LAMConfig) -> None:
        super().__init__(config)
        self.delta = build_delta(config.effective_delta, config)
        self.encoder = _make_encoder(config, [self.delta.channels], self.regularizer.input_dim)
        self.decoder = _map_decoder(config, self.delta.channels, self.delta.size)

    @property
    def reconstruction_elements(self) -> int:
        return self.delta.channels * self.delta.size**2

    def encoder_input(self, obs, next_obs, flow=None):
        return _at_frame_size(self.delta(obs, next_obs, flow), self.image_size)

    def loss_terms(self, obs, next_obs, flow=None):
        target = self.delta(obs, next_obs, flow)
        z, reg_info = self.regularizer(self.encoder(_at_frame_size(target, self.image_size)))
        delta_loss = self.squared_error(self.decoder(z), target)
        return delta_loss, {"delta_loss": delta_loss}, reg_info


def build(config: LAMConfig) -> LatentActionModelModule:
    """The model a LAMConfig describes (fresh weights, training mode)."""
    if not isinstance(config, LAMConfig):
        raise TypeError(f"build() needs a LAMConfig, got {type(config).__name__}")
    config.validate()
    model = PARADIGMS[config.paradigm].target(config)
    if BACKBONES[config.backbone].channels_last:
        model = model.to(memory_format=torch.channels_last)
    return model
