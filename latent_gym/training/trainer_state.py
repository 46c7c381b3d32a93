"""Training checkpoints: model through latent_gym.lam.save, trainer state as safetensors + JSON.

A checkpoint folder holds
- ``model.safetensors`` + ``config.json``: the LAM, exactly as ``latent_gym.lam.save`` writes it
  (so ``latent_gym.lam.load(folder)`` works on a training output folder);
- ``trainer_state.safetensors``: optimizer moments and every rank's RNG states (tensors only);
- ``trainer_state.json``: step, TrainConfig, optimizer hyperparameters, metric history and the
  SHA-256 of both safetensors files, written last so a half-written checkpoint is detected.
No pickle is ever written: the checkpoint holds data, never code.
"""

from __future__ import annotations

import json
import os
import random
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from latent_gym.checkpoints import file_sha256

STATE_JSON = "trainer_state.json"
STATE_TENSORS = "trainer_state.safetensors"
MODEL_WEIGHTS = "model.safetensors"
FORMAT_VERSION = 1
_STAGING = ".checkpoint-staging"


class CheckpointError(RuntimeError):
    """A checkpoint is missing, corrupt, or does not belong to this run."""


def capture_rng_state() -> tuple[dict[str, torch.Tensor], dict]:
    """This process's torch, CUDA, numpy and Python RNG states as (tensors, JSON-able meta)."""
    tensors = {"torch": torch.get_rng_state()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        for index, state in enumerate(torch.cuda.get_rng_state_all()):
            tensors[f"cuda.{index}"] = state
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    tensors["numpy.keys"] = torch.from_numpy(np.asarray(keys, dtype=np.int64))
    python_version, python_state, python_gauss = random.getstate()
    meta = {
        "numpy": [kind, int(pos), int(has_gauss), float(cached)],
        "python": [python_version, list(python_state), python_gauss],
    }
    return tensors, meta


def restore_rng_state(tensors: dict[str, torch.Tensor], meta: dict) -> None:
    torch.set_rng_state(tensors["torch"])
    cuda_states = [tensors[k] for k in sorted(k for k in tensors if k.startswith("cuda."))]
    if cuda_states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(cuda_states[: torch.cuda.device_count()])
    kind, pos, has_gauss, cached = meta["numpy"]
    keys = tensors["numpy.keys"].numpy().astype(np.uint32)
    np.random.set_state((kind, keys, pos, has_gauss, cached))
    python_version, python_state, python_gauss = meta["python"]
    random.setstate((python_version, tuple(python_state), python_gauss))


def optimizer_state_split(optimizer: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    """Optimizer state_dict as (tensors keyed 'optimizer.<param>.<name>', JSON-able rest)."""
    state_dict = optimizer.state_dict()
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, dict] = {}
    for param_id, param_state in state_dict["state"].items():
        for name, value in param_state.items():
            if torch.is_tensor(value):
                tensors[f"optimizer.{param_id}.{name}"] = value.detach().cpu().contiguous()
            else:
                scalars.setdefault(str(param_id), {})[name] = value
    return tensors, {"param_groups": state_dict["param_groups"], "scalars": scalars}


def optimizer_state_join(tensors: dict[str, torch.Tensor], meta: dict) -> dict:
    state: dict[int, dict] = {}
    for key, value in tensors.items():
        if key.startswith("optimizer."):
            _, param_id, name = key.split(".", 2)
            state.setdefault(int(param_id), {})[name] = value
    for param_id, values in meta["scalars"].items():
        state.setdefault(int(param_id), {}).update(values)
    groups = []
    for group in meta["param_groups"]:
        group = dict(group)
        if isinstance(group.get("betas"), list):
            group["betas"] = tuple(group["betas"])
        groups.append(group)
    return {"state": state, "param_groups": groups}


def save_checkpoint(
    out_dir: Path,
    save_model: Callable[[Path], None],
    optimizer: torch.optim.Optimizer,
    rng_per_rank: list[tuple[dict, dict]],
    state: dict,
) -> None:
    """Write a checkpoint into out_dir, replacing the previous one file by file.

    ``save_model(folder)`` writes model.safetensors + config.json (latent_gym.lam.save);
    ``state`` is the JSON-able trainer state (step, train_config, history, ...).
    """
    out_dir = Path(out_dir)
    staging = out_dir / _STAGING
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    save_model(staging)
    if not (staging / MODEL_WEIGHTS).is_file():
        raise CheckpointError(f"the model saver wrote no {MODEL_WEIGHTS} into {staging}")
    tensors, optimizer_meta = optimizer_state_split(optimizer)
    rng_meta = []
    for rank, (rng_tensors, meta) in enumerate(rng_per_rank):
        tensors.update({f"rng.{rank}.{k}": v.cpu().contiguous() for k, v in rng_tensors.items()})
        rng_meta.append(meta)
    save_file(tensors, str(staging / STATE_TENSORS))
    payload = dict(
        state,
        format_version=FORMAT_VERSION,
        optimizer=optimizer_meta,
        rng=rng_meta,
        sha256={name: file_sha256(staging / name) for name in (MODEL_WEIGHTS, STATE_TENSORS)},
    )
    (staging / STATE_JSON).write_text(json.dumps(payload, indent=1))
    # The JSON goes last: until it is replaced, the old JSON's checksums reject the new files.
    names = sorted(p.name for p in staging.iterdir() if p.name != STATE_JSON) + [STATE_JSON]
    for name in names:
        os.replace(staging / name, out_dir / name)
    staging.rmdir()


def write_metrics_history(path: Path, history: list[dict]) -> None:
    """Replace the JSON-lines metrics file ``path`` with ``history`` in one atomic write.

    A resumed run drops the records logged after its checkpoint, so the file matches the history.
    """
    from latent_gym.atomic_files import write_files_together

    lines = "".join(json.dumps(record) + "\n" for record in history)
    write_files_together({Path(path): lambda target: target.write_text(lines)})


def has_checkpoint(out_dir: Path) -> bool:
    return (Path(out_dir) / STATE_JSON).is_file()


def read_state_json(out_dir: Path) -> dict:
    """The trainer state JSON of out_dir, after checking it parses and has this format version.

    The files it lists are not read (nor their SHA-256 checked): see :func:`read_checkpoint`.
    """
    out_dir = Path(out_dir)
    json_path = out_dir / STATE_JSON
    if not json_path.is_file():
        raise CheckpointError(f"no checkpoint to resume in {out_dir}: {STATE_JSON} is missing")
    try:
        state = json.loads(json_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise CheckpointError(f"corrupt checkpoint: {json_path} is not valid JSON ({error})") from None
    if not isinstance(state, dict) or state.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"corrupt checkpoint: {json_path} has format_version "
            f"{state.get('format_version') if isinstance(state, dict) else None!r}, "
            f"expected {FORMAT_VERSION}"
        )
    return state


def read_checkpoint(out_dir: Path) -> tuple[dict, dict[str, torch.Tensor]]:
    """(trainer state JSON, trainer state tensors) after checking both files' integrity."""
    out_dir = Path(out_dir)
    json_path = out_dir / STATE_JSON
    state = read_state_json(out_dir)
    for name, expected in state.get("sha256", {}).items():
        path = out_dir / name
        if not path.is_file():
            raise CheckpointError(f"corrupt checkpoint: {path} is missing")
        if file_sha256(path) != expected:
            raise CheckpointError(
                f"corrupt checkpoint: {path} does not match the SHA-256 recorded in {json_path} "
                "(truncated, edited, or left over from another run)"
            )
    try:
        tensors = load_file(str(out_dir / STATE_TENSORS))
    except (SafetensorError, OSError) as error:
        raise CheckpointError(f"corrupt checkpoint: cannot read {out_dir / STATE_TENSORS}: {error}") from None
    return state, tensors


def rng_state_of_rank(state: dict, tensors: dict[str, torch.Tensor], rank: int):
    """The (tensors, meta) RNG state rank saved, or None when the checkpoint has no such rank."""
    if rank >= len(state["rng"]):
        return None
    prefix = f"rng.{rank}."
    return ({k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}, state["rng"][rank])
