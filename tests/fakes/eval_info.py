"""What of an ``eval_info.json`` a merge of shards must give back exactly: everything but timings, paths and provenance."""

from __future__ import annotations

import copy
from pathlib import Path

TIMINGS = ("eval_s", "eval_ep_s", "env_steps_per_s")


def per_episode_view(info: dict) -> dict:
    """``info`` without the keys that differ between a merged and an unsharded run of the same episodes.

    Timings (the shards' seconds add up), where the files are (video paths become their names),
    which shard ran and what was merged, where the policy ran (its device, folder), how many
    sub-envs stepped the episodes and the contact sheets (each shard draws its own).
    """
    view = copy.deepcopy(info)

    def names(paths: list[str]) -> list[str]:
        return [Path(path).name for path in paths]

    for block in (view["overall"], *view["per_group"].values(), *(task["metrics"] for task in view["per_task"])):
        block["video_paths"] = names(block["video_paths"])
    extras = view["latent_gym"]
    for block in (view["overall"], extras["overall"], *extras["per_group"].values(), *extras["per_task"]):
        for key in TIMINGS:
            block.pop(key, None)
    for task in extras["per_task"]:
        for key in ("all_seeds", "contact_sheet", "num_envs"):  # a shard makes at most as many sub-envs as it has episodes
            task.pop(key)
    for key in ("shard", "merged_from"):
        extras.pop(key)
    for key in ("device", "policy"):
        extras["agent"].pop(key, None)
    return view
