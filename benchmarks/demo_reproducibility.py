"""How far `latent-gym demo`'s figures move with the numeric paths of the machine that runs it.

Runs the demo (its embedded default, or smaller with the pipeline's flags) in a fresh child
process per setting: this machine's defaults (twice: a repeat must agree to the last digit),
one torch thread, and the code paths another x86 CPU would take (PyTorch's ATen kernels and
oneDNN's convolutions capped at AVX2, then at no wide SIMD; MKL's BLAS on its AVX2 path; numpy's
dispatch without AVX-512; all four at AVX2 together), and Mesa's software rasterizer without SIMD,
whose frames differ by a level or two on a few percent of pixels (so the recording differs). Each setting's figures (the proxy
metrics of `latent-gym score`, the env-loop gains, the LAM's last training loss, the decoder's
held-out MSE) go into one table with the spread of each figure over the settings.

    python benchmarks/demo_reproducibility.py                    # the demo's default (~4 min a setting)
    python benchmarks/demo_reproducibility.py --pipeline.episodes 6 --pipeline.steps 40 --name demo_reproducibility_tiny

Writes benchmarks/results/<name>.md and .json; each setting's demo folder under --work-dir is
kept, so a rerun resumes with the settings not yet measured.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from latent_gym.pipeline import PipelineConfig
from latent_gym.provenance import provenance_line

RESULTS = Path(__file__).resolve().parent / "results"

SETTINGS: dict[str, dict[str, str]] = {
    "this machine": {},
    "this machine, again": {},
    "1 torch thread": {"OMP_NUM_THREADS": "1"},
    "AVX2 kernels (ATen + oneDNN)": {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"},
    "no wide SIMD (ATen default, oneDNN SSE4.1)": {"ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "SSE41"},
    "MKL's AVX2 path": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "numpy without AVX-512": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL"},
    "an AVX2 CPU (all four libraries)": {
        "ATEN_CPU_CAPABILITY": "avx2",
        "ONEDNN_MAX_CPU_ISA": "AVX2",
        "MKL_ENABLE_INSTRUCTIONS": "AVX2",
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL",
    },
    "Mesa llvmpipe without SIMD (frames differ)": {"GALLIUM_NOSSE": "1"},
}
"""Setting -> environment variables of its child process (PyTorch and oneDNN read them at start)."""

FIGURES = (
    ("ssim_gain", "SSIM gain"),
    ("mse_gain", "MSE gain"),
    ("linear_probe", "linear probe"),
    ("mlp_probe", "MLP probe"),
    ("env_loop_ssim_gain", "env-loop SSIM gain"),
    ("lam_train_loss", "LAM last train loss"),
    ("decoder_val_mse", "decoder val MSE"),
)


@dataclass
class Args:
    """The demo under each numeric setting, and the spread of its figures."""

    pipeline: PipelineConfig = field(default_factory=lambda: PipelineConfig(progress=False))
    """The demo's pipeline (its flags: ``--pipeline.episodes``, ``--pipeline.steps``, ...)."""
    settings: tuple[str, ...] = tuple(SETTINGS)
    """Which settings to run (names of SETTINGS)."""
    work_dir: str = "runs/demo_reproducibility"
    """One demo folder per setting (kept: a rerun measures only the settings not yet done)."""
    name: str = "demo_reproducibility"
    """Result file stem under benchmarks/results/."""

    def __post_init__(self) -> None:
        unknown = [name for name in self.settings if name not in SETTINGS]
        if unknown:
            raise ValueError(f"settings must be names of {list(SETTINGS)}, got {unknown!r}")


def pipeline_flags(pipeline: PipelineConfig, prefix: str = "") -> list[str]:
    """``latent-gym demo`` flags that give ``pipeline`` (the defaults are left out), each after ``prefix``."""
    flags = []
    for item in dataclasses.fields(PipelineConfig):
        value, default = getattr(pipeline, item.name), item.default
        if item.name in ("score", "progress") or value == default:
            continue
        name = f"--{prefix}{item.name.replace('_', '-')}"
        flags += [name, *map(str, value)] if isinstance(value, tuple) else [name, str(value)]
    return flags


