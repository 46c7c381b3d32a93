"""``latent_gym.load(path)``: any latent_gym checkpoint, rebuilt as the model its ``config.json`` names.

Every model saves the same shape (:mod:`latent_gym.checkpoints`), and its ``"format"`` says which
class reads it back: ``latent_gym.lam`` (a latent action model), ``latent_gym.decoder`` (a
latent-to-action decoder), ``latent_gym.latent_basis`` (the box an agent acts in through a decoder,
:mod:`latent_gym.decoders.basis`) or ``latent_gym.policy`` (a policy). ``latent_gym.lam.load``,
``latent_gym.decoders.load_decoder`` and ``latent_gym.policies.load_policy`` load one kind each.
"""

from __future__ import annotations

from pathlib import Path

from latent_gym.checkpoints import read_config_document


def _model_classes() -> dict[str, type]:
    """``checkpoint_format`` -> the class that loads it (each class names its own format)."""
    from latent_gym.decoders.basis import LatentBasis
    from latent_gym.decoders.modeling import LatentActionDecoder
    from latent_gym.lam.model import LatentActionModelModule
    from latent_gym.policies.modeling import Policy

    return {cls.checkpoint_format: cls for cls in (LatentActionModelModule, LatentActionDecoder, LatentBasis, Policy)}


def checkpoint_format(directory: str | Path) -> str:
    """The ``"format"`` of the checkpoint in ``directory`` (``latent_gym.lam``, ``latent_gym.decoder``,
    ``latent_gym.latent_basis`` or ``latent_gym.policy``), checked to be one latent_gym can load."""
    classes = _model_classes()
    hint = "".join(dict.fromkeys(cls.missing_checkpoint_hint(Path(directory)) for cls in classes.values()))
    document = read_config_document(directory, hint)
    found = document.get("format") if isinstance(document, dict) else None
    if found not in classes:
        raise ValueError(
            f"{Path(directory) / 'config.json'} is not a latent_gym checkpoint (format {found!r}; "
            f"latent_gym.load reads {', '.join(classes)})"
        )
    return found


def load(directory: str | Path, device: str = "cpu"):
    """The model saved in ``directory``, in eval mode on ``device``: a LAM, a decoder, a latent basis or a policy,
    whichever its config.json names (``checkpoint_extra`` holds what it was saved with)."""
    return _model_classes()[checkpoint_format(directory)].load(directory, device)
