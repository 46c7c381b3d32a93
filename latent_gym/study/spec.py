"""A study spec: the TOML file ``latent-gym study run`` reads, parsed into typed, validated dataclasses.

A spec names the axes of the design study (paradigm with its delta and flow backend,
regularizer with its strengths, d_z, FDM head, reconstruction reduction, latent normalization,
integration strategy, training seed), one or more grids over them, exclusions, the tasks, and
every stage's budget. See docs/study.md for the format; :func:`load_spec` reads a file or a
preset name, :func:`parse_spec` a parsed TOML document. Errors name the table and key and quote
the bad value.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from latent_gym.config_checks import is_int, is_number
from latent_gym.scoring.proxies import ScoreSettings  # [score]: the library's own settings

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

AXES = (
    "paradigm",
    "regularizer",
    "latent_dim",
    "fdm_head",
    "recon_reduction",
    "normalize_latents",
    "strategy",
    "random_shift",
    "seed",
)
"""The axes a grid crosses, in cell-name order."""
RECOMMENDED = "recommended"
"""A regularizer strength that stands for the regularizer's registered (the paper's) value."""

PARADIGM_LABELS = {
    ("lapo", None, None): "LAPO",
    ("laof", None, None): "LAOF",
    ("como", "dino", None): "CoMo",
    ("cfd_ae", "rgb", None): "dRGB",
    ("cfd_ae", "dino", None): "dDINO",
}
"""Default report labels (the paper's names) of paradigm choices. A flow-delta choice is named
after the flow method it really runs (``COMPONENT_LABELS``: "DIS flow", "Farneback flow", "RAFT",
"SEA-RAFT"), never after one it does not run (see :data:`FLOW_METHOD_LABELS`)."""
FLOW_METHOD_LABELS = {"RAFT": "raft", "SEA-RAFT": "sea_raft"}
"""Labels that name a flow method: a choice may carry one only when its flow backend runs it."""

_SECTIONS = (
    "name",
    "description",
    "tasks",
    "data",
    "axes",
    "grids",
    "exclude",
    "collect",
    "lam",
    "lam_training",
    "score",
    "policy",
    "pretrain",
    "final",
    "eval",
    "resources",
)
STAGE_KINDS = ("collect", "dataset", "external", "lam", "score", "annotate", "pretrain", "policy", "eval", "decoder", "loop_score", "bc_demos", "ppo", "rl_throughput")  # fmt: skip
"""Stage kinds, in pipeline order (``[resources.<kind>]`` tables name them)."""


class SpecError(ValueError):
    """A spec that cannot be run: the message names the table and key and quotes the value."""


def _fail(where: str, message: str) -> None:
    raise SpecError(f"{where}: {message}")


def _table(document: dict, name: str) -> dict:
    value = document.get(name, {})
    if not isinstance(value, dict):
        _fail(f"[{name}]", f"must be a table, got {value!r}")
    return value


def _as_list(where: str, value: Any) -> list:
    values = value if isinstance(value, list) else [value]
    if not values:
        _fail(where, "must list at least one value, got []")
    return values


# --------------------------------------------------------------------------------- axis values
@dataclass(frozen=True)
class ParadigmChoice:
    """One value of the paradigm axis: a paradigm with its delta and flow backend.

    Written in a spec as ``"lapo"``, ``"como"`` (its default delta), ``"como+rgb"``,
    ``"cfd_ae+rgb"``, ``"cfd_ae+dino"``, ``"cfd_ae+flow@farneback"`` (``+delta``, ``@flow
    backend``), or as a table ``{paradigm = "cfd_ae", delta = "flow", flow_backend = "farneback", label = "Farneback flow"}``.
    """

    paradigm: str
    delta: str | None = None
    """The delta, resolved to the paradigm's default (None where the IDM reads both frames)."""
    flow_backend: str | None = None
    """Set where the choice computes optical flow (laof, the flow delta); None otherwise."""
    label: str = ""
    """Name in the report; the paper's name by default (:data:`PARADIGM_LABELS`)."""

    @property
    def text(self) -> str:
        """The spec shorthand of this choice (``cfd_ae+flow@dis``)."""
        delta = f"+{self.delta}" if self.delta is not None else ""
        return self.paradigm + delta + (f"@{self.flow_backend}" if self.flow_backend else "")

    def lam_fields(self) -> dict[str, Any]:
        fields = {"paradigm": self.paradigm, "delta": self.delta}
        if self.flow_backend is not None:
            fields["flow_backend"] = self.flow_backend
        return fields


def parse_paradigm(value: Any, default_flow: str, where: str = "[axes] paradigm") -> ParadigmChoice:
    """A :class:`ParadigmChoice` from its shorthand string or table (validated against the registries)."""
    from latent_gym.lam import LAMConfig
    from latent_gym.lam.registries import PARADIGMS

    label = ""
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"paradigm", "delta", "flow_backend", "label"})
        if unknown:
            _fail(where, f"unknown key(s) {unknown} in {value!r}; known: paradigm, delta, flow_backend, label")
        paradigm, delta, flow, label = (
            value.get("paradigm"),
            value.get("delta"),
            value.get("flow_backend"),
            value.get("label", ""),
        )
        if not isinstance(label, str):
            _fail(where, f"label must be a string, got {label!r}")
    elif isinstance(value, str) and value:
        rest, _, flow = value.partition("@")
        paradigm, _, delta = rest.partition("+")
        delta, flow = delta or None, flow or None
    else:
        _fail(where, f"a paradigm choice is a string like 'lapo' or 'cfd_ae+flow@dis' or a table, got {value!r}")
    if paradigm not in PARADIGMS.names():
        _fail(where, f"unknown paradigm {paradigm!r} in {value!r}; paradigms: {list(PARADIGMS.names())}")
    delta = delta if delta is not None else PARADIGMS[paradigm].default_delta
    fields = {"paradigm": paradigm, "delta": delta, "image_size": 64}
    if flow is not None:
        fields["flow_backend"] = flow
    try:
        config = LAMConfig(**fields)
    except ValueError as error:
        _fail(where, f"{value!r}: {error}")
    uses_flow = config.needs_flow
    if flow is not None and not uses_flow:
        _fail(where, f"{value!r} names flow backend {flow!r} but computes no optical flow (only laof and the flow delta do)")
    flow = (flow or default_flow) if uses_flow else None
    if label in FLOW_METHOD_LABELS and flow != FLOW_METHOD_LABELS[label]:
        from latent_gym.lam.config import COMPONENT_LABELS

        _fail(
            where,
            f"{value!r} is labelled {label!r} but runs flow backend {flow!r}: a row is named after the method it runs "
            f"(label it {COMPONENT_LABELS.get(flow, flow)!r}, or set flow_backend = {FLOW_METHOD_LABELS[label]!r} with its weights)",
        )
    if not label and delta == "flow":
        from latent_gym.lam.config import COMPONENT_LABELS

        label = COMPONENT_LABELS.get(flow, f"{flow} flow")
    label = label or PARADIGM_LABELS.get((paradigm, delta, None), paradigm + (f"+{delta}" if delta else ""))
    return ParadigmChoice(paradigm, delta, flow, label)


