"""The LAM's choosable components, each registered by the module that defines it:

- :data:`PARADIGMS`: model classes (``@PARADIGMS.register("lapo", deltas=(), ...)``);
- :data:`REGULARIZERS`: latent regularizers with their options class and recommended lambda_reg;
- :data:`DELTAS`: frame-difference modules Delta_t;
- :data:`FEATURE_ENCODERS`: frozen encoders behind the "dino" feature delta;
- :data:`FLOW_BACKENDS`: optical flow estimators (LAOF targets, the "flow" delta);
- :data:`BACKBONES`: network bodies (IDM encoder and FDM).

:class:`~latent_gym.lam.LAMConfig` validates its names against these and derives defaults from
them, so adding a component touches no config, model or CLI code.
"""

from __future__ import annotations

from dataclasses import dataclass

from latent_gym.registry import Registry


@dataclass(frozen=True)
class RegisteredParadigm:
    name: str
    target: type
    """The model class, built as ``target(config)``."""
    deltas: tuple[str, ...] | None
    """The deltas ``LAMConfig.delta`` may name: () for none (the IDM reads both frames), None
    for every registered delta."""
    default_delta: str | None = None
    """The delta used when ``LAMConfig.delta`` is unset."""
    targets_flow: bool = False
    """True when the training targets include optical flow (LAOF's flow decoder)."""


@dataclass(frozen=True)
class RegisteredRegularizer:
    name: str
    target: type
    """The module class, built as ``target(latent_dim, options, seed)``."""
    config: type
    """Frozen dataclass of its options (``LAMConfig.regularizer_options`` holds its fields)."""
    recommended_weight: float
    """lambda_reg used when ``LAMConfig.reg_weight`` is None (the paper's guideline value)."""


@dataclass(frozen=True)
class RegisteredDelta:
    name: str
    target: type
    """The module class, built as ``target(config)``, with ``channels`` and ``size`` attributes."""
    uses_feature_encoder: bool = False
    """True when it runs the frozen feature encoder (recorded in ``resolved_components``)."""
    needs_flow: bool = False
    """True when it is optical flow (a precomputed flow batch entry is passed to it)."""


@dataclass(frozen=True)
class RegisteredFeatureEncoder:
    name: str
    target: object
    """``target(config)`` -> a frozen module (B, 3, H, W) -> (B, channels, output_size, output_size)."""
    weights_in_checkpoint: bool = True
    """False for pretrained weights read from their own file (not copied into LAM checkpoints)."""


@dataclass(frozen=True)
class RegisteredFlowBackend:
    name: str
    target: type
    """``target(raft_weights, raft_model)`` -> a callable (obs, next_obs) -> flow (B, 2, H, W) in
    pixels, from float (B, 3, H, W) tensors in [0, 1] or uint8 (B, H, W, 3) arrays."""


@dataclass(frozen=True)
class RegisteredBackbone:
    name: str
    target: type
    """A class with static ``encoder(config, frame_channels, out_dim)`` (stacked inputs -> a
    flat vector), ``fdm(config)`` (FDM(o_t, z) -> o_t+1) and ``check(config)`` (ValueError for
    settings it cannot build)."""
    default_width: int
    """Width used when ``LAMConfig.width`` is None."""
    default_depth: int
    """Depth used when ``LAMConfig.depth`` is None."""
    channels_last: bool = False
    """Store conv weights channels-last (oneDNN runs small convolutions faster that way)."""


PARADIGMS: Registry[RegisteredParadigm] = Registry("paradigm", RegisteredParadigm)
REGULARIZERS: Registry[RegisteredRegularizer] = Registry("regularizer", RegisteredRegularizer)
DELTAS: Registry[RegisteredDelta] = Registry("delta", RegisteredDelta)
FEATURE_ENCODERS: Registry[RegisteredFeatureEncoder] = Registry("feature_encoder", RegisteredFeatureEncoder)
FLOW_BACKENDS: Registry[RegisteredFlowBackend] = Registry("flow_backend", RegisteredFlowBackend)
BACKBONES: Registry[RegisteredBackbone] = Registry("backbone", RegisteredBackbone)
