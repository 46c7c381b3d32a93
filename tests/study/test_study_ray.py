"""The Ray backend on a local Ray instance gives the results of the local backend."""

import os

import pytest

from fakes.envs import TESTS_DIR
from fakes.study import compared_rows, micro_spec, quiet

ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'latent-gym[distributed]'")


@pytest.fixture
def local_ray(monkeypatch):
    # Ray's workers import the fake env by module name (fakes.envs:FakePixels-v0).
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(TESTS_DIR), os.environ.get("PYTHONPATH", "")) if p))
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_backend_matches_the_local_one(tmp_path, micro_whole, local_ray):
    from latent_gym.study import cell_states, run_study

    out = tmp_path / "ray"
    result = run_study(micro_spec(), out, backend="ray", log=quiet, report=False)
    assert result.ok, result.stages
    assert {cell.state for cell in cell_states(out)} == {"done"}
    assert compared_rows(out) == compared_rows(micro_whole)
