"""A spec's cells and the graph of stages that computes them, with shared stages computed once.

A cell is one point of a grid: a LAM design (paradigm, regularizer and strength, d_z, FDM head,
reduction), a latent normalization, an integration strategy and a training seed. Its result
comes from a chain of stages:

    collect (per task: videos, demos, probe) -> dataset (the tasks' episodes joined)
      -> lam (Stage I) -> score (proxy metrics)      -> annotate (Stage II labels)
      -> the strategy's pretraining: Stage II (DAP, LAP) or the JAP model (JAP-DAP, JAP-LAP)
      -> policy (Stage III) -> eval (closed-loop success)

Every stage has a key: the hash of its kind, its full config and its inputs' keys. Cells that
need the same computation get the same key, so one collection serves every LAM, one LAM every
strategy and seed, one pretraining every strategy that declares it (``Strategy.pretraining``:
one Stage II model DAP and LAP, one JAP model JAP-DAP and JAP-LAP); a change of one axis
changes the keys of the stages that depend on it and of no others.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from typing import Any

from latent_gym.study.fingerprints import output_fingerprint
from latent_gym.study.spec import DATA_KINDS, ParadigmChoice, RegularizerChoice, StudySpec

CACHE_VERSION = 1
"""Part of every key: bumped when a stage's meaning changes, so old results are not reused."""
DEMO_SEED_OFFSET = 10_000
PROBE_SEED_OFFSET = 20_000
TASK_SEED_STRIDE = 100_000


