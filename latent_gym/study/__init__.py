"""The paper's design study as one resumable command: ``latent-gym study run SPEC --out DIR``.

    from latent_gym.study import load_spec, build_plan, run_study, cell_states, write_report

    spec = load_spec("tiny")                 # a TOML file or a preset (tiny, cpu-small, paper)
    plan = build_plan(spec)                  # cells (grids x axes - exclusions) and their stages
    run = run_study(spec, "runs/study")      # cached per stage: a rerun resumes, reuses, retries
    print(format_status("runs/study"))       # done / running / failed / interrupted per cell
    write_report("runs/study")               # report.md, results.csv, figures/

- :mod:`~latent_gym.study.spec`: the TOML format, parsed into typed, validated dataclasses;
- :mod:`~latent_gym.study.plan`: cells and the stage graph, keys = hashes of config + inputs;
- :mod:`~latent_gym.study.cache`: stage folders, atomic "done" records, locks, logs;
- :mod:`~latent_gym.study.stages`: what each stage computes (library calls);
  :mod:`~latent_gym.study.external_data`: the ``[data]`` recordings entered as stages;
- :mod:`~latent_gym.study.backends`: the scheduler and the local / process-pool / Ray backends;
- :mod:`~latent_gym.study.layout`: a study folder's spec.toml and plan.json;
- :mod:`~latent_gym.study.runner`: :func:`run_study`; :mod:`~latent_gym.study.status`: cell states;
- :mod:`~latent_gym.study.table`, :mod:`~latent_gym.study.report`, :mod:`~latent_gym.study.paper`:
  the per-cell table (results.csv) and the report beside the paper's numbers.

See docs/study.md.
"""

from latent_gym.study.layout import read_plan, read_spec
from latent_gym.study.plan import Cell, Plan, Stage, build_plan, parse_shard, stage_key
from latent_gym.study.report import write_report
from latent_gym.study.runner import StudyRun, run_study
from latent_gym.study.spec import SpecError, StudySpec, load_spec, parse_spec, presets, spec_from_text
from latent_gym.study.status import CellStatus, cell_states, format_status
from latent_gym.study.table import cell_rows

__all__ = [
    "Cell",
    "CellStatus",
    "Plan",
    "SpecError",
    "Stage",
    "StudyRun",
    "StudySpec",
    "build_plan",
    "cell_rows",
    "cell_states",
    "format_status",
    "load_spec",
    "parse_shard",
    "parse_spec",
    "presets",
    "read_plan",
    "read_spec",
    "run_study",
    "spec_from_text",
    "stage_key",
    "write_report",
]
