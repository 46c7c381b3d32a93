"""LAMConfig: every choice that defines a latent action model, validated and JSON-serializable."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

from latent_gym.config_checks import check_choice, check_int, check_number, config_from_dict, is_int
from latent_gym.lam import regularizers
from latent_gym.lam.registries import BACKBONES, DELTAS, FEATURE_ENCODERS, FLOW_BACKENDS, PARADIGMS, REGULARIZERS

STAND_INS = {"random_conv": "DINOv2", "dis": "RAFT", "farneback": "RAFT"}
"""Frozen components that need no weights, standing in for the pretrained one named here."""
COMPONENT_LABELS = {
    "random_conv": "random-conv",
    "dinov2": "DINOv2",
    "dis": "DIS flow",
    "farneback": "Farneback flow",
    "raft": "RAFT",
    "sea_raft": "SEA-RAFT",
}
"""The name a report gives the method a frozen component really runs (a row is named after it)."""
SEA_RAFT_MODELS = ("sea_raft_s", "sea_raft_m", "sea_raft_l")
"""ptlflow's SEA-RAFT variants (``LAMConfig.raft_model`` where ``flow_backend='sea_raft'``)."""
FDM_HEADS = ("gated", "plain")
"""FDM output heads (``LAMConfig.fdm_head``): ``gated`` blends predicted content with o_t through a
per-pixel copy gate (``latent_gym.lam.backbones.conv.blend_prediction``); ``plain`` predicts the
frame itself, ô = sigmoid(c), as a Genie-style decoder does (the paper's setting: o_t enters only
as an input)."""
RECON_REDUCTIONS = ("mean", "sum")
"""``LAMConfig.recon_reduction`` choices."""