@dataclass(frozen=True, order=True)
class RegularizerChoice:
    """One value of the regularizer axis: a regularizer and its strength lambda_reg (resolved:
    "recommended" becomes the registered value, so equal LAMs get equal cells)."""

    name: str
    weight: float

    @property
    def recommended(self) -> bool:
        from latent_gym.lam.registries import REGULARIZERS

        return math.isclose(self.weight, REGULARIZERS[self.name].recommended_weight, rel_tol=1e-9, abs_tol=0.0)

    @property
    def text(self) -> str:
        return f"{self.name}({self.weight:g})" if self.name != "ae" else "ae"


def parse_regularizers(value: Any, where: str = "[axes] regularizer") -> list[RegularizerChoice]:
    """``{vae = [1e-2, 1e-4, "recommended"], ae = ["recommended"]}`` (a table of strength lists), or a
    list of names (each at its recommended strength)."""
    from latent_gym.lam.registries import REGULARIZERS

    if isinstance(value, (list, str)):
        value = {name: [RECOMMENDED] for name in _as_list(where, value)}
    if not isinstance(value, dict) or not value:
        _fail(where, f"must be a table of regularizer = [strengths], got {value!r}")
    choices = []
    for name, weights in value.items():
        if name not in REGULARIZERS.names():
            _fail(where, f"unknown regularizer {name!r}; regularizers: {list(REGULARIZERS.names())}")
        for weight in _as_list(f"{where}.{name}", weights):
            if weight == RECOMMENDED:
                weight = REGULARIZERS[name].recommended_weight
            if not is_number(weight, 0.0):
                _fail(f"{where}.{name}", f"a strength must be a finite number >= 0 or {RECOMMENDED!r}, got {weight!r}")
            choices.append(RegularizerChoice(name, float(weight)))
    return list(dict.fromkeys(choices))


