"""The ``latent-gym`` command line: one subcommand per module in ``latent_gym.commands``."""

from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module under latent_gym.commands, one-line help); modules import lazily so
# `latent-gym --help` stays fast and one broken optional piece does not break the others.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "run the whole pipeline on an embedded default (the README's main job)"),
    "collect": ("collect", "record episodes of an env as a lossless Minari dataset"),
    "merge": ("merge", "join collection shards into one dataset"),
    "train-lam": ("train_lam", "train a latent action model on a frame-pair dataset"),
    "score": ("score", "proxy metrics of one or several LAM checkpoints on a dataset"),
    "fit-decoder": ("fit_decoder", "fit a latent-to-physical action decoder"),
}


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    parser = argparse.ArgumentParser(prog="latent-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parsers = {}
    for name, (_, help_text) in SUBCOMMANDS.items():
        parsers[name] = sub.add_parser(name, help=help_text, description=help_text)
    return parser, parsers


def known_errors() -> tuple[type[BaseException], ...]:
    """Errors that mean bad input or a bad environment, not a bug: one line and exit 2, no traceback.

    ValueError covers bad values, corrupt JSON/metadata and mismatched shapes; OSError missing,
    existing or unwritable paths; ImportError a module an env id or option needs.
    """
    import gymnasium as gym

    from latent_gym.training.checkpointing import CheckpointError

    return ValueError, OSError, ImportError, gym.error.Error, CheckpointError


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser, parsers = build_parser()
    command = next((arg for arg in argv if not arg.startswith("-")), None)
    if command not in SUBCOMMANDS:
        parser.parse_args(argv)
        parser.print_help()
        return 2
    module = importlib.import_module(f"latent_gym.commands.{SUBCOMMANDS[command][0]}")
    module.add_arguments(parsers[command])
    args = parser.parse_args(argv)
    try:
        return int(module.run(args) or 0)
    except known_errors() as error:
        print(f"latent-gym {command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
