"""The stage graph: shared stages computed once, keys that change only downstream of a change, shards."""

from collections import Counter

import pytest

from fakes.study import micro_spec
from latent_gym.study import build_plan, parse_shard

ALL_STRATEGIES = 'strategy = ["scratch", "dap", "lap", "jap", "jap-dap", "jap-lap"]'


def _plan(**replace):
    return build_plan(micro_spec(**replace))


def test_shared_stages_are_computed_once():
    plan = _plan(
        **{
            'strategy = ["scratch", "dap", "lap"]': ALL_STRATEGIES,
            "regularizer = { vae = [1e-7] }": "regularizer = { vae = [1e-7, 1e-2] }",
            "latent_dim = [4]": "latent_dim = [4]\nseed = [0, 1]",
        }
    )
    kinds = Counter(stage.kind for stage in plan.needed())
    # one collection per task and kind; two LAMs (each scored and annotated once)
    assert (kinds["collect"], kinds["dataset"], kinds["lam"], kinds["score"], kinds["annotate"]) == (3, 3, 2, 2, 2)
    # per LAM and seed: one Stage II model (dap + lap) and one JAP model (jap, jap-dap, jap-lap)
    assert kinds["pretrain"] == 2 * 2
    assert kinds["policy"] == 2 * 2 * 6 + 2  # five strategies and a JAP model per LAM and seed, scratch per seed
    assert len(plan.cells) == 2 * 2 * 5 + 2
    cells = {cell.id: cell for cell in plan.cells}
    dap, lap = cells["lapo.vae(1e-07).d4.gated.raw.dap.s0"], cells["lapo.vae(1e-07).d4.gated.raw.lap.s0"]
    assert dap.stages["pretrain"] == lap.stages["pretrain"] and dap.stages["lam"] == lap.stages["lam"]
    jap, jap_lap = cells["lapo.vae(1e-07).d4.gated.raw.jap.s0"], cells["lapo.vae(1e-07).d4.gated.raw.jap-lap.s0"]
    jap_dap = cells["lapo.vae(1e-07).d4.gated.raw.jap-dap.s0"]
    # one JAP model (the [pretrain] budget) serves JAP-DAP and JAP-LAP; the jap cell's own is step-matched
    assert jap_lap.stages["jap"] == jap_dap.stages["jap"] == plan.stages[jap_lap.stages["policy"]].inputs["pretrained"]
    assert jap.stages["policy"] != jap_lap.stages["jap"]
    assert cells["scratch.s0"].stages.get("lam") is None


def test_changing_one_axis_changes_only_what_depends_on_it():
    before = {stage.key for stage in _plan().needed()}
    more_steps = {stage.key: stage for stage in _plan(**{"[final]\nsteps = 3": "[final]\nsteps = 4"}).needed()}
    changed = Counter(stage.kind for key, stage in more_steps.items() if key not in before)
    assert changed == {"policy": 3, "eval": 3}  # scratch, dap, lap; their Stage II model is kept
    new_lam = {stage.key: stage for stage in _plan(**{"[lam]\nwidth = 8": "[lam]\nwidth = 16"}).needed()}
    changed = Counter(stage.kind for key, stage in new_lam.items() if key not in before)
    assert changed == {"lam": 1, "score": 1, "annotate": 1, "pretrain": 1, "policy": 2, "eval": 2}


def test_shards_partition_the_cells_and_keep_a_lams_cells_together():
    plan = _plan(**{"regularizer = { vae = [1e-7] }": "regularizer = { vae = [1e-7, 1e-2, 1e-4] }"})
    shards = [plan.shard(i, 2) for i in range(2)]
    ids = [cell.id for shard in shards for cell in shard]
    assert sorted(ids) == sorted(cell.id for cell in plan.cells) and len(set(ids)) == len(ids)
    assert all(shards)
    for shard in shards:
        lams = {cell.stages.get("lam") for cell in shard}
        others = {cell.stages.get("lam") for other in shards if other is not shard for cell in other}
        assert not (lams - {None}) & others
    assert plan.shard(1, 2) == _plan(**{"regularizer = { vae = [1e-7] }": "regularizer = { vae = [1e-7, 1e-2, 1e-4] }"}).shard(
        1, 2
    )


@pytest.mark.parametrize("text", ["2/2", "a/b", "1", "-1/2"])
def test_bad_shards_are_quoted(text):
    with pytest.raises(ValueError, match=f"--shard must be I/N .*got '{text}'"):
        parse_shard(text)


def test_the_random_shift_axis_makes_cells_that_differ_only_in_augmentation():
    plan = _plan(**{'strategy = ["scratch", "dap", "lap"]': 'strategy = ["scratch", "dap"]\nrandom_shift = [0, 4]'})
    cells = {cell.id: cell for cell in plan.cells}
    # the budgets' own shift (StageConfig's default 4, the micro spec sets none) keeps the plain id
    assert set(cells) == {
        "scratch.s0", "scratch.shift0.s0",
        "lapo.vae(1e-07).d4.gated.raw.dap.s0", "lapo.vae(1e-07).d4.gated.raw.dap.shift0.s0",
    }  # fmt: skip
    plain, no_shift = cells["lapo.vae(1e-07).d4.gated.raw.dap.s0"], cells["lapo.vae(1e-07).d4.gated.raw.dap.shift0.s0"]
    assert (plain.random_shift, no_shift.random_shift) == (4, 0)
    for role in ("pretrain", "policy"):
        assert plan.stages[plain.stages[role]].config["stage"]["random_shift"] == 4
        assert plan.stages[no_shift.stages[role]].config["stage"]["random_shift"] == 0
    assert plain.stages["lam"] == no_shift.stages["lam"]  # only the policy stages differ


def test_jap_runs_the_steps_of_jap_daps_two_stages():
    plan = _plan(
        **{
            'strategy = ["scratch", "dap", "lap"]': 'strategy = ["jap", "jap-dap"]',
            "[final]\nsteps = 3": "[final]\nsteps = 5",
        }
    )
    cells = {cell.strategy: cell for cell in plan.cells}
    jap = plan.stages[cells["jap"].stages["policy"]].config["stage"]
    jap_dap = plan.stages[cells["jap-dap"].stages["policy"]].config["stage"]
    jap_model = plan.stages[cells["jap-dap"].stages["jap"]].config["stage"]
    assert (jap["steps"], jap_model["steps"] + jap_dap["steps"]) == (3 + 5, 3 + 5)
    assert jap["batch_size"] == 8  # the settings are the pretraining budget's


def test_the_video_pretraining_control_reads_the_raw_videos_and_no_lam():
    plan = _plan(**{'strategy = ["scratch", "dap", "lap"]': 'strategy = ["dap", "video-dap"]'})
    cells = {cell.strategy: cell for cell in plan.cells}
    control = cells["video-dap"]
    assert control.id == "video-dap.s0" and control.paradigm is None and "lam" not in control.stages
    pretrain = plan.stages[control.stages["pretrain"]]
    assert pretrain.inputs == {"demos": control.stages["demos_data"], "videos": control.stages["videos_data"]}
    assert pretrain.key != cells["dap"].stages["pretrain"]