# ------------------------------------------------------------------------------------- axes
@dataclass(frozen=True)
class Axes:
    """The values of every axis that one grid crosses."""

    paradigm: tuple[ParadigmChoice, ...]
    regularizer: tuple[RegularizerChoice, ...]
    latent_dim: tuple[int, ...]
    fdm_head: tuple[str, ...]
    recon_reduction: tuple[str, ...]
    normalize_latents: tuple[bool, ...]
    strategy: tuple[str, ...]
    random_shift: tuple[int, ...]
    """Random-shift pixels of every policy stage of the cell (overriding ``[pretrain]`` and
    ``[final]``); empty: the budgets' own (the grid does not cross augmentation)."""
    seed: tuple[int, ...]


DEFAULT_AXES = {
    "paradigm": ["lapo"],
    "regularizer": {"vae": [RECOMMENDED]},
    "latent_dim": [32],
    "fdm_head": ["gated"],
    "recon_reduction": ["mean"],
    "normalize_latents": [False],
    "strategy": ["dap", "lap"],
    "seed": [0],
}


def parse_axes(values: dict, where: str, default_flow: str) -> Axes:
    from latent_gym.lam.config import FDM_HEADS, RECON_REDUCTIONS
    from latent_gym.policies.strategies import STRATEGIES

    unknown = sorted(set(values) - set(AXES))
    if unknown:
        _fail(where, f"unknown axis/axes {unknown}; axes: {list(AXES)}")
    merged = {**DEFAULT_AXES, **values}
    paradigms = tuple(
        dict.fromkeys(
            parse_paradigm(v, default_flow, f"{where} paradigm") for v in _as_list(f"{where} paradigm", merged["paradigm"])
        )
    )
    regularizers = tuple(parse_regularizers(merged["regularizer"], f"{where} regularizer"))

    def ints(name: str, minimum: int) -> tuple[int, ...]:
        items = _as_list(f"{where} {name}", merged[name])
        for item in items:
            if not is_int(item, minimum):
                _fail(f"{where} {name}", f"values must be integers >= {minimum}, got {item!r}")
        return tuple(dict.fromkeys(items))

    def choices(name: str, options) -> tuple:
        items = _as_list(f"{where} {name}", merged[name])
        for item in items:
            if item not in options or isinstance(item, bool) != isinstance(options[0], bool):
                _fail(f"{where} {name}", f"values must be among {list(options)}, got {item!r}")
        return tuple(dict.fromkeys(items))

    return Axes(
        paradigm=paradigms,
        regularizer=regularizers,
        latent_dim=ints("latent_dim", 1),
        fdm_head=choices("fdm_head", FDM_HEADS),
        recon_reduction=choices("recon_reduction", RECON_REDUCTIONS),
        normalize_latents=choices("normalize_latents", (False, True)),
        strategy=choices("strategy", STRATEGIES.names()),
        random_shift=ints("random_shift", 0) if "random_shift" in values else (),
        seed=ints("seed", 0),
    )


@dataclass(frozen=True)
class Grid:
    """A cross product of axis values; a spec's cells are the union of its grids."""

    name: str
    axes: Axes
    correlation: bool = False
    """The grid's LAM configurations enter the proxy-vs-success correlation (the paper's 29)."""


@dataclass(frozen=True)
class Exclusion:
    """Cells whose values match every entry are dropped (a list matches any of its values)."""

    match: tuple[tuple[str, tuple], ...]

    def matches(self, values: dict[str, Any]) -> bool:
        """``values``: a cell's value per key, or a tuple of the names it answers to (a paradigm's
        label and shorthand; a strength and "recommended")."""

        def hit(value, options) -> bool:
            names = value if isinstance(value, tuple) else (value,)
            return any(name in options for name in names)

        return all(hit(values.get(key), options) for key, options in self.match)


