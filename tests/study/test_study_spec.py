"""Study specs: presets load, axes parse into canonical values, and bad values are named and quoted."""

import pytest

from fakes.study import MICRO, micro_spec
from latent_gym.study import SpecError, build_plan, load_spec, presets, spec_from_text
from latent_gym.study.spec import parse_paradigm, parse_regularizers


def test_presets_ship_with_the_package_and_load():
    assert {"tiny", "cpu-small", "paper"} <= set(presets())
    for name in ("tiny", "cpu-small", "paper"):
        spec = load_spec(name)
        assert spec.source == f"preset:{name}" and build_plan(spec).cells


def test_paradigm_shorthand_and_labels():
    assert parse_paradigm("lapo", "dis").label == "LAPO"
    como = parse_paradigm("como", "dis")
    assert (como.delta, como.flow_backend, como.label) == ("dino", None, "CoMo")
    # A flow row is named after the flow method it runs, never after one it does not run.
    flow = parse_paradigm("cfd_ae+flow@farneback", "dis")
    assert (flow.delta, flow.flow_backend, flow.label, flow.text) == (
        "flow",
        "farneback",
        "Farneback flow",
        "cfd_ae+flow@farneback",
    )
    assert parse_paradigm("cfd_ae+flow", "dis").label == "DIS flow"
    assert parse_paradigm("cfd_ae+flow", "raft").label == "RAFT"
    assert parse_paradigm("cfd_ae+flow@sea_raft", "dis").label == "SEA-RAFT"
    assert parse_paradigm("laof", "dis").flow_backend == "dis"  # the [lam] default backend
    table = parse_paradigm({"paradigm": "cfd_ae", "delta": "flow", "flow_backend": "sea_raft", "label": "SEA-RAFT"}, "dis")
    assert (table.label, table.flow_backend) == ("SEA-RAFT", "sea_raft")


@pytest.mark.parametrize(
    "value, backend",
    [
        ({"paradigm": "cfd_ae", "delta": "flow", "flow_backend": "farneback", "label": "SEA-RAFT"}, "farneback"),
        ({"paradigm": "cfd_ae", "delta": "flow", "label": "RAFT"}, "dis"),
        ({"paradigm": "cfd_ae", "delta": "flow", "flow_backend": "raft", "label": "SEA-RAFT"}, "raft"),
    ],
)
def test_a_label_naming_a_flow_method_it_does_not_run_is_refused(value, backend):
    with pytest.raises(SpecError, match=f"labelled '{value['label']}' but runs flow backend '{backend}'"):
        parse_paradigm(value, "dis")


def test_the_paper_preset_names_no_row_after_a_method_it_does_not_run():
    from latent_gym.lam.config import COMPONENT_LABELS
    from latent_gym.study.spec import FLOW_METHOD_LABELS

    choices = {cell.paradigm for cell in build_plan(load_spec("paper")).cells if cell.paradigm is not None}
    flow_rows = {choice for choice in choices if choice.delta == "flow"}
    assert {(c.label, c.flow_backend) for c in flow_rows} == {("DIS flow", "dis"), ("Farneback flow", "farneback")}
    for choice in choices:
        if choice.label in FLOW_METHOD_LABELS:  # "RAFT" / "SEA-RAFT" only where that backend runs
            assert choice.flow_backend == FLOW_METHOD_LABELS[choice.label]
        if choice.delta == "flow":
            assert choice.label == COMPONENT_LABELS[choice.flow_backend]
    assert "SEA-RAFT" not in {c.label for c in choices} and "RAFT" not in {c.label for c in choices}


def test_recommended_strengths_are_resolved_so_equal_lams_are_one_cell():
    choices = parse_regularizers({"vae": [1e-7, "recommended"], "ae": ["recommended"]})
    assert [(c.name, c.weight) for c in choices] == [("vae", 1e-7), ("ae", 0.0)]
    assert choices[0].recommended


