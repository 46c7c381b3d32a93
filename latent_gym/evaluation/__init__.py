"""Closed-loop evaluation of policies: fixed seeds, vector envs, success with intervals, LeRobot-style files.

    from latent_gym.evaluation import evaluate

    result = evaluate(agent, "latent_gym/FrankaPressButton-v0", episodes=50, out="runs/eval", video_episodes=2)
    print(result.report())      # also in runs/eval/report.md; numbers in runs/eval/eval_info.json

- :mod:`~latent_gym.evaluation.seeds`: the seed lists (episode ``i`` uses ``EVAL_SEED_START + i``);
- :mod:`~latent_gym.evaluation.rollout`: the vector-env loop that runs each seed exactly once;
- :mod:`~latent_gym.evaluation.results`: per-episode results, aggregates, LeRobot's ``eval_info.json``
  (read back by :func:`read_eval`), ``report.md``;
- :mod:`~latent_gym.evaluation.video`: MP4s of the first episodes;
- :mod:`~latent_gym.evaluation.evaluator`: :func:`evaluate` (one task) and :func:`evaluate_many` (a suite),
  either of them for one shard of the seeds (``shard=``);
- :mod:`~latent_gym.evaluation.merging`: :func:`merge_shards`, the shards' folders as the unsharded run's.
"""

from latent_gym.evaluation.evaluator import VECTORIZATION_MODES, evaluate, evaluate_many, make_eval_envs
from latent_gym.evaluation.merging import merge_shards
from latent_gym.evaluation.results import (
    EpisodeResult,
    EvalResult,
    MultiEvalResult,
    read_eval,
    summary_table,
    task_folder,
    wilson_interval,
)
from latent_gym.evaluation.rollout import Agent, agent_description, run_episodes
from latent_gym.evaluation.seeds import EvalShard, EvalTask, eval_seeds, eval_tasks
from latent_gym.evaluation.video import EpisodeVideos, write_video

__all__ = [
    "VECTORIZATION_MODES",
    "Agent",
    "EpisodeResult",
    "EpisodeVideos",
    "EvalResult",
    "EvalShard",
    "EvalTask",
    "MultiEvalResult",
    "agent_description",
    "eval_seeds",
    "eval_tasks",
    "evaluate",
    "evaluate_many",
    "make_eval_envs",
    "merge_shards",
    "read_eval",
    "run_episodes",
    "summary_table",
    "task_folder",
    "wilson_interval",
    "write_video",
]
