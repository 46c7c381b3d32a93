"""Training samples of a policy, held in memory at the policy's image size.

- :func:`load_video_samples`: an annotated action-free set (``latent-gym annotate``): (o_t, z_t, l).
  It never reads actions; the annotation's source recording must be action-free.
- :func:`load_demo_samples`: an action-labelled recording: (o_t, a_t:t+k, l), chunks past an
  episode's end padded with its last action and masked out of L_act.
- :func:`load_frame_samples`: an action-free recording: (o_t, o_t+1 at a low resolution, l), the
  video-pretraining control's samples (no LAM, no latent actions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from latent_gym.frames import frames_to_tensor, resize_frames


@dataclass
class Samples:
    """Frames o_t with their instruction, plus what a loss needs (latents or action chunks)."""

    frames: torch.Tensor
    """uint8 (N, S, S, 3) at the policy's image size."""
    instruction_ids: torch.Tensor
    """long (N,): index into ``instructions``."""
    instructions: list[str]
    latents: torch.Tensor | None = None
    """float (N, d_z) in the LAM's units (video samples)."""
    codes: torch.Tensor | None = None
    """long (N,): nearest VQ code of each latent (video samples of a VQ LAM)."""
    actions: torch.Tensor | None = None
    """float (N, chunk, d_a) (demo samples)."""
    mask: torch.Tensor | None = None
    """float (N, chunk): 1 where the chunk step exists in the demo."""
    states: torch.Tensor | None = None
    """float (N, d_s) state vectors (with ``proprio``)."""
    next_frames: torch.Tensor | None = None
    """uint8 (N, F, F, 3): o_t+1 at the ``frame`` head's size (frame samples)."""
    task_ids: tuple[str, ...] = ()
    """Tasks the samples come from."""
    data_image_size: int = 0
    """Side of the recorded frames."""

    def __len__(self) -> int:
        return len(self.frames)


def _instruction_table(texts: list[str]) -> tuple[list[str], dict[str, int]]:
    instructions = sorted(set(texts))
    return instructions, {text: i for i, text in enumerate(instructions)}


def _states(episodes: list, proprio: bool, what: str, path) -> torch.Tensor | None:
    """The state s_t of every step (T of each episode's T+1), when the policy reads proprioception."""
    if not proprio:
        return None
    missing = [i for i, state in enumerate(episodes) if state is None]
    if missing:
        advice = "`latent-gym collect --env ENV_ID --episodes N --record-state --out NEW_FOLDER`"
        if what == "--videos":  # an annotation: its recording is action-free, and a new one needs labelling again
            from latent_gym.data.annotation import annotate_command

            advice = advice.replace(" --out", " --strip-actions --out")
            advice += f", then label it with `{annotate_command('NEW_FOLDER', out='NEW_ANNOTATION')}`"
        raise ValueError(f"{what} {path} has no state vectors (episode {missing[0]}): record it again with {advice}")
    return torch.from_numpy(np.concatenate([state[:-1] for state in episodes]).astype(np.float32))


def load_video_samples(path, image_size: int, lam=None, proprio: bool = False) -> Samples:
    """(o_t, z_t, l) of every annotated step; ``lam`` (a loaded VQ LAM) adds code indices,
    ``proprio`` the state vectors."""
    from latent_gym.data.annotation import load_annotated_episodes

    episodes = load_annotated_episodes(path)
    if not episodes:
        raise ValueError(f"--videos {path} holds no annotated episodes")
    instructions, index = _instruction_table([episode.instruction for episode in episodes])
    frames = np.concatenate([resize_frames(e.pixels[:-1], image_size) for e in episodes])
    latents = torch.from_numpy(np.concatenate([e.latents for e in episodes]).astype(np.float32))
    ids = np.concatenate([np.full(len(e.latents), index[e.instruction]) for e in episodes])
    codes = None
    regularizer = getattr(lam, "regularizer", None)
    if regularizer is not None and hasattr(regularizer, "nearest_codes"):
        codes = regularizer.nearest_codes(latents).long()
    return Samples(
        frames=torch.from_numpy(frames),
        instruction_ids=torch.from_numpy(ids).long(),
        instructions=instructions,
        latents=latents,
        codes=codes,
        states=_states([e.state for e in episodes], proprio, "--videos", path),
        task_ids=tuple(sorted({e.task_id for e in episodes})),
        data_image_size=int(episodes[0].pixels.shape[1]),
    )


