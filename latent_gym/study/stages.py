"""What each stage kind computes: thin calls into the library (collect, train, score, annotate,
train_policy, evaluate_many) with paths from the cache. Each function takes a
:class:`~latent_gym.study.cache.StageContext` and returns a JSON summary (the stage's ``result``).

Resumable stages (collect, lam, annotate, pretrain, policy) continue what an interrupted attempt
left in ``output/``; the others start over.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from latent_gym.study import external_data, pipeline_stages
from latent_gym.study.cache import StageContext, StageFunction


def run_collect(context: StageContext) -> dict:
    from latent_gym.data import CollectConfig, collect
    from latent_gym.data.sharding import read_collection

    out = context.out
    resume = read_collection(out) is not None
    if not resume and out.exists():
        shutil.rmtree(out)  # an attempt that stopped before its first episode
    result = collect(CollectConfig(**context.stage.config, out=str(out), resume=resume, show_progress=False))
    return {"episodes": result.total, "recorded": result.recorded}


def run_dataset(context: StageContext) -> dict:
    """The tasks' recordings joined into one: ``episodes/`` holds relative links to theirs."""
    from latent_gym.data.minari_io import EPISODES_DIR, recorded_episode_dirs

    episodes = 0
    with context.staging() as folder:
        target = folder / EPISODES_DIR
        target.mkdir()
        for role in sorted(context.inputs):
            for episode in recorded_episode_dirs(context.inputs[role]):
                link = target / episode.name
                if link.exists() or link.is_symlink():
                    raise ValueError(f"two tasks recorded an episode named {episode.name}: their seeds overlap")
                # Relative to output/episodes/ (the same depth as staging/episodes/).
                link.symlink_to(os.path.relpath(episode, context.out / EPISODES_DIR), target_is_directory=True)
                episodes += 1
    return {"episodes": episodes, "tasks": len(context.inputs)}


def run_lam(context: StageContext) -> dict:
    from latent_gym.lam import LAMConfig, read_checkpoint_info
    from latent_gym.training import TrainConfig, train
    from latent_gym.training.trainer_state import has_checkpoint

    config = context.stage.config
    lam = LAMConfig.from_dict(config["lam"])
    device = "cuda" if context.device == "cuda" else "cpu"
    train_config = TrainConfig(
        **config["train"],
        data=str(context.inputs["videos"]),
        out=str(context.out),
        resume=has_checkpoint(context.out),
        progress=False,
        device=device,
        num_threads=context.threads,
        log=context.log,
    )
    result = train(train_config, lam)  # a stop signal raises Stopped (a KeyboardInterrupt) with the checkpoint saved
    info = read_checkpoint_info(context.out)
    state = json.loads((context.out / "trainer_state.json").read_text())
    return {
        "steps": result.step,
        "train_seconds": state.get("train_seconds"),
        "components": info.get("resolved_components", {}),
        "loss_scale": info.get("loss_scale", {}),
        "fdm_head": lam.fdm_head,
        "reg_weight": lam.effective_reg_weight,
        "final_validation": result.final_validation,
    }


