"""Stage II of the paper: label action-free episodes with a frozen LAM's inverse dynamics model.

Every transition (o_t, o_t+1) of an action-free recording (``latent-gym collect --strip-actions``)
gets its latent action z_t = IDM(o_t, o_t+1); with the episode's language instruction l these
are the (o_t, z_t, l) triplets a policy's latent head learns from. On disk (``OUT``)::

    OUT/
      annotation.json                {"format": "latent_gym.annotation", "version": 1,
                                      "source": absolute path of the recording,
                                      "lam": {"path", "config_hash", "weights_sha256",
                                              "latent_dim", "paradigm", "regularizer"},
                                      "episodes": how many episodes the recording holds}
      latents/<episode folder>.npy   float32 (T, d_z): z_t for t = 0..T-1 of that episode

``annotation.json`` is written before the first episode and every ``.npy`` as soon as its
episode is labelled (a temporary file renamed into place), so an interrupted run keeps the
finished episodes and ``resume`` labels only the others, after checking that the recording and
the LAM (its config and weights hashes) are the ones the folder was made with. The frames stay
in the recording: :func:`load_annotated_episodes` joins them with the latents again.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from latent_gym.atomic_files import undo_new_output, write_files_together
from latent_gym.config_checks import check_int, is_int
from latent_gym.data.action_labels import require_action_free
from latent_gym.data.minari_io import EpisodeSource, episode_sources, read_episodes, recorded_episode_dirs

ANNOTATION_FILE = "annotation.json"
LATENTS_DIR = "latents"
ANNOTATION_FORMAT = "latent_gym.annotation"
ANNOTATION_VERSION = 1
_LAM_IDENTITY = ("config_hash", "weights_sha256")
"""What must agree for a resumed annotation to continue with the same LAM (its path may move)."""


@dataclass(frozen=True)
class AnnotateConfig:
    """Label the episodes of an action-free recording with a LAM's latent actions (Stage II)."""

    lam: str
    """LAM checkpoint folder (``latent-gym train-lam --out``: config.json + model.safetensors)."""
    data: str
    """Action-free recording to label (``latent-gym collect --strip-actions --out``)."""
    out: str
    """Annotation folder to write: annotation.json and latents/<episode>.npy."""
    batch_size: int = 256
    """Frame pairs per IDM call."""
    resume: bool = False
    """Continue an interrupted annotation at ``out``, skipping the episodes already labelled."""
    show_progress: bool = True
    """Show a tqdm progress bar over the episodes."""
    device: str = "cpu"
    """torch device the LAM runs on (``cpu``, ``cuda``, ``cuda:1``, ...)."""

    def __post_init__(self) -> None:
        for name in ("lam", "data", "out"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ValueError(f"{name} must be a non-empty path, got {value!r}")
        check_int("batch_size", self.batch_size)
        if not isinstance(self.device, str) or not self.device:
            raise ValueError(f"device must name a torch device (e.g. 'cpu' or 'cuda'), got {self.device!r}")


@dataclass(frozen=True)
class AnnotateResult:
    """What one :func:`annotate` run did."""

    labelled: int
    """Episodes labelled by this run."""
    skipped: int
    """Episodes already labelled in ``out`` (resume)."""


@dataclass(frozen=True)
class AnnotatedEpisode:
    """One action-free episode with its latent actions: the (o_t, z_t, l) triplets of Stage II."""

    pixels: np.ndarray
    """(T+1, H, W, 3) uint8 frames o_0..o_T."""
    latents: np.ndarray
    """(T, d_z) float32 latent actions z_t = IDM(o_t, o_t+1)."""
    instruction: str
    """The episode's language instruction l ('' where the env has none)."""
    task_id: str
    """Task the episode comes from."""
    seed: int | None
    """Reset seed of the episode, where it was seeded."""
    state: np.ndarray | None = None
    """(T+1, d_s) state vectors, where the recording has them (``collect --record-state``)."""


def lam_fingerprint(directory: str | os.PathLike) -> dict[str, Any]:
    """What identifies a LAM checkpoint in ``annotation.json``: its absolute path, the sha256 of
    its config.json "config" dict (``json.dumps(sort_keys=True)``) and of model.safetensors, and
    its latent_dim, paradigm and regularizer."""
    from latent_gym.checkpoints import CONFIG_FILE, WEIGHTS_FILE, file_sha256
    from latent_gym.lam import read_checkpoint_info

    directory = Path(directory)
    read_checkpoint_info(directory)  # a clear error for a folder that is not a LAM checkpoint
    config = json.loads((directory / CONFIG_FILE).read_text())["config"]
    weights = directory / WEIGHTS_FILE
    if not weights.is_file():
        raise FileNotFoundError(f"LAM checkpoint {str(directory)!r} has no {WEIGHTS_FILE}")
    return {
        "path": str(directory.resolve()),
        "config_hash": hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest(),
        "weights_sha256": file_sha256(weights),
        "latent_dim": config.get("latent_dim"),
        "paradigm": config.get("paradigm"),
        "regularizer": config.get("regularizer"),
    }


def latents_path(out: str | os.PathLike, source: EpisodeSource) -> Path:
    """Where the latents of the episode ``source`` live in the annotation folder ``out``."""
    return Path(out) / LATENTS_DIR / f"{source.path.name}.npy"


def annotate_command(data: Any = "RECORDING", lam: Any = "LAM", out: Any = "NEW_FOLDER", resume: bool = False) -> str:
    """The ``latent-gym annotate`` command line an error message suggests (paths quoted for a shell;
    the upper-case defaults are placeholders for what the message cannot know)."""
    argv = ["latent-gym", "annotate", "--data", os.fspath(data), "--lam", os.fspath(lam), "--out", os.fspath(out)]
    return shlex.join([*argv, "--resume"] if resume else argv)


def read_annotation(path: str | os.PathLike, lam: str | os.PathLike | None = None) -> dict[str, Any]:
    """The parsed and validated ``annotation.json`` of the annotation folder ``path``.

    ``lam``, where the caller knows the LAM, goes into the command a missing annotation's error suggests.
    """
    file = Path(path) / ANNOTATION_FILE
    if not file.is_file():
        folder, lam = Path(path), "LAM" if lam is None else lam
        if recorded_episode_dirs(folder):  # annotate refuses a non-empty --out: the latents go to a new folder
            advice = f"it is a recording: label it with `{annotate_command(folder, lam)}` and pass that folder"
        elif folder.is_dir() and any(folder.iterdir()):
            advice = f"write one with `{annotate_command(lam=lam)}` and pass that folder"
        else:
            advice = f"write one with `{annotate_command(lam=lam, out=folder)}`"
        raise FileNotFoundError(f"no annotation at {os.fspath(path)}: {file} not found; {advice}")
    try:
        document = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{file} is not valid JSON: {error}") from None
    if not isinstance(document, dict) or document.get("format") != ANNOTATION_FORMAT:
        found = document.get("format") if isinstance(document, dict) else None
        raise ValueError(f"{file} is not a latent_gym annotation (format {found!r}, expected {ANNOTATION_FORMAT!r})")
    if document.get("version") != ANNOTATION_VERSION:
        raise ValueError(
            f"{file} has annotation version {document.get('version')!r}; this latent_gym reads version {ANNOTATION_VERSION}"
        )
    lam = document.get("lam")
    problems = [key for key in ("source", "episodes") if key not in document]
    if not isinstance(lam, dict):
        problems.append("lam")
    else:
        problems += [f"lam.{key}" for key in ("path", *_LAM_IDENTITY, "latent_dim") if key not in lam]
    if problems:
        raise ValueError(f"{file} lacks {', '.join(problems)}; annotate the recording again into a new folder")
    if not is_int(lam["latent_dim"], 1):
        raise ValueError(f"{file} has lam.latent_dim {lam['latent_dim']!r}; expected a positive integer")
    return document


def _check_output(out: Path, header: dict, resume: bool) -> bool:
    """Raise if ``out`` cannot take this run (writes nothing); whether it continues an annotation."""
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} is a file; name a folder")
    if not out.exists() or not any(out.iterdir()):
        return False
    if not resume:
        raise FileExistsError(
            f"--out {out} exists and is not empty; pass --resume to continue an annotation or choose a new folder"
        )
    if not (out / ANNOTATION_FILE).is_file():
        raise FileExistsError(
            f"--out {out} holds no {ANNOTATION_FILE}, so it is not an annotation to resume; choose a new folder"
        )
    previous = read_annotation(out)
    differences = [] if previous["source"] == header["source"] else [f"source: {previous['source']!r} vs {header['source']!r}"]
    differences += [
        f"LAM {key}: {previous['lam'].get(key)!r} vs {header['lam'][key]!r}"
        for key in _LAM_IDENTITY
        if previous["lam"].get(key) != header["lam"][key]
    ]
    if differences:
        raise ValueError(f"cannot resume {out}: it was annotated from other inputs ({'; '.join(differences)})")
    return True