def action_chunks(actions: np.ndarray, chunk_size: int) -> tuple[np.ndarray, np.ndarray]:
    """For each step t of an episode's actions (T, d_a): a[t:t+k] (T, k, d_a), padded with the
    last action, and the mask (T, k) of the steps that exist."""
    steps = len(actions)
    index = np.arange(steps)[:, None] + np.arange(chunk_size)[None, :]
    mask = (index < steps).astype(np.float32)
    return actions[np.minimum(index, steps - 1)], mask


def _recording(path, what: str, check) -> list[dict]:
    """The episodes of a recording after ``check(path, what)`` (its labels); a named error if it has none."""
    from latent_gym.data.episodes import load_episodes

    check(path, what)
    episodes = load_episodes(path)
    if not episodes:
        raise ValueError(f"{what} {path} holds no episodes")
    return episodes


def _observed(episodes: list[dict], image_size: int, proprio: bool, what: str, path) -> dict:
    """The fields every sample of a recording has: o_t (all frames but each episode's last) at
    ``image_size``, its instruction, s_t with ``proprio``, the tasks and the recorded frame side."""
    texts = [episode.get("instruction", "") for episode in episodes]
    instructions, index = _instruction_table(texts)
    pixels = [episode["pixels"] for episode in episodes]
    return dict(
        frames=torch.from_numpy(np.concatenate([resize_frames(p[:-1], image_size) for p in pixels])),
        instruction_ids=torch.from_numpy(np.concatenate([np.full(len(p) - 1, index[t]) for p, t in zip(pixels, texts)])).long(),
        instructions=instructions,
        states=_states([episode.get("state") for episode in episodes], proprio, what, path),
        task_ids=tuple(sorted({episode["task_id"] for episode in episodes})),
        data_image_size=int(pixels[0].shape[1]),
    )


def load_demo_samples(path, image_size: int, chunk_size: int, proprio: bool = False) -> Samples:
    """(o_t, a_t:t+k, l) of every step of an action-labelled recording (and s_t with ``proprio``)."""
    from latent_gym.data.action_labels import require_labelled

    episodes = _recording(path, "--demos", require_labelled)
    chunks = [action_chunks(np.asarray(episode["actions"], dtype=np.float32), chunk_size) for episode in episodes]
    return Samples(
        **_observed(episodes, image_size, proprio, "--demos", path),
        actions=torch.from_numpy(np.concatenate([chunk for chunk, _ in chunks])),
        mask=torch.from_numpy(np.concatenate([mask for _, mask in chunks])),
    )


def load_frame_samples(path, image_size: int, frame_size: int, proprio: bool = False) -> Samples:
    """(o_t, o_t+1, l) of every step of an action-free recording, o_t+1 resized to ``frame_size``."""
    from latent_gym.data.action_labels import require_action_free

    episodes = _recording(path, "--videos", require_action_free)
    return Samples(
        **_observed(episodes, image_size, proprio, "--videos", path),
        next_frames=torch.from_numpy(np.concatenate([resize_frames(e["pixels"][1:], frame_size) for e in episodes])),
    )


def random_shift(images: torch.Tensor, pad: int) -> torch.Tensor:
    """Random-shift augmentation (replicate-pad by ``pad`` pixels, crop back at a random offset
    per image) of float images (B, 3, S, S); draws from torch's global generator."""
    if pad <= 0:
        return images
    size = images.shape[-1]
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate")
    offsets = torch.randint(0, 2 * pad + 1, (len(images), 2))
    return torch.stack([padded[i, :, y : y + size, x : x + size] for i, (y, x) in enumerate(offsets.tolist())])


def batch_images(samples: Samples, index: torch.Tensor, shift: int, device) -> torch.Tensor:
    """Float images (B, 3, S, S) of the samples at ``index``, augmented by ``shift``."""
    return random_shift(frames_to_tensor(samples.frames[index], device), shift)