EXCLUSION_KEYS = ("grid", "paradigm", "regularizer", "reg_weight", *AXES[2:])
"""What ``[[exclude]]`` entries may match on: the axes, a regularizer's strength alone, the grid."""


def parse_exclusion(value: Any, where: str) -> Exclusion:
    if not isinstance(value, dict) or not value:
        _fail(where, f"an exclusion is a table of axis = value(s), got {value!r}")
    unknown = sorted(set(value) - set(EXCLUSION_KEYS))
    if unknown:
        _fail(where, f"unknown key(s) {unknown}; exclusions match on {list(EXCLUSION_KEYS)}")
    match = []
    for key, options in value.items():
        items = _as_list(f"{where} {key}", options)
        if key == "reg_weight":
            items = [float(item) if item != RECOMMENDED else RECOMMENDED for item in items]
        match.append((key, tuple(items)))
    return Exclusion(tuple(match))


# ----------------------------------------------------------------------------- stage settings
@dataclass(frozen=True)
class TaskSet:
    """The tasks every cell trains on (one multi-task policy) and is evaluated on; none in a
    proxy-only study (a spec without ``[tasks]``)."""

    envs: tuple[str, ...]
    """Env ids to collect on, in order (a task's index fixes its seed range, see :class:`CollectSettings`)."""
    suite: str | None = None
    """A named suite (``latent_gym.suites``): the policies are evaluated on its entries (their
    perturbations and seeds) and its distinct env ids are the training tasks."""


def parse_tasks(values: dict) -> TaskSet:
    if not values:  # no simulator: Stage I and the proxy metrics only
        return TaskSet(())
    unknown = sorted(set(values) - {"envs", "suite"})
    if unknown:
        _fail("[tasks]", f"unknown key(s) {unknown}; known: envs, suite")
    suite, envs = values.get("suite"), values.get("envs")
    if (suite is None) == (envs is None):
        _fail(
            "[tasks]", f"set exactly one of envs (a list of env ids) or suite (a suite name), got envs={envs!r}, suite={suite!r}"
        )
    if suite is not None:
        from latent_gym.suites import UnknownSuiteError, get_suite

        try:
            envs = list(get_suite(suite).task_ids)
        except UnknownSuiteError as error:
            _fail("[tasks] suite", str(error))
    if envs == []:
        _fail("[tasks] envs", "must list at least one env id, got [] (leave [tasks] out for a proxy-only study)")
    envs = _as_list("[tasks] envs", envs)
    for env in envs:
        if not isinstance(env, str) or not env:
            _fail("[tasks] envs", f"values must be env ids, got {env!r}")
        _check_registered(env)
    if len(set(envs)) != len(envs):
        _fail("[tasks] envs", f"lists an env twice: {envs!r}")
    return TaskSet(tuple(envs), suite)


def _check_registered(env_id: str) -> None:
    """``env_id`` is an id ``gym.make`` knows (``module:Id`` imports ``module`` first, as ``gym.make`` does)."""
    import importlib

    import gymnasium as gym

    module, _, name = env_id.rpartition(":")
    try:
        if module:
            importlib.import_module(module)
        gym.spec(name)
    except (ImportError, gym.error.Error) as error:
        _fail("[tasks] envs", f"{env_id!r} is not a registered env id: {error}")


@dataclass(frozen=True)
class CollectSettings:
    """Episodes collected per task with its scripted expert (``latent-gym collect``)."""

    videos: int = 40
    """Action-free episodes per task (``--strip-actions``): Stage I trains on them, Stage II labels them."""
    demos: int = 10
    """Action-labelled demos per task (Stage III)."""
    probe: int = 10
    """Action-labelled episodes per task the proxy metrics are measured on (probes fitted on 90%,
    reported on the held-out 10%; gains on the held-out episodes)."""
    image_size: int = 64
    """Frame side in pixels (LAM and policy read this size unless [lam]/[policy] set image_size)."""
    max_steps: int | None = None
    """Truncate episodes after this many steps (None: the env's limit)."""
    expert_style: str = "fast"
    """``fast`` or ``human`` scripted experts."""
    noise: float = 0.0
    """Std of Gaussian noise on the expert's actions."""
    seed: int = 0
    """First seed: task i's videos use seeds seed + 100,000 i onwards, its demos +10,000 and its
    probe episodes +20,000 beyond, so no two collections share an episode."""

    def __post_init__(self) -> None:
        from latent_gym.config_checks import check_choice, check_int, check_number
        from latent_gym.envs import EXPERT_STYLES

        for name in ("videos", "demos", "probe", "image_size"):
            check_int(name, getattr(self, name), minimum=2 if name != "image_size" else 16)
        check_int("seed", self.seed, minimum=0)
        check_number("noise", self.noise, minimum=0.0)
        if self.max_steps is not None:
            check_int("max_steps", self.max_steps, minimum=2)
        check_choice("expert_style", self.expert_style, EXPERT_STYLES)


