"""LAMConfig: every choice that defines a latent action model, validated and JSON-serializable."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Any

PARADIGMS = ("lapo", "laof", "como", "cfd_ae")
"""IDM-FDM paradigms (lapo, laof, como) and the consecutive-frame-difference autoencoder."""
REGULARIZERS = ("ae", "vae", "vq", "sparsity", "sigreg")
DELTAS = ("rgb", "dino", "flow")
BACKBONES = ("conv", "st_transformer")
FLOW_BACKENDS = ("dis", "farneback", "raft")
FEATURE_ENCODERS = ("auto", "dinov2", "random_conv")

RECOMMENDED_REG_WEIGHTS = {"ae": 0.0, "vae": 1e-7, "vq": 1.0, "sparsity": 1e-5, "sigreg": 1e-3}
"""The paper's recommended lambda_reg per regularizer (Section Q2 guidelines; AE has no L_reg)."""

STAND_INS = {"random_conv": "DINOv2", "dis": "RAFT", "farneback": "RAFT"}
"""Frozen components that need no weights, standing in for the pretrained one named here."""

# backbone -> (width, depth) used when the config leaves them unset.
BACKBONE_DEFAULTS = {"conv": (32, 4), "st_transformer": (256, 8)}


@dataclass
class LAMConfig:
    """Configuration of a latent action model (the paper's Stage I)."""

    paradigm: str = "lapo"
    """Latent action modeling paradigm: "lapo", "laof" (LAPO + optical-flow decoder), "como"
    (IDM sees o_t and a feature difference) or "cfd_ae" (autoencoder of a frame difference)."""
    regularizer: str = "vae"
    """Latent regularizer: "ae" (none), "vae" (KL to N(0, I)), "vq" (VQ-VAE codebook),
    "sparsity" (L1/L2 energy + VCM) or "sigreg" (sliced Epps-Pulley Gaussianity test)."""
    reg_weight: float | None = None
    """lambda_reg in L = L_method + lambda_reg * L_reg; None takes the paper's recommended value
    (VAE 1e-7, Sparsity 1e-5, SIGReg 1e-3, VQ 1, AE 0)."""
    latent_dim: int = 32
    """d_z, the size of one latent action (the paper recommends 32)."""
    image_size: int = 64
    """Square side (pixels) of the frames the model reads; inputs must have this size."""
    backbone: str = "conv"
    """"conv" (small CNN IDM + FiLM-conditioned CNN FDM, trains on a CPU) or "st_transformer"
    (Genie-style spatiotemporal transformer for GPU-scale runs)."""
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
    no weights), "farneback" (OpenCV) or "raft" (torchvision RAFT, needs ``raft_weights``)."""
    raft_weights: str | None = None
    """Local RAFT state-dict file (torchvision raft_large/raft_small layout)."""
    raft_model: str = "raft_small"
    """torchvision RAFT variant matching ``raft_weights``: "raft_small" or "raft_large"."""
    vq_codebook_size: int = 64
    """Number of codebook entries e_k (vq only)."""
    vq_beta: float = 0.25
    """Commitment weight beta_vq in ||sg[z]-e_k||^2 + beta ||z-sg[e_k]||^2 (vq only)."""
    vq_ema_decay: float | None = None
    """None: the codebook learns from the codebook loss term; a decay in (0, 1) (e.g. 0.99):
    the codebook follows exponential moving averages of its assigned latents instead."""
    vq_dead_code_threshold: float = 0.01
    """A code whose running assignments per batch fall below this is restarted from a batch
    latent; 0 disables restarts (vq only)."""
    sigreg_num_projections: int = 256
    """M, random unit directions drawn fresh every training step (sigreg only)."""
    sigreg_t_max: float = 3.0
    """Upper end of the Epps-Pulley integration grid [0, t_max] (sigreg only)."""
    sigreg_num_points: int = 17
    """Trapezoid nodes of the Epps-Pulley integral, odd (sigreg only)."""
    sparsity_l1: float = 0.01
    """lambda_l1 of the energy E(z) (sparsity only; paper value 0.01)."""
    sparsity_l2: float = 1.0
    """lambda_l2 of the energy E(z) (sparsity only; paper value 1)."""
    vcm_variance: float = 0.1
    """lambda_V of the VCM variance hinge (sparsity only; paper value 0.1)."""
    vcm_covariance: float = 0.001
    """lambda_C of the VCM off-diagonal covariance term (sparsity only; paper value 0.001)."""
    vcm_mean: float = 0.1
    """lambda_M of the VCM mean term (sparsity only; paper value 0.1)."""
    seed: int = 0
    """Seed of the frozen random feature encoder and of SIGReg's direction stream."""

    def __post_init__(self) -> None:
        self.validate()

    # -- derived values -------------------------------------------------------------------
    @property
    def effective_reg_weight(self) -> float:
        """lambda_reg actually used: reg_weight, or the paper's recommended value."""
        return RECOMMENDED_REG_WEIGHTS[self.regularizer] if self.reg_weight is None else float(self.reg_weight)

    @property
    def effective_width(self) -> int:
        return BACKBONE_DEFAULTS[self.backbone][0] if self.width is None else self.width

    @property
    def effective_depth(self) -> int:
        return BACKBONE_DEFAULTS[self.backbone][1] if self.depth is None else self.depth

    @property
    def effective_delta(self) -> str | None:
        """Delta used by como/cfd_ae (their defaults applied), None for lapo/laof."""
        if self.delta is not None:
            return self.delta
        return {"como": "dino", "cfd_ae": "rgb"}.get(self.paradigm)

    @property
    def effective_feature_encoder(self) -> str:
        if self.feature_encoder != "auto":
            return self.feature_encoder
        return "dinov2" if self.dinov2_weights else "random_conv"

    @property
    def needs_flow(self) -> bool:
        """True where training targets include optical flow (laof, or cfd_ae on flow)."""
        return self.paradigm == "laof" or (self.paradigm == "cfd_ae" and self.effective_delta == "flow")

    def resolved_components(self) -> dict[str, str]:
        """The frozen components this model really runs, "auto" resolved: ``feature_encoder``
        ("dinov2" or "random_conv") where a "dino" delta is used, ``flow_backend`` ("raft",
        "dis" or "farneback") where optical flow is; empty when neither is (lapo, rgb deltas).
        Saved in checkpoints and shown in score tables (see :func:`describe_components`), so a
        random-conv "dino" model is never reported as a DINOv2 one."""
        components = {}
        if self.paradigm in ("como", "cfd_ae") and self.effective_delta == "dino":
            components["feature_encoder"] = self.effective_feature_encoder
        if self.needs_flow:
            components["flow_backend"] = self.flow_backend
        return components

    def regularizer_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``latent_gym.lam.regularizers.build(self.regularizer, ...)``."""
        kwargs: dict[str, Any] = {"latent_dim": self.latent_dim}
        if self.regularizer == "vq":
            kwargs.update(codebook_size=self.vq_codebook_size, beta=self.vq_beta,
                          ema_decay=self.vq_ema_decay, dead_code_threshold=self.vq_dead_code_threshold)
        elif self.regularizer == "sigreg":
            kwargs.update(num_projections=self.sigreg_num_projections, t_max=self.sigreg_t_max,
                          num_points=self.sigreg_num_points, seed=self.seed)
        elif self.regularizer == "sparsity":
            kwargs.update(lambda_l1=self.sparsity_l1, lambda_l2=self.sparsity_l2, lambda_v=self.vcm_variance,
                          lambda_c=self.vcm_covariance, lambda_m=self.vcm_mean)
        return kwargs

    # -- validation -----------------------------------------------------------------------
    def validate(self) -> None:
        """Raise ValueError quoting the first bad field value."""
        _choice("paradigm", self.paradigm, PARADIGMS)
        _choice("regularizer", self.regularizer, REGULARIZERS)
        _choice("backbone", self.backbone, BACKBONES)
        _choice("flow_backend", self.flow_backend, FLOW_BACKENDS)
        _choice("feature_encoder", self.feature_encoder, FEATURE_ENCODERS)
        _choice("raft_model", self.raft_model, ("raft_small", "raft_large"))
        if self.reg_weight is not None:
            _finite_number("reg_weight", self.reg_weight, minimum=0.0)
        _positive_int("latent_dim", self.latent_dim)
        _positive_int("image_size", self.image_size, minimum=8)
        _positive_int("num_heads", self.num_heads)
        _positive_int("patch_size", self.patch_size)
        _positive_int("feature_dim", self.feature_dim)
        _positive_int("dinov2_input_size", self.dinov2_input_size, minimum=14)
        if self.dinov2_input_size % 14:
            raise ValueError(f"dinov2_input_size must be a multiple of 14 (the DINOv2 patch), got {self.dinov2_input_size!r}")
        if self.width is not None:
            _positive_int("width", self.width)
        if self.depth is not None:
            _positive_int("depth", self.depth)
        if self.backbone == "conv" and 2 ** self.effective_depth > self.image_size:
            raise ValueError(f"depth={self.effective_depth!r} halves image_size={self.image_size!r} below one pixel")
        if self.backbone == "st_transformer":
            if self.image_size % self.patch_size:
                raise ValueError(f"image_size={self.image_size!r} is not a multiple of patch_size={self.patch_size!r}")
            if self.effective_width % self.num_heads:
                raise ValueError(f"width={self.effective_width!r} is not divisible by num_heads={self.num_heads!r}")
        if self.delta is not None:
            _choice("delta", self.delta, DELTAS)
            allowed = {"lapo": (), "laof": (), "como": ("dino", "rgb"), "cfd_ae": DELTAS}[self.paradigm]
            if self.delta not in allowed:
                raise ValueError(f"delta={self.delta!r} does not apply to paradigm={self.paradigm!r}"
                                 f" (allowed: {list(allowed) or 'none, leave delta unset'})")
        if self.feature_encoder == "dinov2" and not self.dinov2_weights:
            raise ValueError("feature_encoder='dinov2' needs dinov2_weights: a local state-dict file or torch.hub "
                             "repo directory (nothing is downloaded); use feature_encoder='random_conv' to run without")
        _positive_int("vq_codebook_size", self.vq_codebook_size, minimum=2)
        _finite_number("vq_beta", self.vq_beta, minimum=0.0)
        if self.vq_ema_decay is not None and not (0.0 < float(self.vq_ema_decay) < 1.0):
            raise ValueError(f"vq_ema_decay must be None or in (0, 1), got {self.vq_ema_decay!r}")
        _finite_number("vq_dead_code_threshold", self.vq_dead_code_threshold, minimum=0.0)
        _positive_int("sigreg_num_projections", self.sigreg_num_projections)
        _finite_number("sigreg_t_max", self.sigreg_t_max, minimum=1e-6)
        _positive_int("sigreg_num_points", self.sigreg_num_points, minimum=3)
        if self.sigreg_num_points % 2 == 0:
            raise ValueError(f"sigreg_num_points must be odd, got {self.sigreg_num_points!r}")
        for name in ("sparsity_l1", "sparsity_l2", "vcm_variance", "vcm_covariance", "vcm_mean"):
            _finite_number(name, getattr(self, name), minimum=0.0)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"seed must be an int, got {self.seed!r}")

    # -- serialization --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "LAMConfig":
        if not isinstance(data, dict):
            raise ValueError(f"a LAMConfig needs a JSON object, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown LAMConfig field(s) {unknown}; known fields: {sorted(known)}")
        return cls(**data)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "LAMConfig":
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
    return ", ".join(f"{key}={value}" + (f" (stand-in for {STAND_INS[value]})" if value in STAND_INS else "")
                     for key, value in components.items())


def _choice(name: str, value: Any, options: tuple[str, ...]) -> None:
    if value not in options:
        raise ValueError(f"{name} must be one of {list(options)}, got {value!r}")


def _positive_int(name: str, value: Any, minimum: int = 1) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")


def _finite_number(name: str, value: Any, minimum: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < minimum:
        raise ValueError(f"{name} must be a finite number >= {minimum}, got {value!r}")