def run_score(context: StageContext) -> dict:
    from latent_gym.scoring import ScoreConfig, ScoreSettings, score_checkpoints

    lam = str(context.inputs["lam"])
    with context.staging() as folder:
        settings = ScoreSettings(**context.stage.config)
        config = ScoreConfig(
            lam=(lam,), data=str(context.inputs["probe"]), settings=settings, device=context.device, progress=False
        )
        metrics = score_checkpoints(config)[lam]
        metrics.pop("checkpoint", None)
        (folder / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


def run_annotate(context: StageContext) -> dict:
    from latent_gym.data.annotation import ANNOTATION_FILE, AnnotateConfig, annotate

    out = context.out
    resume = (out / ANNOTATION_FILE).is_file()
    if not resume and out.exists():
        shutil.rmtree(out)
    result = annotate(
        AnnotateConfig(
            lam=str(context.inputs["lam"]),
            data=str(context.inputs["videos"]),
            out=str(out),
            resume=resume,
            show_progress=False,
            device=context.device,
            **context.stage.config,
        )
    )
    return {"labelled": result.labelled}


def _train_policy_config(context: StageContext, pretrained: Path | None):
    from latent_gym.policies import PolicyConfig, StageConfig, TrainPolicyConfig

    config = context.stage.config
    stage = StageConfig(
        **config["stage"], device=context.device, num_threads=context.threads, show_progress=False, log=context.log
    )
    inputs = context.inputs
    return TrainPolicyConfig(
        strategy=config["strategy"],
        demos=str(inputs["demos"]),
        out=str(context.out),
        videos=str(inputs["videos"]) if "videos" in inputs else None,
        lam=str(inputs["lam"]) if "lam" in inputs else None,
        pretrained=None if pretrained is None else str(pretrained),
        policy=PolicyConfig.from_dict(config["policy"]),
        stage=stage,
        pretrain=stage,
    )


def _stage_summary(stage) -> dict:
    return {"steps": stage.steps, "train_seconds": stage.seconds, "samples_per_s": stage.samples_per_s, "final": stage.final}


def run_pretrain(context: StageContext) -> dict:
    """Stage II alone (a latent head on the annotated videos), shared by DAP and LAP."""
    from latent_gym.policies import train_policy
    from latent_gym.policies.strategy_training import PRETRAIN_DIR

    result = train_policy(_train_policy_config(context, None), pretrain_only=True)
    return {**_stage_summary(result.pretraining), "model": PRETRAIN_DIR}


def run_policy(context: StageContext) -> dict:
    """A strategy's final policy; DAP/LAP start from the Stage II model, JAP-DAP/JAP-LAP from the JAP policy."""
    from latent_gym.policies import train_policy

    pretrained = None
    if "pretrained" in context.inputs:
        model = context.input_results["pretrained"].get("model")
        pretrained = context.inputs["pretrained"] / model if model else context.inputs["pretrained"]
    result = train_policy(_train_policy_config(context, pretrained))
    return _stage_summary(result.final)


def run_eval(context: StageContext) -> dict:
    from latent_gym.evaluation import evaluate_many
    from latent_gym.policies import load_policy

    config = dict(context.stage.config)
    tasks = config.pop("tasks")
    out = context.out
    shutil.rmtree(out, ignore_errors=True)  # evaluation starts over: its files are only read once done
    policy = load_policy(context.inputs["policy"], device=context.device)
    result = evaluate_many(
        policy,
        tasks,
        episodes=config["episodes"],
        num_envs=config["num_envs"],
        vectorization_mode=config["vectorization_mode"],
        env_kwargs=config["env_kwargs"] or None,
        video_episodes=config["video_episodes"],
        out=out,
        show_progress=False,
        agent_info={"policy": str(context.inputs["policy"])},
    )
    # The stage result keeps the keys cached studies hold: per task "<env id>|<setting label>".
    per_task = {
        f"{task.env_id}|{task.label}": {
            key: task.aggregated[key] for key in ("pc_success", "pc_success_ci95", "n_success", "n_episodes", "eval_s")
        }
        for task in result.results
    }
    pooled = result.aggregated
    overall = {
        key: pooled[key] for key in ("pc_success", "pc_success_ci95", "n_success", "n_episodes", "avg_task_pc_success", "eval_s")
    }
    return {"per_task": per_task, "overall": overall}


STAGE_FUNCTIONS: dict[str, StageFunction] = {
    "collect": run_collect,
    "dataset": run_dataset,
    "external": external_data.run_external,
    "lam": run_lam,
    "score": run_score,
    "annotate": run_annotate,
    "pretrain": run_pretrain,
    "policy": run_policy,
    "eval": run_eval,
    "decoder": pipeline_stages.run_decoder,
    "loop_score": pipeline_stages.run_loop_score,
    "bc_demos": pipeline_stages.run_bc_demos,
    "ppo": pipeline_stages.run_ppo,
    "rl_throughput": pipeline_stages.run_rl_throughput,
}
"""Stage kind -> its function (tests swap entries to count calls or to stop mid-study)."""