DATA_KINDS = ("videos", "demos", "probe")
"""The recordings a study reads: action-free (or labelled) videos for Stages I and II, labelled
demos for Stage III, labelled probe episodes for the proxy metrics."""
LABELLED_KINDS = ("demos", "probe")
"""Kinds whose episodes must carry actions (Stage III clones them; the probes regress them)."""


@dataclass(frozen=True)
class DataSettings:
    """Recordings of your own (``latent-gym collect`` or ``latent-gym import`` folders) that stand in
    for the scripted collection of the kinds they name; the kinds left out are collected on ``[tasks]``.

    Paths are resolved against the directory the study is run from (as every path of a spec) and
    checked when the spec is read: each must be a recording, ``demos`` and ``probe`` labelled ones.
    """

    videos: str | None = None
    """Frames for Stage I (LAM training) and Stage II (annotation); actions, if any, are not read."""
    demos: str | None = None
    """Labelled demos for Stage III (policy training); unused in a proxy-only study."""
    probe: str | None = None
    """Labelled episodes the proxy metrics are measured on."""

    def named(self) -> dict[str, str]:
        """Kind -> resolved path of every kind this table names, in :data:`DATA_KINDS` order."""
        return {kind: getattr(self, kind) for kind in DATA_KINDS if getattr(self, kind) is not None}


def parse_data(values: dict) -> DataSettings:
    """``[data]``: each path resolved and checked to be a recording (labelled where the kind needs actions)."""
    from latent_gym.data.minari_io import read_episode_record, record_has_actions, recorded_episode_dirs

    unknown = sorted(set(values) - set(DATA_KINDS))
    if unknown:
        _fail("[data]", f"unknown key(s) {unknown}; known: {', '.join(DATA_KINDS)}")
    paths = {}
    for kind, value in values.items():
        where = f"[data] {kind}"
        if not isinstance(value, str) or not value:
            _fail(where, f"must be the path of a recording, got {value!r}")
        path = Path(value).expanduser().resolve()
        if not path.exists():
            _fail(where, f"no recording at {str(path)!r}: the path does not exist")
        episodes = recorded_episode_dirs(path)
        if not episodes:
            _fail(
                where,
                f"{str(path)!r} is not a recording (no episodes/ folder of finished episodes); "
                "make one with `latent-gym collect` or `latent-gym import`",
            )
        if kind in LABELLED_KINDS:
            unlabelled = sum(not record_has_actions(read_episode_record(episode)) for episode in episodes)
            if unlabelled:
                _fail(
                    where,
                    f"{str(path)!r} holds {unlabelled} action-free episode(s) of {len(episodes)}; {kind} must be labelled "
                    "(collect without --strip-actions, import without --no-actions)",
                )
        paths[kind] = str(path)
    if "probe" in paths and paths.get("videos") == paths["probe"]:
        _fail(
            "[data] probe",
            f"{paths['probe']!r} is also [data] videos: the proxy metrics would be measured on the episodes the LAMs "
            "train on; give held-out episodes (for example `latent-gym import --episodes ...` of other episodes)",
        )
    return DataSettings(**paths)


@contextmanager
def _install_errors_named(env_id: str) -> Iterator[None]:
    """An env that cannot be made for a missing package (a third-party suite): one line naming the id and the install."""
    try:
        yield
    except ImportError as error:
        _fail("[tasks] envs", f"{env_id!r} cannot be made: {error}")