def _write_header(out: Path, header: dict) -> None:
    text = json.dumps(header, indent=2) + "\n"
    write_files_together({out / ANNOTATION_FILE: lambda path: path.write_text(text)})


def _write_latents(path: Path, latents: np.ndarray) -> None:
    def save(temporary: Path) -> None:
        with open(temporary, "wb") as file:  # a file object: np.save would add ".npy" to a name
            np.save(file, latents)

    write_files_together({path: save})


def annotate(config: AnnotateConfig) -> AnnotateResult:
    """Label every episode of the action-free recording ``config.data`` with the IDM of the LAM at
    ``config.lam``, into ``config.out`` (layout in the module docstring).

    Everything that can be checked (the paths, that the recording is action-free and one of
    ours, ``out``, the LAM) is checked before anything is written; a run that fails before its
    first episode is labelled leaves ``out`` as it found it.
    """
    from tqdm import tqdm

    from latent_gym.lam import load
    from latent_gym.scoring import score_transitions

    for flag, path in (("--lam", config.lam), ("--data", config.data)):
        if not Path(path).exists():
            raise FileNotFoundError(f"{flag} {path!r} does not exist")
    data, out = Path(config.data), Path(config.out)
    require_action_free(data, "--data")  # plain Minari datasets count as labelled: only our recordings pass
    sources = episode_sources(data)
    header = {
        "format": ANNOTATION_FORMAT,
        "version": ANNOTATION_VERSION,
        "source": str(data.resolve()),
        "lam": lam_fingerprint(config.lam),
        "episodes": len(sources),
    }
    resuming = _check_output(out, header, config.resume)
    lam = load(config.lam, device=config.device)
    todo = [source for source in sources if not (resuming and latents_path(out, source).is_file())]
    existed = out.exists()
    labelled = 0
    try:
        _write_header(out, header)
        (out / LATENTS_DIR).mkdir(exist_ok=True)
        with tqdm(
            total=len(sources), initial=len(sources) - len(todo), desc="annotate", unit="episode",
            disable=not config.show_progress,
        ) as bar:  # fmt: skip
            for source, episode in read_episodes(todo):
                pixels = episode["pixels"]
                latents = score_transitions(lam, pixels[:-1], pixels[1:], predict=False, batch_size=config.batch_size).latents
                _write_latents(latents_path(out, source), latents)
                labelled += 1
                bar.update(1)
    except BaseException:
        if not resuming and labelled == 0:
            undo_new_output(out, existed)
        raise
    return AnnotateResult(labelled=labelled, skipped=len(sources) - len(todo))