def test_grids_union_and_exclusions():
    spec = micro_spec(
        **{
            '[[grids]]\nname = "main"\ncorrelation = true': '[[grids]]\nname = "a"\n\n[[grids]]\nname = "b"\nlatent_dim = [4, 8]\n'
            '\n[[exclude]]\nlatent_dim = 8\nstrategy = "lap"',
        }
    )
    cells = {cell.id: cell for cell in build_plan(spec).cells}
    assert sorted(cells) == sorted(
        [
            "scratch.s0",
            "lapo.vae(1e-07).d4.gated.raw.dap.s0",
            "lapo.vae(1e-07).d4.gated.raw.lap.s0",
            "lapo.vae(1e-07).d8.gated.raw.dap.s0",
        ]
    )
    assert cells["lapo.vae(1e-07).d4.gated.raw.dap.s0"].grids == ("a", "b")


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("latent_dim = [4]", "latent_dim = [0]", r"\[axes\] latent_dim: values must be integers >= 1, got 0"),
        ('strategy = ["scratch", "dap", "lap"]', 'strategy = ["dap", "lapp"]', r"values must be among .*, got 'lapp'"),
        ("regularizer = { vae = [1e-7] }", "regularizer = { vea = [1e-7] }", r"unknown regularizer 'vea'"),
        ("regularizer = { vae = [1e-7] }", "regularizer = { vae = [-1.0] }", r"a strength must be .*, got -1.0"),
        ("[axes]", '[axes]\nparadigm = ["lapo@dis"]', r"'lapo@dis' names flow backend 'dis' but computes no optical flow"),
        ("[axes]", '[axes]\nparadigm = ["cfd_ae+depth"]', r"delta must be one of .*, got 'depth'"),
        ("[axes]", "[axes]\ncolour = [1]", r"unknown axis/axes \['colour'\]"),
        (
            "steps = 3\nbatch_size = 8\nval_every",
            "stepz = 3\nbatch_size = 8\nval_every",
            r"\[lam_training\]: unknown key\(s\) \['stepz'\]",
        ),
        (
            "[lam]\nwidth = 8",
            "[lam]\nlatent_dim = 8",
            r"\[lam\]: unknown key\(s\) \['latent_dim'\] \(latent_dim set by the study\)",
        ),
        ("[policy]\nwidth = 4", "[policy]\nwidth = 0", r"\[policy\]: width must be an int >= 1, got 0"),
        ("videos = 4", "videos = 1", r"\[collect\]: videos must be an int >= 2, got 1"),
        (
            'vectorization_mode = "sync"',
            'vectorization_mode = "threads"',
            r"\[eval\]: vectorization_mode must be one of .*'threads'",
        ),
        ('envs = ["fakes.envs:FakePixels-v0"]', 'suite = "franka-99"', r"\[tasks\] suite: unknown suite 'franka-99'"),
        (
            'vectorization_mode = "sync"',
            'vectorization_mode = "sync"\nenv_kwargs = { no_such_kwarg = 1 }',
            r"\[eval\] env_kwargs: fakes.envs:FakePixels-v0 takes no env kwarg\(s\) \['no_such_kwarg'\]; it accepts: cameras",
        ),
        ("", "\n[resources.training]\nnum_cpus = 2", r"\[resources\]: unknown stage kind\(s\) \['training'\]"),
        ("", "\n[resources.lam]\nnum_gpus = -1", r"\[resources.lam\]: num_gpus must be .*, got -1"),
        ("", "\n[[exclude]]\nheight = 3", r"\[\[exclude\]\] #1: unknown key\(s\) \['height'\]"),
    ],
)
def test_bad_values_are_named_and_quoted(old, new, message):
    with pytest.raises(SpecError, match=message):
        micro_spec(**{old: new}) if old else micro_spec(extra=new)


def test_exclusions_that_remove_everything_and_bad_toml():
    with pytest.raises(ValueError, match="has no cells"):
        build_plan(micro_spec(extra="\n[[exclude]]\nseed = 0"))
    with pytest.raises(SpecError, match="not valid TOML"):
        spec_from_text(MICRO + "\n[axes\n")
    with pytest.raises(FileNotFoundError, match="neither a TOML file nor a preset"):
        load_spec("no-such-preset")
