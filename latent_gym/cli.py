"""The ``latent-gym`` command line: one subcommand per module in ``latent_gym.commands``.

Every command (and every example script) gets its flags the same way: :func:`parse` hands its
typed config dataclass to ``tyro``, which makes one flag per field, takes the defaults from the
dataclass and the help text from the field docstrings. A command module holds

- ``Config``: the config dataclass (a library config, or one nesting library configs);
- ``run(config) -> int``: the library call and what it prints (library code never calls it);
- optionally ``FLAGS`` (see :func:`parse`) and ``parse(argv, prog)`` where the defaults depend
  on what is on disk (``train-lam --resume``).

Errors exit one way everywhere: a parse error (tyro's message) or a bad value (a config's
validation, or one of :func:`known_errors` raised by the command) exits with status 2, a bad
value as one line ``latent-gym <command>: error: <what is wrong>``. A stop signal (SIGINT,
SIGTERM) ends any command with one line and status 128 + its number (:mod:`latent_gym.stops`).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import sys
from collections.abc import Sequence
from contextvars import ContextVar
from typing import Annotated, Any, TypeVar

import tyro
from tyro.constructors import ConstructorRegistry, StructConstructorSpec

# subcommand -> (module under latent_gym.commands, one-line help); modules import lazily so
# `latent-gym --help` stays fast and one broken optional piece does not break the others.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "run the whole pipeline on an embedded default (the README's main job)"),
    "collect": ("collect", "record episodes of an env as a lossless Minari dataset"),
    "merge": ("merge", "join collection shards into one dataset"),
    "import": ("import_dataset", "a LeRobotDataset or robomimic / LIBERO HDF5 file as a recording"),
    "export": ("export_dataset", "a recording or an annotated set as a LeRobotDataset v3.0 folder"),
    "train-lam": ("train_lam", "train a latent action model on a frame-pair dataset"),
    "score": ("score", "proxy metrics of one or several LAM checkpoints on a dataset"),
    "fit-decoder": ("fit_decoder", "fit a latent-to-physical action decoder"),
    "eval-policy": ("eval_policy", "closed-loop success of a learned policy on the fixed evaluation seeds"),
    "eval-merge": ("eval_merge", "pool the folders of an eval-policy --shard run into one eval_info.json"),
    "annotate": ("annotate", "label action-free episodes with a LAM's latent actions (Stage II)"),
    "train-policy": ("train_policy", "train a policy with an integration strategy (Stages II/III)"),
    "study": ("study", "the paper's design study: run a spec (cached, resumable, local or Ray), status, report"),
}

ConfigT = TypeVar("ConfigT")
Flags = dict[type, dict[str, Any]]
"""Per config class, per field: a tyro marker for that field's flag (``tyro.conf.arg(aliases=...)``,
``tyro.conf.Suppress``, a ``PrimitiveConstructorSpec``), for config classes owned elsewhere."""


class ConfigError(Exception):
    """A config dataclass rejected a parsed value (its ``__post_init__`` raised ValueError).

    Not a ValueError, so tyro lets it through instead of drawing its own box.
    """


_flags: ContextVar[Flags] = ContextVar("latent_gym_flags")  # no default: a mutable one would be shared; read with get({})
_delegating: ContextVar[bool] = ContextVar("latent_gym_delegating", default=False)
_registry = ConstructorRegistry()
_MISSING = (tyro.constructors.MISSING, tyro.constructors.MISSING_NONPROP)


@_registry.struct_rule
def _dataclass_flags(info) -> StructConstructorSpec | None:
    """tyro's own dataclass rule, with the ``FLAGS`` markers added and validation errors escaping."""
    if _delegating.get() or not dataclasses.is_dataclass(info.type):
        return None
    token = _delegating.set(True)
    try:
        spec = ConstructorRegistry.get_struct_spec(info)
    finally:
        _delegating.reset(token)
    if not isinstance(spec, StructConstructorSpec):
        return spec
    markers = _flags.get({}).get(info.type, {})
    factories = {
        field.name: field.default_factory
        for field in dataclasses.fields(info.type)
        if field.default_factory is not dataclasses.MISSING
    }
    fields = tuple(
        _marked(field, markers[field.name], factories.get(field.name)) if field.name in markers else field
        for field in spec.fields
    )

    @functools.wraps(spec.instantiate)  # keeps the class docstring as the help description
    def instantiate(*args, **kwargs):
        try:
            return spec.instantiate(*args, **kwargs)
        except ValueError as error:
            raise ConfigError(str(error)) from error

    return StructConstructorSpec(instantiate=instantiate, fields=fields)