def _check_demo_actions(path: str, env_ids: tuple[str, ...]) -> None:
    """The demos act like the tasks: Stage III clones their actions and the evaluation steps the tasks with its own."""
    from latent_gym.data.minari_io import read_episode_record, recorded_episode_dirs
    from latent_gym.envs.registration import env_action_shape

    action_dim = int(read_episode_record(recorded_episode_dirs(path)[0])["action_dim"])
    for env_id in env_ids:
        with _install_errors_named(env_id):
            shape = env_action_shape(env_id)
        if shape != (action_dim,):
            _fail(
                "[data] demos",
                f"{path!r} holds {action_dim}-d actions but {env_id} takes actions of shape {shape}: "
                "the policies learn from the demos and act in the tasks",
            )


def _check_experts(env_ids: tuple[str, ...], collected: list[str]) -> None:
    """The kinds ``[data]`` leaves out are collected by each task's scripted expert, which it must have."""
    from latent_gym.data.policies import has_scripted_expert

    for env_id in env_ids if collected else ():
        with _install_errors_named(env_id):
            has_expert = has_scripted_expert(env_id)
        if not has_expert:
            _fail(
                "[tasks] envs",
                f"{env_id!r} has no scripted expert to collect {', '.join(collected)}; name recordings of them in [data] "
                "(latent-gym collect --policy random, or latent-gym import)",
            )


@dataclass(frozen=True)
class EvalSettings:
    """Closed-loop evaluation of every policy (``latent_gym.evaluation.evaluate_many``)."""

    episodes: int = 50
    """Episodes per task (per suite entry: its first this many seeds)."""
    num_envs: int = 4
    vectorization_mode: str = "async"
    """``async`` (a process per sub-env) or ``sync``."""
    video_episodes: int = 0
    """MP4s of each task's first this many episodes."""
    env_kwargs: dict = field(default_factory=dict)
    """Extra ``gym.make`` kwargs (e.g. ``max_episode_steps``)."""

    def __post_init__(self) -> None:
        from latent_gym.config_checks import check_choice, check_int
        from latent_gym.evaluation import VECTORIZATION_MODES

        check_int("episodes", self.episodes, minimum=1)
        check_int("num_envs", self.num_envs, minimum=1)
        check_int("video_episodes", self.video_episodes, minimum=0)
        check_choice("vectorization_mode", self.vectorization_mode, VECTORIZATION_MODES)
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs must be a table, got {self.env_kwargs!r}")


@dataclass(frozen=True)
class Resources:
    """What one stage of a kind asks for (Ray task resources; threads for the local backends)."""

    num_cpus: float = 1
    """CPUs (Ray) and torch threads (every backend; at least 1) of one stage."""
    num_gpus: float = 0
    """GPUs (fractions allowed); > 0 runs the stage's torch work on ``cuda``."""
    log: str = "none"
    """Tracker of its training (``tensorboard``, ``wandb``: see :mod:`latent_gym.tracking`);
    ``latent-gym study run --log`` sets it for every kind. Not part of any stage's key."""

    def __post_init__(self) -> None:
        from latent_gym.config_checks import check_choice, check_number
        from latent_gym.tracking import TRACKERS

        check_number("num_cpus", self.num_cpus, minimum=0.0)
        check_number("num_gpus", self.num_gpus, minimum=0.0)
        check_choice("log", self.log, TRACKERS)

    @property
    def device(self) -> str:
        return "cuda" if self.num_gpus > 0 else "cpu"

    @property
    def threads(self) -> int:
        return max(1, int(self.num_cpus))


# Fields of library configs that the study sets itself (paths, seeds from the axis, progress).
_LAM_OWNED = ("paradigm", "delta", "regularizer", "reg_weight", "latent_dim", "fdm_head", "recon_reduction")


def _library_fields(where: str, values: dict, cls, owned: tuple[str, ...], required: dict | None = None) -> dict:
    """``values`` checked against ``cls``'s fields minus the ``owned`` ones, then by ``cls`` itself."""
    known = [f.name for f in dataclasses.fields(cls) if f.name not in owned]
    unknown = sorted(set(values) - set(known))
    if unknown:
        set_by_study = sorted(set(unknown) & set(owned))
        hint = f" ({', '.join(set_by_study)} set by the study)" if set_by_study else ""
        _fail(where, f"unknown key(s) {unknown}{hint}; known: {known}")
    try:
        cls(**{**(required or {}), **values})
    except (TypeError, ValueError) as error:
        _fail(where, str(error))
    return dict(values)