def stage_key(kind: str, config: dict, inputs: dict[str, str]) -> str:
    """The cache key of a stage: sha256 of its kind, config and inputs' keys (16 hex digits)."""
    payload = json.dumps({"v": CACHE_VERSION, "kind": kind, "config": config, "inputs": inputs}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Stage:
    """One computation of the study, stored under ``DIR/stages/<kind>/<key>/``."""

    kind: str
    key: str
    name: str
    """Readable description (``lam lapo vae(1e-07) d32 gated``)."""
    config: dict
    """What the stage function needs besides its inputs (JSON; part of the key)."""
    inputs: dict[str, str] = field(default_factory=dict)
    """Role -> key of the stage whose output it reads."""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Stage:
        return cls(**data)


@dataclass(frozen=True)
class Cell:
    """One point of the study; LAM fields are None for a strategy without latent actions (``scratch``),
    the policy fields (strategy, seed, normalization, shift) in a proxy-only study (a LAM design alone)."""

    id: str
    strategy: str | None
    seed: int | None
    paradigm: ParadigmChoice | None
    regularizer: RegularizerChoice | None
    latent_dim: int | None
    fdm_head: str | None
    recon_reduction: str | None
    normalize_latents: bool | None
    random_shift: int | None
    """Random-shift pixels of its policy stages (the ``random_shift`` axis, else the ``[final]`` budget's)."""
    grids: tuple[str, ...]
    correlation: bool
    """In a grid marked ``correlation = true``."""
    stages: dict[str, str]
    """Role -> stage key (``lam``, ``score``, ``annotate``, ``pretrain``, ``policy``, ``eval``, ...)."""

    @property
    def uses_lam(self) -> bool:
        return self.paradigm is not None

    @property
    def lam_id(self) -> str | None:
        """The LAM design part of the id (equal for cells that share their LAM)."""
        if self.paradigm is None:
            return None
        reduction = "" if self.recon_reduction == "mean" else f".{self.recon_reduction}"
        return f"{self.paradigm.text}.{self.regularizer.name}({self.regularizer.weight!r}).d{self.latent_dim}.{self.fdm_head}{reduction}"

    def match_values(self) -> dict[str, Any]:
        """What ``[[exclude]]`` entries match against."""
        values: dict[str, Any] = {
            "strategy": self.strategy,
            "seed": self.seed,
            "random_shift": self.random_shift,
            "grid": self.grids,
        }
        if self.paradigm is not None:
            values.update(
                paradigm=(self.paradigm.label, self.paradigm.text, self.paradigm.paradigm),
                regularizer=self.regularizer.name,
                reg_weight=(self.regularizer.weight, "recommended") if self.regularizer.recommended else self.regularizer.weight,
                latent_dim=self.latent_dim,
                fdm_head=self.fdm_head,
                recon_reduction=self.recon_reduction,
                normalize_latents=self.normalize_latents,
            )
        return values


def _cell_id(strategy: str, seed: int, lam_id: str | None, normalize: bool | None, shift: str = "") -> str:
    """``shift``: ``.shift<N>`` where the cell's augmentation is not the budget's, else empty."""
    if lam_id is None:
        return f"{strategy}{shift}.s{seed}"
    return f"{lam_id}.{'norm' if normalize else 'raw'}.{strategy}{shift}.s{seed}"


def stage_closure(stages: dict, keys) -> list[str]:
    """``keys`` and every stage they read from, each once (``stages``: key -> a Stage or its dict)."""
    seen: dict[str, None] = {}
    todo = list(keys)
    while todo:
        key = todo.pop()
        if key not in seen:
            seen[key] = None
            stage = stages[key]
            todo.extend((stage.inputs if isinstance(stage, Stage) else stage["inputs"]).values())
    return list(seen)


@dataclass
class Plan:
    """Cells in spec order and the stages they need, dependencies first."""

    spec: StudySpec
    cells: list[Cell]
    stages: dict[str, Stage]

    def needed(self, cells: list[Cell] | None = None) -> list[Stage]:
        """The stages ``cells`` (default: all) depend on, each once, dependencies first."""
        wanted = set(
            stage_closure(self.stages, [key for cell in (self.cells if cells is None else cells) for key in cell.stages.values()])
        )
        return [stage for key, stage in self.stages.items() if key in wanted]

    def shard(self, index: int, count: int) -> list[Cell]:
        """Shard ``index`` of ``count``: cells that share a LAM stay together (their LAM, scores,
        annotations and Stage II models are computed once), groups dealt out round-robin in key
        order. Deterministic: the shards of a spec partition its cells."""
        if count < 1 or not 0 <= index < count:
            raise ValueError(f"shard must be I/N with 0 <= I < N, got {index}/{count}")
        groups: dict[str, list[Cell]] = {}
        for cell in self.cells:
            groups.setdefault(cell.stages.get("lam") or cell.stages["policy"], []).append(cell)
        chosen = {key for i, key in enumerate(sorted(groups)) if i % count == index}
        return [cell for cell in self.cells if (cell.stages.get("lam") or cell.stages["policy"]) in chosen]


def parse_shard(text: str | None) -> tuple[int, int]:
    """``"I/N"`` -> (I, N); None -> (0, 1)."""
    if text is None:
        return 0, 1
    match = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", str(text))
    if not match or not 0 <= int(match.group(1)) < int(match.group(2)):
        raise ValueError(f"--shard must be I/N with 0 <= I < N (e.g. 0/2), got {text!r}")
    return int(match.group(1)), int(match.group(2))


def lam_stage_config(lam, **train_fields) -> dict:
    """A ``lam`` stage's config: the LAMConfig ``lam`` and Stage I's TrainConfig of ``train_fields``,
    less the fields the stage sets itself (paths and run control: ``TRAIN_OWNED``)."""
    from latent_gym.training.config import TRAIN_OWNED, TrainConfig

    train = TrainConfig(out="x", **train_fields).to_dict()
    for name in TRAIN_OWNED:
        train.pop(name)
    return {"lam": lam.to_dict(), "train": train}


class StageGraph:
    """Stages added by kind, config and inputs; equal computations get one key and one stage.
    Every pipeline (a study, the demo, a benchmark) builds one and hands ``stages`` (dependencies
    first) to :func:`~latent_gym.study.backends.run_stages`."""

    def __init__(self) -> None:
        self.stages: dict[str, Stage] = {}

    def add(self, kind: str, name: str, config: dict, inputs: dict[str, str] | None = None) -> str:
        """The key of the stage (added unless an equal one is there); ``inputs``: role -> key."""
        inputs = dict(inputs or {})
        missing = sorted(role for role, key in inputs.items() if key not in self.stages)
        if missing:
            raise ValueError(f"stage {name!r} reads {missing}, which are not stages of this graph (add them first)")
        key = stage_key(kind, config, inputs)
        self.stages.setdefault(key, Stage(kind, key, name, config, inputs))
        return key


class _Builder(StageGraph):
    def __init__(self, spec: StudySpec) -> None:
        super().__init__()
        self.spec = spec

    # -- data ---------------------------------------------------------------------------------
    def datasets(self) -> dict[str, str]:
        """Kind -> the key of the stage whose output is that recording: a ``[data]`` recording
        (an ``external`` stage) or the tasks' scripted collections joined (a ``dataset`` stage).
        A proxy-only study reads no demos."""
        spec, settings = self.spec, self.spec.collect
        offsets = {"videos": 0, "demos": DEMO_SEED_OFFSET, "probe": PROBE_SEED_OFFSET}
        external = spec.data.named()
        keys = {}
        for kind in DATA_KINDS:
            if spec.proxy_only and kind == "demos":
                continue  # no policy is trained (a proxy-only spec names videos and probe: checked when parsed)
            if kind in external:
                # The content fingerprint is part of the key: changed data gets new stages, nothing stale is reused.
                path = external[kind]
                config = {"kind": kind, "path": path, "fingerprint": output_fingerprint(path)}
                keys[kind] = self.add("external", f"data {kind} {path}", config)
                continue
            parts = {}
            for index, env_id in enumerate(spec.tasks.envs):
                config = {
                    "env_id": env_id,
                    "episodes": getattr(settings, kind),
                    "seed": settings.seed + index * TASK_SEED_STRIDE + offsets[kind],
                    "image_size": settings.image_size,
                    "max_steps": settings.max_steps,
                    "expert_style": settings.expert_style,
                    "noise": settings.noise,
                    "policy": "expert",
                    "strip_actions": kind == "videos",
                }
                parts[f"task{index:03d}"] = self.add("collect", f"collect {kind} {env_id}", config)
            keys[kind] = self.add("dataset", f"dataset {kind}", {"kind": kind}, parts)
        return keys

    # -- Stage I --------------------------------------------------------------------------------
    def lam(self, data: dict[str, str], paradigm: ParadigmChoice, regularizer: RegularizerChoice, latent_dim, head, reduction):
        """The LAM's Stage I, its proxy metrics and (where policies are planned) its Stage II annotation."""
        from latent_gym.lam import LAMConfig

        spec = self.spec
        fields = {"image_size": spec.lam_image_size, **spec.lam, **paradigm.lam_fields()}
        config = LAMConfig(
            **fields,
            regularizer=regularizer.name,
            reg_weight=regularizer.weight,
            latent_dim=latent_dim,
            fdm_head=head,
            recon_reduction=reduction,
        )
        name = f"{paradigm.text} {regularizer.name}({regularizer.weight!r}) d{latent_dim} {head}"
        lam = self.add("lam", f"lam {name}", lam_stage_config(config, **spec.lam_training), {"videos": data["videos"]})
        score = self.add("score", f"score {name}", dataclasses.asdict(spec.score), {"lam": lam, "probe": data["probe"]})
        if spec.proxy_only:
            return {"lam": lam, "score": score}
        annotate = self.add("annotate", f"annotate {name}", {"batch_size": 256}, {"lam": lam, "videos": data["videos"]})
        return {"lam": lam, "score": score, "annotate": annotate}

    # -- Stages II and III ----------------------------------------------------------------------
    def policy_config(self, normalize: bool | None) -> dict:
        from latent_gym.policies import PolicyConfig

        fields = {"image_size": self.spec.policy_image_size, **self.spec.policy, "normalize_latents": bool(normalize)}
        return PolicyConfig(**fields).to_dict()

    def stage_config(self, budget: dict, seed: int, shift: int | None) -> dict:
        from latent_gym.policies import StageConfig
        from latent_gym.policies.config import STAGE_RUN_FIELDS

        values = StageConfig(**{**budget, **({} if shift is None else {"random_shift": shift})}, seed=seed).to_dict()
        for name in STAGE_RUN_FIELDS:
            values.pop(name)
        return values

    def default_shift(self) -> int:
        """The ``[final]`` budget's random shift (cells off the ``random_shift`` axis train with it)."""
        from latent_gym.policies import StageConfig

        return int(self.spec.final.get("random_shift", StageConfig.random_shift))

    def policy(
        self, strategy: str, seed: int, data: dict[str, str], lam: dict[str, str] | None, normalize, label: str, shift
    ) -> dict:
        """The cell's training and evaluation stages, as its :class:`~latent_gym.policies.strategies.Strategy` says."""
        from latent_gym.policies import StageConfig
        from latent_gym.policies.strategies import STRATEGIES

        spec = self.spec
        policy = self.policy_config(normalize)
        inputs = {"demos": data["demos"], **({} if lam is None else {"videos": lam["annotate"], "lam": lam["lam"]})}
        if STRATEGIES[strategy].videos == "recording":  # frames alone (the video-pretraining control)
            inputs["videos"] = data["videos"]
        roles: dict[str, str] = {}

        def final(entry, names: tuple[str, ...] | None = None) -> str:
            """``entry``'s run as a cell's final stage (its own budgets) or as a pretraining (``names``)."""
            pretrained = {}
            if entry.pretraining is not None:
                pretrained = {"pretrained": pretraining(entry.pretraining)}
            budgets = [spec.pretrain if name == "pretrain" else spec.final for name in names or entry.budgets]
            budget = {**budgets[0], "steps": sum(b.get("steps", StageConfig.steps) for b in budgets)}
            role = "pretraining of" if names else "policy"
            return self.add(
                "policy",
                f"{role} {entry.name} {label} s{seed}",
                {"strategy": entry.name, "policy": policy, "stage": self.stage_config(budget, seed, shift)},
                {**inputs, **pretrained},
            )

        def pretraining(source) -> str:
            # Its stage names the strategy that trains it, so strategies with equal pretraining share one stage.
            if not source.alone:
                # A pretraining runs the [pretrain] budget: JAP-DAP's JAP model is not the jap cell's
                # (step-matched) model, so JAP-DAP gets the steps of its two stages, as JAP does.
                roles[source.trained_by] = final(STRATEGIES[source.trained_by], ("pretrain",))
                return roles[source.trained_by]
            if STRATEGIES[source.trained_by].pretraining != source:  # that run would train another model
                raise ValueError(f"pretraining {source.title!r} names {source.trained_by!r}, which pretrains something else")
            roles["pretrain"] = self.add(
                "pretrain",
                f"pretrain ({source.title}) {label} s{seed}",
                {"strategy": source.trained_by, "policy": policy, "stage": self.stage_config(spec.pretrain, seed, shift)},
                inputs,
            )
            return roles["pretrain"]

        roles["policy"] = final(STRATEGIES[strategy])
        tasks = spec.tasks.suite if spec.tasks.suite is not None else list(spec.tasks.envs)
        roles["eval"] = self.add(
            "eval",
            f"eval {strategy} {label} s{seed}",
            {**dataclasses.asdict(spec.eval), "tasks": tasks},
            {"policy": roles["policy"]},
        )
        return roles


def build_plan(spec: StudySpec) -> Plan:
    """The cells of ``spec`` (the union of its grids, exclusions removed, duplicates merged) and
    the stages they need."""
    from latent_gym.policies.strategies import STRATEGIES

    builder = _Builder(spec)
    data = builder.datasets()
    if spec.proxy_only:
        return _proxy_only_plan(builder, data)
    cells: dict[str, Cell] = {}
    lams: dict[tuple, dict[str, str]] = {}
    for grid in spec.grids:
        axes = grid.axes
        combos = itertools.product(
            axes.paradigm,
            axes.regularizer,
            axes.latent_dim,
            axes.fdm_head,
            axes.recon_reduction,
            axes.normalize_latents,
            axes.strategy,
            axes.random_shift or (None,),
            axes.seed,
        )
        for paradigm, regularizer, latent_dim, head, reduction, normalize, strategy, shift, seed in combos:
            if not STRATEGIES[strategy].uses_latents:  # the LAM axes do not apply
                paradigm = regularizer = latent_dim = head = reduction = normalize = None
            probe = Cell(
                "",
                strategy,
                seed,
                paradigm,
                regularizer,
                latent_dim,
                head,
                reduction,
                normalize,
                builder.default_shift() if shift is None else shift,
                (grid.name,),
                grid.correlation,
                {},
            )
            values = probe.match_values()
            if any(exclusion.matches(values) for exclusion in spec.exclude):
                continue
            shift = None if shift == builder.default_shift() else shift  # the budget's own: no override, no suffix
            cell_id = _cell_id(strategy, seed, probe.lam_id, normalize, "" if shift is None else f".shift{shift}")
            if cell_id in cells:  # the same cell from another grid
                cells[cell_id] = _also_in(cells[cell_id], grid)
                continue
            roles = {f"{kind}_data": key for kind, key in data.items()}
            lam = None
            if paradigm is not None:
                lam_key = (paradigm, regularizer, latent_dim, head, reduction)
                if lam_key not in lams:
                    lams[lam_key] = builder.lam(data, *lam_key)
                lam = lams[lam_key]
                roles.update(lam)
            label = probe.lam_id or "no-lam"
            if paradigm is not None:
                label += ".norm" if normalize else ".raw"
            label += "" if shift is None else f".shift{shift}"
            roles.update(builder.policy(strategy, seed, data, lam, normalize, label, shift))
            cells[cell_id] = dataclasses.replace(probe, id=cell_id, stages=roles)
    if not cells:
        raise ValueError(f"spec {spec.name!r} has no cells: its exclusions remove every combination of its grids")
    return Plan(spec, list(cells.values()), builder.stages)


def _also_in(cell: Cell, grid) -> Cell:
    """``cell``, met again in ``grid``: it belongs to both (and to the correlation if either is marked)."""
    grids = cell.grids + tuple(name for name in (grid.name,) if name not in cell.grids)
    return dataclasses.replace(cell, grids=grids, correlation=cell.correlation or grid.correlation)


def _proxy_only_plan(builder: _Builder, data: dict[str, str]) -> Plan:
    """A proxy-only study's plan: one cell per LAM design of the grids (its Stage I and proxy
    metrics); the strategy, normalization, shift and seed axes are ignored, as no policy is trained."""
    spec = builder.spec
    cells: dict[str, Cell] = {}
    for grid in spec.grids:
        axes = grid.axes
        for design in itertools.product(axes.paradigm, axes.regularizer, axes.latent_dim, axes.fdm_head, axes.recon_reduction):
            cell = Cell("", None, None, *design, None, None, (grid.name,), grid.correlation, {})
            if any(exclusion.matches(cell.match_values()) for exclusion in spec.exclude):
                continue
            if cell.lam_id in cells:
                cells[cell.lam_id] = _also_in(cells[cell.lam_id], grid)
                continue
            roles = {**{f"{kind}_data": key for kind, key in data.items()}, **builder.lam(data, *design)}
            cells[cell.lam_id] = dataclasses.replace(cell, id=cell.lam_id, stages=roles)
    if not cells:
        raise ValueError(f"spec {spec.name!r} has no cells: its exclusions remove every LAM design of its grids")
    return Plan(spec, list(cells.values()), builder.stages)