@dataclass
class LAMConfig:
    """Configuration of a latent action model (the paper's Stage I)."""

    paradigm: str = "lapo"
    """Latent action modeling paradigm: "lapo", "laof" (LAPO + optical-flow decoder), "como"
    (IDM sees o_t and a feature difference) or "cfd_ae" (autoencoder of a frame difference)."""
    regularizer: str = "vae"
    """Latent regularizer: "ae" (none), "vae" (KL to N(0, I)), "vq" (VQ-VAE codebook),
    "sparsity" (L1/L2 energy + VCM), "sigreg" (sliced Epps-Pulley Gaussianity test), or any
    other name in ``latent_gym.lam.registries.REGULARIZERS``."""
    regularizer_options: dict[str, int | float | bool | None | str] = field(default_factory=dict)
    """Fields of the chosen regularizer's options class; unset ones take its defaults. vq
    (VQConfig): codebook_size 64, beta 0.25, ema_decay None, dead_code_threshold 0.01; sparsity
    (SparsityConfig): lambda_l1 0.01, lambda_l2 1, lambda_v 0.1, lambda_c 0.001, lambda_m 0.1;
    sigreg (SIGRegConfig): num_projections 256, t_max 3, num_points 17; ae and vae have none."""
    reg_weight: float | None = None
    """lambda_reg in L = L_method + lambda_reg * L_reg; None takes the regularizer's registered
    recommended value (the paper's: VAE 1e-7, Sparsity 1e-5, SIGReg 1e-3, VQ 1, AE 0)."""
    recon_reduction: str = "mean"
    """How the squared errors of L_method (L_recon, L_flow, L_delta) are reduced over one sample's
    elements before the batch mean: "mean" (over pixels x channels; independent of the image
    size) or "sum" (the paper's ||.||_2^2 read literally). L_reg's terms are sums over d_z either
    way, so under "mean" lambda_reg weighs as lambda_reg * (elements per sample) against a summed
    reconstruction: see ``LatentActionModelModule.effective_reg_strength`` and docs/lam.md."""
    latent_dim: int = 32
    """d_z, the size of one latent action (the paper recommends 32)."""
    image_size: int = 64
    """Square side (pixels) of the frames the model reads; inputs must have this size."""
    backbone: str = "conv"
    """"conv" (small CNN IDM + FiLM-conditioned CNN FDM, trains on a CPU) or "st_transformer"
    (Genie-style spatiotemporal transformer for GPU-scale runs)."""
    fdm_head: str = "gated"
    """Output head of the FDM: "gated" (o_hat = o_t + alpha (c - o_t), a per-pixel copy gate; raises
    SSIM gain on mostly static frames) or "plain" (o_hat = sigmoid(c): the frame predicted outright,
    as the paper's Genie-style decoder does; gains comparable to the paper's)."""
    width: int | None = None
    """Base channel count (conv, default 32) or token width (st_transformer, default 256)."""
    depth: int | None = None
    """Number of stride-2 stages (conv, default 4) or of transformer blocks (default 8)."""
    num_heads: int = 4
    """Attention heads per transformer block (st_transformer only)."""
    patch_size: int = 8
    """Side of the square image patches that become tokens (st_transformer only)."""
    delta: str | None = None
    """Frame difference Delta_t: "rgb" (pixel difference), "dino" (feature difference) or
    "flow" (optical flow). cfd_ae: any (default "rgb"); como: "dino" (default) or "rgb";
    lapo/laof: must stay None."""
    feature_encoder: str = "auto"
    """Frozen encoder behind the "dino" delta: "dinov2" (needs ``dinov2_weights``),
    "random_conv" (frozen seeded random conv features, no download) or "auto" (dinov2 when
    ``dinov2_weights`` is set, else random_conv; resolved at construction)."""
    dinov2_weights: str | None = None
    """Local DINOv2 weights: a state-dict file (.pth/.pt/.safetensors) or a torch.hub repo
    directory with hubconf.py. Nothing is downloaded."""
    dinov2_model: str = "dinov2_vits14"
    """Hub entry point used when ``dinov2_weights`` is a hub repo directory."""
    dinov2_input_size: int = 224
    """Frames are resized to this side (a multiple of 14) before DINOv2."""
    feature_dim: int = 64
    """Channels of the random_conv feature map (dinov2 sets its own)."""
    flow_backend: str = "dis"
    """Optical flow estimator for laof targets and the flow delta: "dis" (OpenCV DIS, default,
    no weights), "farneback" (OpenCV), "raft" (torchvision RAFT, needs ``raft_weights``) or
    "sea_raft" (SEA-RAFT through ``ptlflow``, needs the package and ``raft_weights``). The OpenCV
    backends are stand-ins for RAFT and are reported as "DIS flow" / "Farneback flow"."""
    raft_weights: str | None = None
    """Local RAFT state-dict file (torchvision raft_large/raft_small layout), or for "sea_raft"
    a local ptlflow SEA-RAFT checkpoint file."""
    raft_model: str = "raft_small"
    """torchvision RAFT variant matching ``raft_weights``: "raft_small" or "raft_large"; for
    "sea_raft" one of :data:`SEA_RAFT_MODELS` (a torchvision name means "sea_raft_s")."""
    seed: int = 0
    """Seed of the frozen random feature encoder and of regularizers that draw randomness
    (SIGReg's direction stream)."""

    def __post_init__(self) -> None:
        self.validate()

    # -- derived values -------------------------------------------------------------------
    @property
    def effective_reg_weight(self) -> float:
        """lambda_reg actually used: reg_weight, or the regularizer's registered recommended value."""
        if self.reg_weight is None:
            return REGULARIZERS[self.regularizer].recommended_weight
        return float(self.reg_weight)

    @property
    def effective_width(self) -> int:
        return BACKBONES[self.backbone].default_width if self.width is None else self.width

    @property
    def effective_depth(self) -> int:
        return BACKBONES[self.backbone].default_depth if self.depth is None else self.depth

    @property
    def effective_delta(self) -> str | None:
        """Delta used by the paradigm (its registered default when unset), None for those
        whose IDM reads both frames (lapo, laof)."""
        if self.delta is not None:
            return self.delta
        return PARADIGMS[self.paradigm].default_delta

    @property
    def effective_feature_encoder(self) -> str:
        if self.feature_encoder != "auto":
            return self.feature_encoder
        return "dinov2" if self.dinov2_weights else "random_conv"

    @property
    def needs_flow(self) -> bool:
        """True where training targets include optical flow (laof, or cfd_ae on flow)."""
        delta = self.effective_delta
        return PARADIGMS[self.paradigm].targets_flow or (delta is not None and DELTAS[delta].needs_flow)

    def resolved_components(self) -> dict[str, str]:
        """The frozen components this model really runs, "auto" resolved: ``feature_encoder``
        ("dinov2" or "random_conv") where a "dino" delta is used, ``flow_backend`` ("raft",
        "dis" or "farneback") where optical flow is; empty when neither is (lapo, rgb deltas).
        Saved in checkpoints and shown in score tables (see :func:`describe_components`), so a
        random-conv "dino" model is never reported as a DINOv2 one."""
        components = {}
        delta = self.effective_delta
        if delta is not None and DELTAS[delta].uses_feature_encoder:
            components["feature_encoder"] = self.effective_feature_encoder
        if self.needs_flow:
            components["flow_backend"] = self.flow_backend
        return components

    # -- validation -----------------------------------------------------------------------
    def validate(self) -> None:
        """Raise ValueError quoting the first bad field value."""
        PARADIGMS.check(self.paradigm)
        REGULARIZERS.check(self.regularizer)
        if not isinstance(self.regularizer_options, dict):
            raise ValueError(f"regularizer_options must be a dict of option values, got {self.regularizer_options!r}")
        try:
            regularizers.options_of(self.regularizer, self.regularizer_options)
        except (TypeError, ValueError) as error:
            raise ValueError(f"regularizer_options {self.regularizer_options!r}: {error}") from None
        BACKBONES.check(self.backbone)
        FLOW_BACKENDS.check(self.flow_backend)
        check_choice("fdm_head", self.fdm_head, FDM_HEADS)
        check_choice("recon_reduction", self.recon_reduction, RECON_REDUCTIONS)
        check_choice("feature_encoder", self.feature_encoder, ("auto", *FEATURE_ENCODERS.names()))
        raft_models = ("raft_small", "raft_large") + (SEA_RAFT_MODELS if self.flow_backend == "sea_raft" else ())
        check_choice("raft_model", self.raft_model, raft_models)
        if self.reg_weight is not None:
            check_number("reg_weight", self.reg_weight, minimum=0.0)
        check_int("latent_dim", self.latent_dim)
        check_int("image_size", self.image_size, minimum=8)
        check_int("num_heads", self.num_heads)
        check_int("patch_size", self.patch_size)
        check_int("feature_dim", self.feature_dim)
        check_int("dinov2_input_size", self.dinov2_input_size, minimum=14)
        if self.dinov2_input_size % 14:
            raise ValueError(f"dinov2_input_size must be a multiple of 14 (the DINOv2 patch), got {self.dinov2_input_size!r}")
        if self.width is not None:
            check_int("width", self.width)
        if self.depth is not None:
            check_int("depth", self.depth)
        BACKBONES[self.backbone].target.check(self)
        if self.delta is not None:
            DELTAS.check(self.delta)
            allowed = PARADIGMS[self.paradigm].deltas
            allowed = DELTAS.names() if allowed is None else allowed
            if self.delta not in allowed:
                raise ValueError(
                    f"delta={self.delta!r} does not apply to paradigm={self.paradigm!r}"
                    f" (allowed: {list(allowed) or 'none, leave delta unset'})"
                )
        if self.feature_encoder == "dinov2" and not self.dinov2_weights:
            raise ValueError(
                "feature_encoder='dinov2' needs dinov2_weights: a local state-dict file or torch.hub "
                "repo directory (nothing is downloaded); use feature_encoder='random_conv' to run without"
            )
        if not is_int(self.seed):
            raise ValueError(f"seed must be an int, got {self.seed!r}")

    # -- serialization --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LAMConfig:
        """The config of a dict of its fields; also reads version-1 checkpoints' flat
        regularizer fields (``vq_codebook_size``, ...) into ``regularizer_options``."""
        if isinstance(data, dict) and _VERSION_1_OPTIONS.keys() & data.keys():
            data = dict(data)
            chosen = data.get("regularizer", "vae")
            defaults = dataclasses.asdict(REGULARIZERS[chosen].config()) if chosen in REGULARIZERS else {}
            options = {
                option: data[key]
                for key, (regularizer, option) in _VERSION_1_OPTIONS.items()
                if key in data and regularizer == chosen and data[key] != defaults.get(option)
            }
            for key in _VERSION_1_OPTIONS.keys() & data.keys():
                del data[key]  # version 1 held every regularizer's options, used or not
            data.setdefault("regularizer_options", options)
        return config_from_dict(cls, data, "LAMConfig")

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> LAMConfig:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"LAMConfig JSON does not parse: {error}") from error
        return cls.from_dict(data)


