"""A regularizer registered here, outside the library, is validated, built and trained by name."""

from dataclasses import dataclass

import pytest
import torch

from fakes import tiny_config, to_tensor
from latent_gym.lam import REGULARIZERS, LAMConfig, build, load, save
from latent_gym.lam.regularizers import Regularizer
from latent_gym.registry import Registry


@dataclass(frozen=True)
class ShrinkConfig:
    scale: float = 0.5
    """The IDM output is multiplied by this."""

    def __post_init__(self):
        if self.scale <= 0:
            raise ValueError(f"scale must be > 0, got {self.scale!r}")


class ShrinkRegularizer(Regularizer):
    """z = scale * h, L_reg = mean ||z||^2 (a toy: only the registry wiring is under test)."""

    def __init__(self, latent_dim, options, seed=0):
        super().__init__(latent_dim)
        self.scale = options.scale

    def forward(self, h):
        self._check(h)
        z = self.scale * h
        energy = z.square().sum(dim=1).mean()
        return z, {"loss": energy, "energy": energy.detach()}


@pytest.fixture
def shrink():
    REGULARIZERS.register("shrink", config=ShrinkConfig, recommended_weight=0.25)(ShrinkRegularizer)
    yield
    REGULARIZERS.unregister("shrink")


def test_a_registered_regularizer_is_a_config_choice_with_its_options_and_weight(shrink):
    config = LAMConfig(regularizer="shrink", regularizer_options={"scale": 0.1})
    assert config.effective_reg_weight == 0.25
    with pytest.raises(ValueError, match=r"regularizer_options.*scale must be > 0, got -1"):
        LAMConfig(regularizer="shrink", regularizer_options={"scale": -1})
    assert "shrink" in str(pytest.raises(ValueError, LAMConfig, regularizer="shrunk").value)


def test_a_registered_regularizer_trains_saves_and_loads(shrink, square_pairs, tmp_path):
    model = build(tiny_config(regularizer="shrink", regularizer_options={"scale": 0.1}))
    assert isinstance(model.regularizer, ShrinkRegularizer) and model.regularizer.scale == 0.1
    obs, next_obs = to_tensor(square_pairs[0]), to_tensor(square_pairs[1])
    loss, stats = model.compute_loss(obs, next_obs)
    assert float(loss.detach()) == pytest.approx(float(stats["method_loss"] + 0.25 * stats["reg_loss"]), rel=1e-6)
    assert "shrink/energy" in stats
    loss.backward()
    save(model.eval(), tmp_path / "shrink")
    torch.testing.assert_close(
        torch.from_numpy(load(tmp_path / "shrink").encode(square_pairs[0], square_pairs[1])),
        torch.from_numpy(model.encode(square_pairs[0], square_pairs[1])),
    )


def test_registry_refuses_a_second_class_under_a_taken_name_and_bad_metadata():
    registry = Registry("widget", dataclass(frozen=True)(type("Entry", (), {"__annotations__": {"name": str, "target": object}})))
    registry.register("a")(int)
    registry.register("a")(int)  # the same class again (a module reloaded) is fine
    with pytest.raises(ValueError, match="widget 'a' is already registered"):
        registry.register("a")(float)
    with pytest.raises(TypeError, match="colour"):
        registry.register("b", colour="red")(float)
    with pytest.raises(ValueError, match=r"widget must be one of \['a'\], got 'c'"):
        registry["c"]