def load_annotated_episodes(path: str | os.PathLike) -> list[AnnotatedEpisode]:
    """Every episode of the annotation folder ``path`` (frames from its source recording, latents
    from ``latents/``), in the recording's order. Never returns actions: the videos have none.

    Raises FileNotFoundError where the annotation or its recording is missing, ValueError where an
    episode's latents are missing or do not match its length (the message says how to label them again).
    """
    document = read_annotation(path)
    source_path = Path(document["source"])
    if not source_path.exists():
        raise FileNotFoundError(f"the recording {source_path} that {Path(path) / ANNOTATION_FILE} annotates does not exist")
    sources = episode_sources(source_path)
    latent_dim = document["lam"]["latent_dim"]
    resume = annotate_command(source_path, document["lam"]["path"], path, resume=True)  # labels only what is missing
    episodes = []
    for source in sources:
        file = latents_path(path, source)
        if not file.is_file():
            raise ValueError(f"episode {source.path.name} of {source_path} has no latents ({file} is missing); run `{resume}`")
    for source, arrays in read_episodes(sources):
        file = latents_path(path, source)
        try:
            latents = np.load(file, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise ValueError(f"cannot read the latents {file}: {error}; delete it and run `{resume}`") from None
        steps = len(arrays["pixels"]) - 1
        if latents.shape != (steps, latent_dim) or latents.dtype != np.float32:
            raise ValueError(
                f"episode {source.path.name} has {steps} transitions but its latents {file} are {latents.dtype} {latents.shape}, "
                f"expected float32 {(steps, latent_dim)}; delete that file and run `{resume}`"
            )
        record = source.record or {}
        episodes.append(
            AnnotatedEpisode(
                pixels=arrays["pixels"],
                latents=latents,
                instruction=str(record.get("instruction", "")),
                task_id=str(record.get("task_id", "")),
                seed=source.seed,
                state=arrays.get("state"),
            )
        )
    return episodes