@dataclass(frozen=True)
class StudySpec:
    """A whole study: axes, grids, exclusions, tasks, budgets. Built by :func:`parse_spec`."""

    name: str
    description: str
    tasks: TaskSet
    data: DataSettings
    """Recordings that replace the scripted collection of the kinds they name."""
    grids: tuple[Grid, ...]
    exclude: tuple[Exclusion, ...]
    collect: CollectSettings
    lam: dict
    """LAMConfig fields every LAM shares (those the axes set excluded)."""
    lam_training: dict
    """TrainConfig fields of Stage I (paths, device and threads are the study's)."""
    score: ScoreSettings
    policy: dict
    """PolicyConfig fields (head, sizes, instructions and latent normalization are the study's)."""
    pretrain: dict
    """StageConfig fields of the pretraining: Stage II (DAP, LAP) and the JAP model (JAP, JAP-DAP,
    JAP-LAP); the seed comes from the seed axis."""
    final: dict
    """StageConfig fields of Stage III (scratch, DAP, LAP, JAP-DAP, JAP-LAP)."""
    eval: EvalSettings
    resources: dict[str, Resources]
    """Per stage kind (:data:`STAGE_KINDS`)."""
    source: str = ""
    """Where the spec was read from (a path or ``preset:<name>``)."""
    text: str = ""
    """The TOML text it was parsed from."""

    @property
    def proxy_only(self) -> bool:
        """No tasks: Stage I and the proxy metrics only (no policy, no evaluation; strategies ignored)."""
        return not self.tasks.envs

    @property
    def lam_image_size(self) -> int:
        return int(self.lam.get("image_size", self.collect.image_size))

    @property
    def policy_image_size(self) -> int:
        return int(self.policy.get("image_size", self.collect.image_size))