def describe_components(components: dict[str, str] | None) -> str:
    """A score-table cell for :meth:`LAMConfig.resolved_components`: e.g.
    "feature_encoder=random_conv (stand-in for DINOv2)"; "none" for no frozen components, "n/a"
    for a LAM that does not say (``None``)."""
    if components is None:
        return "n/a"
    if not components:
        return "none"
    return ", ".join(
        f"{key}={value}" + (f" (stand-in for {STAND_INS[value]})" if value in STAND_INS else "")
        for key, value in components.items()
    )


def stand_in_notes(components: dict[str, str] | None) -> list[str]:
    """What ran in place of the paper's component, one note per stand-in in ``components``
    (:meth:`LAMConfig.resolved_components`): e.g. ["random-conv for DINOv2", "DIS flow for RAFT"];
    empty when every frozen component is the real one (or there are none)."""
    return [f"{COMPONENT_LABELS[value]} for {STAND_INS[value]}" for value in (components or {}).values() if value in STAND_INS]


# Version-1 LAMConfig fields -> (regularizer, option): options were flat fields then.
_VERSION_1_OPTIONS = {
    "vq_codebook_size": ("vq", "codebook_size"),
    "vq_beta": ("vq", "beta"),
    "vq_ema_decay": ("vq", "ema_decay"),
    "vq_dead_code_threshold": ("vq", "dead_code_threshold"),
    "sigreg_num_projections": ("sigreg", "num_projections"),
    "sigreg_t_max": ("sigreg", "t_max"),
    "sigreg_num_points": ("sigreg", "num_points"),
    "sparsity_l1": ("sparsity", "lambda_l1"),
    "sparsity_l2": ("sparsity", "lambda_l2"),
    "vcm_variance": ("sparsity", "lambda_v"),
    "vcm_covariance": ("sparsity", "lambda_c"),
    "vcm_mean": ("sparsity", "lambda_m"),
}