def _marked(field, marker, default_factory):
    # tyro reads `field(default_factory=SomeDataclass)` as "no default"; once the field is a
    # single flag (a constructor marker) that factory is its default.
    default = default_factory() if default_factory is not None and any(field.default is m for m in _MISSING) else field.default
    return dataclasses.replace(field, type=Annotated[field.type, marker], default=default)


def parse(
    config_type: type[ConfigT], argv: Sequence[str], prog: str, default: ConfigT | None = None, flags: Flags | None = None
) -> ConfigT:
    """``argv`` parsed by tyro into ``config_type`` (defaults from ``default`` where given).

    ``flags`` adds markers to fields of config classes this command does not own, for example
    ``{CollectConfig: {"env_id": tyro.conf.arg(aliases=("--env",))}}``. A parse error or
    ``--help`` raises SystemExit (2 or 0); a value the config rejects raises :class:`ConfigError`.
    """
    token = _flags.set(flags or {})
    try:
        return tyro.cli(config_type, args=list(argv), prog=prog, default=default, registry=_registry)
    finally:
        _flags.reset(token)


def parse_script_args(config_type: type[ConfigT], argv: Sequence[str] | None = None, flags: Flags | None = None) -> ConfigT:
    """:func:`parse` for a script (``examples/*.py``): a rejected value exits 2 with one line."""
    prog = sys.argv[0].rsplit("/", 1)[-1]
    try:
        return parse(config_type, sys.argv[1:] if argv is None else argv, prog, flags=flags)
    except ConfigError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None


def known_errors() -> tuple[type[BaseException], ...]:
    """Errors that mean bad input or a bad environment, not a bug: one line and exit 2, no traceback.

    ValueError covers bad values, corrupt JSON/metadata and mismatched shapes; OSError missing,
    existing or unwritable paths; ImportError a module an env id or option needs; ConfigError
    a value a config dataclass rejected while the flags were parsed.
    """
    import gymnasium as gym

    from latent_gym.training.trainer_state import CheckpointError

    return ConfigError, ValueError, OSError, ImportError, gym.error.Error, CheckpointError


def usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = [f"  {name:<{width}}  {help_text}" for name, (_, help_text) in SUBCOMMANDS.items()]
    return "\n".join(
        [
            "usage: latent-gym COMMAND [OPTIONS]   (latent-gym COMMAND --help for its flags)",
            "",
            "Latent action models in Gymnasium loops: record, train, fit, score.",
            "",
            "commands:",
            *lines,
        ]
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(), file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in SUBCOMMANDS:
        print(f"{usage()}\n\nlatent-gym: error: unknown command {command!r}", file=sys.stderr)
        return 2
    from latent_gym.stops import run_until_stopped

    module = importlib.import_module(f"latent_gym.commands.{SUBCOMMANDS[command][0]}")
    prog = f"latent-gym {command}"
    return run_until_stopped(prog, lambda: _run_command(module, rest, prog))


def _run_command(module, rest: list[str], prog: str) -> int:
    try:
        if hasattr(module, "parse"):
            config = module.parse(rest, prog)
        else:
            config = parse(module.Config, rest, prog, flags=getattr(module, "FLAGS", None))
        return int(module.run(config) or 0)
    except SystemExit as exit_:  # tyro: --help (0) or a parse error it has printed (2)
        return exit_.code if isinstance(exit_.code, int) else 2
    except known_errors() as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