def parse_spec(document: dict, source: str = "", text: str = "") -> StudySpec:
    """A :class:`StudySpec` from a parsed TOML document (:class:`SpecError` for anything wrong)."""
    from latent_gym.lam import LAMConfig
    from latent_gym.policies import PolicyConfig, StageConfig
    from latent_gym.policies.config import DERIVED_FIELDS, STAGE_RUN_FIELDS
    from latent_gym.training.config import TRAIN_OWNED, TrainConfig

    if not isinstance(document, dict):
        _fail("spec", f"must be a TOML table, got {document!r}")
    unknown = sorted(set(document) - set(_SECTIONS))
    if unknown:
        _fail("spec", f"unknown table(s)/key(s) {unknown}; known: {list(_SECTIONS)}")
    name = document.get("name", Path(source).stem if source else "study")
    description = document.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            _fail(key, f"must be a string, got {value!r}")
    tasks = parse_tasks(_table(document, "tasks"))
    data = parse_data(_table(document, "data"))
    if data.demos is not None and tasks.envs:
        _check_demo_actions(data.demos, tasks.envs)
    _check_experts(tasks.envs, [kind for kind in DATA_KINDS if kind not in data.named()])
    if not tasks.envs:
        missing = [kind for kind in ("videos", "probe") if kind not in data.named()]
        if missing:
            _fail(
                "[data]",
                f"a proxy-only study (no [tasks]) has nothing to collect on: it needs videos and probe recordings, "
                f"missing {', '.join(missing)}",
            )
    try:
        collect = CollectSettings(**_table(document, "collect"))
    except (TypeError, ValueError) as error:
        _fail("[collect]", str(error))
    lam = _library_fields("[lam]", _table(document, "lam"), LAMConfig, _LAM_OWNED, {"image_size": collect.image_size})
    default_flow = lam.get("flow_backend", LAMConfig().flow_backend)
    lam.pop("flow_backend", None)
    lam_training = _library_fields("[lam_training]", _table(document, "lam_training"), TrainConfig, TRAIN_OWNED, {"out": "x"})
    try:
        score = ScoreSettings(**_table(document, "score"))
    except (TypeError, ValueError) as error:
        _fail("[score]", str(error))
    policy = _library_fields("[policy]", _table(document, "policy"), PolicyConfig, (*DERIVED_FIELDS, "normalize_latents"))
    stage_owned = ("seed", *STAGE_RUN_FIELDS)  # the seed comes from the seed axis
    pretrain = _library_fields("[pretrain]", _table(document, "pretrain"), StageConfig, stage_owned)
    final = _library_fields("[final]", _table(document, "final"), StageConfig, stage_owned)
    try:
        evaluation = EvalSettings(**_table(document, "eval"))
    except (TypeError, ValueError) as error:
        _fail("[eval]", str(error))
    from latent_gym.envs.registration import EnvKwargsError, check_env_kwargs

    for env_id in tasks.envs:  # at parse time: before any stage of the study runs
        try:
            check_env_kwargs(env_id, evaluation.env_kwargs)
        except EnvKwargsError as error:
            _fail("[eval] env_kwargs", str(error))
    resources = {}
    raw_resources = _table(document, "resources")
    unknown = sorted(set(raw_resources) - set(STAGE_KINDS))
    if unknown:
        _fail("[resources]", f"unknown stage kind(s) {unknown}; kinds: {list(STAGE_KINDS)}")
    for kind in STAGE_KINDS:
        try:
            resources[kind] = Resources(**raw_resources.get(kind, {}))
        except (TypeError, ValueError) as error:
            _fail(f"[resources.{kind}]", str(error))
    base = dict(_table(document, "axes"))
    parse_axes(base, "[axes]", default_flow)  # the defaults are checked once, where they are written
    raw_grids = document.get("grids", [{"name": "main"}])
    if not isinstance(raw_grids, list) or not raw_grids:
        _fail("[[grids]]", f"must be a non-empty array of tables, got {raw_grids!r}")
    grids, names = [], set()
    for index, raw in enumerate(raw_grids):
        where = f"[[grids]] #{index + 1}"
        if not isinstance(raw, dict):
            _fail(where, f"must be a table, got {raw!r}")
        raw = dict(raw)
        grid_name = raw.pop("name", f"grid{index + 1}")
        correlation = raw.pop("correlation", False)
        if not isinstance(grid_name, str) or not grid_name or grid_name in names:
            _fail(f"{where} name", f"must be a unique non-empty string, got {grid_name!r}")
        if not isinstance(correlation, bool):
            _fail(f"{where} correlation", f"must be true or false, got {correlation!r}")
        names.add(grid_name)
        grids.append(Grid(grid_name, parse_axes({**base, **raw}, f"[[grids]] {grid_name!r}", default_flow), correlation))
    exclusions = document.get("exclude", [])
    if not isinstance(exclusions, list):
        _fail("[[exclude]]", f"must be an array of tables, got {exclusions!r}")
    exclude = tuple(parse_exclusion(value, f"[[exclude]] #{i + 1}") for i, value in enumerate(exclusions))
    return StudySpec(
        name=name,
        description=description,
        tasks=tasks,
        data=data,
        grids=tuple(grids),
        exclude=exclude,
        collect=collect,
        lam=lam,
        lam_training=lam_training,
        score=score,
        policy=policy,
        pretrain=pretrain,
        final=final,
        eval=evaluation,
        resources=resources,
        source=source,
        text=text,
    )


def presets() -> dict[str, Path]:
    """Preset name -> its TOML file shipped in ``latent_gym/study/presets``."""
    folder = resources.files("latent_gym.study") / "presets"
    return {Path(entry.name).stem: Path(str(entry)) for entry in folder.iterdir() if entry.name.endswith(".toml")}


def load_spec(spec: str | Path) -> StudySpec:
    """The spec in TOML file ``spec``, or the preset of that name (``tiny``, ``cpu-small``, ``paper``)."""
    path = Path(spec)
    shipped = presets()
    if not path.is_file():
        if str(spec) in shipped:
            path, source = shipped[str(spec)], f"preset:{spec}"
        else:
            raise FileNotFoundError(
                f"spec {str(spec)!r} is neither a TOML file nor a preset (presets: {', '.join(sorted(shipped))})"
            )
    else:
        source = str(path)
    text = path.read_text()
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SpecError(f"{path}: not valid TOML ({error})") from None
    return parse_spec(document, source, text)


def spec_from_text(text: str, source: str = "") -> StudySpec:
    """:func:`parse_spec` of TOML text."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SpecError(f"{source or 'spec'}: not valid TOML ({error})") from None
    return parse_spec(document, source, text)
