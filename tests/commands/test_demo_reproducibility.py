"""benchmarks/demo_reproducibility.py on a tiny demo: a repeat agrees to the last digit, the table
shows the spread, and a rerun measures only what is missing."""

from pathlib import Path

import pytest

from fakes.scripts import load_script
from latent_gym.pipeline import PipelineConfig

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "demo_reproducibility.py"
TINY = PipelineConfig(
    episodes=3, steps=4, batch_size=4, image_size=32, latent_dim=4, score_episodes=2, decoder_steps=10, progress=False
)


@pytest.mark.slow
def test_a_repeat_agrees_to_the_last_digit_and_a_rerun_resumes(tmp_path, monkeypatch):
    benchmark = load_script(SCRIPT, "demo_reproducibility")
    monkeypatch.setattr(benchmark, "RESULTS", tmp_path / "results")
    (tmp_path / "results").mkdir()
    args = benchmark.Args(pipeline=TINY, settings=("this machine", "this machine, again"), work_dir=str(tmp_path / "w"), name="t")
    first, again = benchmark.main(args)
    assert {key: first[key] for key, _ in benchmark.FIGURES} == {key: again[key] for key, _ in benchmark.FIGURES}
    table = (tmp_path / "results" / "t.md").read_text()
    assert "| **spread (max - min)** | | 0.000000 |" in table and "Measured " in table

    def no_demo(name, args):
        raise AssertionError(f"{name} was measured again")

    monkeypatch.setattr(benchmark, "run_setting", no_demo)
    assert benchmark.main(args) == [first, again]


def test_an_unknown_setting_is_named():
    benchmark = load_script(SCRIPT, "demo_reproducibility")
    with pytest.raises(ValueError, match="'fast machine'"):
        benchmark.Args(settings=("fast machine",))
