"""A study folder's own files: the spec it was last run with and its plan (cells, stages).

DIR/spec.toml     the spec of the last run (``latent-gym study status/report`` read it back)
DIR/plan.json     its cells and stages (keys, names, inputs) and what the report says about the spec

Runner, status, table and report all read these, so they live below all of them.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from latent_gym.atomic_files import write_files_together
from latent_gym.study.plan import Plan
from latent_gym.study.spec import StudySpec, spec_from_text

SPEC_FILE = "spec.toml"
PLAN_FILE = "plan.json"


def read_spec(root: str | os.PathLike) -> StudySpec:
    """The spec a study folder was last run with."""
    path = Path(root) / SPEC_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{root} is not a study folder (no {SPEC_FILE})")
    return spec_from_text(path.read_text(), str(path))


def read_plan(root: str | os.PathLike) -> dict:
    """The ``plan.json`` of a study folder (FileNotFoundError naming the command that makes one)."""
    path = Path(root) / PLAN_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"{root} is not a study folder (no {PLAN_FILE}); run `latent-gym study run SPEC --out {root}` first"
        )
    return json.loads(path.read_text())


def write_plan(root: Path, spec: StudySpec, plan: Plan) -> None:
    """``spec.toml`` and ``plan.json``, written together (the plan last)."""
    root.mkdir(parents=True, exist_ok=True)
    document = {
        "name": spec.name,
        "source": spec.source,
        "summary": spec_summary(spec),
        "cells": [dataclasses.asdict(cell) for cell in plan.cells],
        "stages": {key: stage.to_dict() for key, stage in plan.stages.items()},
    }
    plan_text = json.dumps(document, indent=1)
    write_files_together({
        root / SPEC_FILE: lambda path: path.write_text(spec.text),
        root / PLAN_FILE: lambda path: path.write_text(plan_text),
    })  # fmt: skip


def spec_summary(spec: StudySpec) -> dict:
    """What the report says about the spec (kept in ``plan.json``)."""
    return {
        "description": spec.description,
        "tasks": list(spec.tasks.envs),
        "suite": spec.tasks.suite,
        "collect": dataclasses.asdict(spec.collect),
        "data": spec.data.named(),
        "eval_episodes": spec.eval.episodes,
        "lam_image_size": spec.lam_image_size,
        "lam_backbone": spec.lam.get("backbone", "conv"),
        "policy_backbone": spec.policy.get("backbone", "resnet"),
        "policy_width": spec.policy.get("width", 16),
    }