def figures(out: Path) -> dict[str, float]:
    """The figures of a finished demo folder."""
    from latent_gym.decoders import read_decoder_info

    proxy = next(iter(json.loads((out / "proxy_metrics.json").read_text())["results"].values()))
    loop = [episode for episode in json.loads((out / "env_loop_metrics.json").read_text()) if "ssim_gain" in episode]
    history = [json.loads(line) for line in (out / "lam" / "metrics.jsonl").read_text().splitlines() if line.strip()]
    train = [record for record in history if record.get("split") == "train"]
    report = read_decoder_info(out / "decoder")["extra"]["report"]
    return {
        **{key: float(proxy[key]) for key in ("ssim_gain", "mse_gain", "linear_probe", "mlp_probe")},
        "env_loop_ssim_gain": sum(float(e["ssim_gain"]) for e in loop) / max(len(loop), 1),
        "lam_train_loss": float(train[-1]["loss"]),
        "decoder_val_mse": float(report.get("val", {}).get("mse", float("nan"))),
    }


def run_setting(name: str, args: Args) -> dict:
    """The demo in a child process under setting ``name``: its figures and seconds."""
    out = Path(args.work_dir) / re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **SETTINGS[name]}
    started = time.perf_counter()
    command = [sys.executable, "-m", "latent_gym.cli", "demo", "--out", str(out), *pipeline_flags(args.pipeline), "--no-progress"]
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{name}: `{' '.join(command)}` exited {done.returncode}:\n{done.stderr[-2000:]}")
    return {"setting": name, "env": SETTINGS[name], "seconds": round(time.perf_counter() - started, 1), **figures(out)}


def demo_settings(pipeline: PipelineConfig) -> str:
    """What the figures depend on besides the numeric paths: task, data, pace, budget, seed."""
    return (
        f"{pipeline.env}, {pipeline.episodes} {pipeline.expert_style}-paced expert episodes with noise {pipeline.noise} "
        f"at {pipeline.image_size} px, LAPO + {pipeline.regularizer} d_z {pipeline.latent_dim}, {pipeline.steps} LAM steps "
        f"(batch {pipeline.batch_size}), {pipeline.decoder_steps} decoder steps, {pipeline.score_episodes} env-loop episodes, "
        f"seed {pipeline.seed} (one run per setting)"
    )


def markdown(rows: list[dict], args: Args, meta: dict) -> str:
    lines = [
        "# How far the demo's figures move with the machine's numeric paths",
        "",
        f"{meta['provenance']}; {meta['versions']}. Each row is a fresh child process running `latent-gym demo` with the environment variables shown.",
        "",
        f"Demo settings: {demo_settings(args.pipeline)}.",
        "",
        "| setting | environment | " + " | ".join(title for _, title in FIGURES) + " |",
        "|---|---|" + "---|" * len(FIGURES),
    ]
    for row in rows:
        env = ", ".join(f"`{k}={v}`" for k, v in row["env"].items()) or "(defaults)"
        lines.append(f"| {row['setting']} | {env} | " + " | ".join(f"{row[key]:.6f}" for key, _ in FIGURES) + " |")
    spread = {key: max(row[key] for row in rows) - min(row[key] for row in rows) for key, _ in FIGURES}
    lines.append("| **spread (max - min)** | | " + " | ".join(f"{spread[key]:.6f}" for key, _ in FIGURES) + " |")
    return "\n".join(lines) + "\n"


def library_versions() -> str:
    """The versions of what computes the figures (the numeric libraries and the renderer)."""
    import cv2
    import mujoco
    import numpy
    import torch

    return f"numpy {numpy.__version__}, torch {torch.__version__}, mujoco {mujoco.__version__}, opencv {cv2.__version__}"


def main(args: Args) -> list[dict]:
    json_path = RESULTS / f"{args.name}.json"
    saved = json.loads(json_path.read_text()) if json_path.is_file() else {}
    pipeline = json.loads(json.dumps(dataclasses.asdict(args.pipeline)))  # as saved (tuples become lists)
    same_run = saved.get("pipeline") == pipeline
    done = {row["setting"]: row for row in saved.get("rows", [])} if same_run else {}
    # The first measurement's provenance stays with its rows when a rerun adds the others.
    meta = saved["meta"] if same_run else {"provenance": provenance_line(), "versions": library_versions()}
    rows = []
    for name in args.settings:
        if name not in done:
            print(f"[{name}] running the demo", flush=True)
            done[name] = run_setting(name, args)
            document = {"pipeline": pipeline, "meta": meta, "rows": list(done.values())}
            json_path.write_text(json.dumps(document, indent=1))  # after each setting: a rerun resumes
        rows.append(done[name])
        print(f"[{name}] " + ", ".join(f"{title} {done[name][key]:.6f}" for key, title in FIGURES), flush=True)
    (RESULTS / f"{args.name}.md").write_text(markdown(rows, args, meta))
    print(markdown(rows, args, meta))
    return rows


if __name__ == "__main__":
    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args)
    raise SystemExit(run_until_stopped("demo_reproducibility.py", lambda: main(parsed)))
