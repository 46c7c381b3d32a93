"""Optical flow between frame pairs: OpenCV DIS (default) or Farneback, torchvision RAFT from a
local weights file, or SEA-RAFT through ``ptlflow`` from a local checkpoint file. Flow is
(B, 2, H, W) float32 in pixels (dx, dy). The OpenCV backends are stand-ins for RAFT; no backend
silently replaces another: RAFT and SEA-RAFT raise when their weights or package are missing."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from latent_gym.frames import tensor_to_frames
from latent_gym.lam.config import SEA_RAFT_MODELS
from latent_gym.lam.deltas.stand_ins import announce_stand_in
from latent_gym.lam.registries import FLOW_BACKENDS


class FlowEstimator:
    """Callable (obs, next_obs) -> flow with the backend registered as ``backend`` in
    :data:`~latent_gym.lam.registries.FLOW_BACKENDS`. Inputs: float torch (B, 3, H, W) in [0, 1]
    or numpy uint8 (B, H, W, 3); output: torch float32 (B, 2, H, W) in pixels on the input's
    device. The OpenCV backends stand in for RAFT and are announced once per process."""

    def __init__(self, backend: str = "dis", raft_weights: str | None = None, raft_model: str = "raft_small") -> None:
        if backend not in FLOW_BACKENDS:
            raise ValueError(f"flow backend must be one of {list(FLOW_BACKENDS.names())}, got {backend!r}")
        self.backend = backend
        self._estimate = FLOW_BACKENDS[backend].target(raft_weights, raft_model)

    def __call__(self, obs, next_obs) -> torch.Tensor:
        return self._estimate(obs, next_obs)


class _OpenCVFlow:
    """Per-pair OpenCV flow on grayscale uint8 frames; subclasses give ``pair_flow``."""

    name: str

    def __init__(self, raft_weights: str | None = None, raft_model: str = "raft_small") -> None:
        announce_stand_in(self.name)

    def __call__(self, obs, next_obs) -> torch.Tensor:
        device = obs.device if isinstance(obs, torch.Tensor) else torch.device("cpu")
        first, second = (_as_uint8(x) for x in (obs, next_obs))
        flows = [
            self.pair_flow(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), cv2.cvtColor(b, cv2.COLOR_RGB2GRAY))
            for a, b in zip(first, second)
        ]
        return torch.from_numpy(np.stack(flows)).permute(0, 3, 1, 2).contiguous().to(device)

    def pair_flow(self, gray_first: np.ndarray, gray_second: np.ndarray) -> np.ndarray:
        raise NotImplementedError


@FLOW_BACKENDS.register("dis")
class DISFlow(_OpenCVFlow):
    """OpenCV DIS, medium preset (the default; needs no weights)."""

    name = "dis"

    def __init__(self, raft_weights: str | None = None, raft_model: str = "raft_small") -> None:
        super().__init__(raft_weights, raft_model)
        self._dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)

    def pair_flow(self, gray_first, gray_second):
        return self._dis.calc(gray_first, gray_second, None).astype(np.float32)


@FLOW_BACKENDS.register("farneback")
class FarnebackFlow(_OpenCVFlow):
    """OpenCV Farneback."""

    name = "farneback"

    def pair_flow(self, gray_first, gray_second):
        return cv2.calcOpticalFlowFarneback(gray_first, gray_second, None, 0.5, 3, 15, 3, 5, 1.2, 0).astype(np.float32)


@FLOW_BACKENDS.register("raft")
class RAFTFlow:
    """torchvision RAFT from a local state-dict file (nothing is downloaded)."""

    def __init__(self, raft_weights: str | None = None, raft_model: str = "raft_small") -> None:
        self._raft = self._load(raft_weights, raft_model)

    def _load(self, weights: str | None, model_name: str):
        return _load_raft(weights, model_name)

    def _predict(self, model, first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
        return model(first * 2 - 1, second * 2 - 1)[-1]

    @torch.no_grad()
    def __call__(self, obs, next_obs) -> torch.Tensor:
        device = obs.device if isinstance(obs, torch.Tensor) else torch.device("cpu")
        first, second = (_as_float_tensor(x, device) for x in (obs, next_obs))
        model = self._raft.to(first.device)
        side = first.shape[-1]
        # RAFT needs sides divisible by 8 and works best above ~128 px; resize and rescale back.
        work = max(128, (side + 7) // 8 * 8)

        def resize(x):
            return torch.nn.functional.interpolate(x, size=(work, work), mode="bilinear", align_corners=False)

        flow = self._predict(model, resize(first), resize(second))
        flow = torch.nn.functional.interpolate(flow, size=(side, side), mode="bilinear", align_corners=False)
        return flow * (side / work)


@FLOW_BACKENDS.register("sea_raft")
class SEARAFTFlow(RAFTFlow):
    """SEA-RAFT (Wang et al. 2024) through ``ptlflow``, from a local checkpoint file given as
    ``raft_weights`` (nothing is downloaded); ``raft_model`` picks the variant (``sea_raft_s``
    when it is left at a torchvision name). Raises when ``ptlflow`` or the file is missing: it is
    never replaced by a stand-in."""

    def _load(self, weights: str | None, model_name: str):
        return _load_sea_raft(weights, model_name if model_name in SEA_RAFT_MODELS else "sea_raft_s")

    def _predict(self, model, first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
        # ptlflow models take {"images": (B, 2, 3, H, W)} in [0, 1] and return flows (B, 1, 2, H, W).
        return model({"images": torch.stack([first, second], dim=1)})["flows"][:, 0]


def _load_sea_raft(weights: str | None, model_name: str):
    if not weights:
        raise ValueError(
            "flow backend 'sea_raft' needs raft_weights: a local ptlflow SEA-RAFT checkpoint file "
            f"(for {model_name}, e.g. {model_name}-things.ckpt; latent-gym train-lam: --lam.raft-weights PATH); "
            "nothing is downloaded. Use flow_backend='dis' or 'farneback' (stand-ins, labelled as such) to run without."
        )
    path = Path(weights)
    if not path.is_file():
        raise FileNotFoundError(f"SEA-RAFT checkpoint file not found: {path}")
    try:
        import ptlflow
    except ImportError as error:
        raise ImportError(
            "flow backend 'sea_raft' needs the ptlflow package (pip install ptlflow), which provides SEA-RAFT; "
            f"it is not installed here ({error}). Use flow_backend='dis' or 'farneback' (stand-ins) to run without."
        ) from error
    model = ptlflow.get_model(model_name, ckpt_path=str(path))
    return model.eval().requires_grad_(False)


def _as_uint8(images) -> np.ndarray:
    if isinstance(images, torch.Tensor):
        return tensor_to_frames(images)
    images = np.asarray(images)
    if images.dtype != np.uint8 or images.ndim != 4 or images.shape[-1] != 3:
        raise ValueError(f"flow input must be uint8 (B, H, W, 3) or float torch (B, 3, H, W), got {images.dtype} {images.shape}")
    return images


def _as_float_tensor(images, device) -> torch.Tensor:
    if isinstance(images, torch.Tensor):
        return images.float()
    return torch.from_numpy(_as_uint8(images)).to(device).permute(0, 3, 1, 2).float() / 255.0


def _load_raft(weights: str | None, model_name: str):
    if not weights:
        raise ValueError(
            "flow backend 'raft' needs raft_weights: a local torchvision RAFT state-dict file "
            "(e.g. raft_small_C_T_V2-01064c6d.pth); nothing is downloaded. The default 'dis' "
            "backend needs no weights."
        )
    path = Path(weights)
    if not path.is_file():
        raise FileNotFoundError(f"RAFT weights file not found: {path}")
    try:
        from torchvision.models import optical_flow
    except Exception as error:  # torchvision missing, or built for another torch
        raise ImportError(
            "flow backend 'raft' needs torchvision built for the installed torch "
            f"({torch.__version__}); install the matching torchvision, or use flow_backend='dis'. "
            f"Import failed with: {error}"
        ) from error
    if model_name not in ("raft_small", "raft_large"):
        raise ValueError(f"raft_model must be 'raft_small' or 'raft_large', got {model_name!r}")
    model = getattr(optical_flow, model_name)(weights=None)
    model.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    return model.eval().requires_grad_(False)
