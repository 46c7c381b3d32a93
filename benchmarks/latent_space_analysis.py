"""Where latent PPO's gap to physical PPO comes from: the RL benchmark's latent space, measured (issue 26 step 1).

``benchmarks/rl_latent_vs_physical.py`` trains PPO in the unit box of a LAM's latent space
(:class:`~latent_gym.wrappers.LatentActionSpace`, decoded by a frozen MLP decoder) and in the
task's physical box. This script builds the same LAM and decoder (the same pipeline stages, keyed
by the same settings: ``--work-dir runs/rl_latent_vs_physical`` reuses that benchmark's), encodes
the pipeline's noisy-expert recording with the LAM (the annotated expert latents, in the decoder's
unit box) and measures, with :mod:`latent_gym.rl.latent_analysis`:

1. how the annotated latents fill the box: per-dimension range and std, PCA explained variance,
   participation ratio and effective rank of their covariance;
2. what a Gaussian exploration step of PPO's initial std (and of the cloned start's) does to the
   decoded physical action at the annotated latents, against the same step around the expert's
   physical actions in the physical box: ``||a(x + eps) - a(x)||``, its spread per action
   dimension, how many physical directions it moves along, and the share of steps clipped to the
   box, of decoded actions clipped to the physical bounds and of gripper sign flips;
3. which physical actions the decoder reaches: decoded samples of the unit box, of the annotated
   1-99% range, of a Gaussian fitted to the annotated latents and of latent PPO's initial policy,
   each as the share of every action dimension's [-1, 1] and of the expert's 1-99% range it
   covers, and the distance from each expert action to the nearest decoded one;
4. the same for the PCA box (issue 26 step 2, :class:`~latent_gym.decoders.LatentBasis` fitted to
   the annotated latents, one per ``--basis-variances``, a unit action ``--basis-stds`` standard
   deviations): what projecting the annotated latents into it costs the decoded actions, and the
   steps of section 2 taken in it (their distance to the nearest annotated latent, ``||Δa||``,
   clipping to the box and to the annotated range, gripper flips) beside the unit box's.

It writes ``--results-dir/<name>.md`` and ``<name>.png``.

    python benchmarks/latent_space_analysis.py                # FrankaLiftCube, the RL benchmark's pipeline settings
    python benchmarks/latent_space_analysis.py --work-dir runs/rl_latent_vs_physical   # reuse that benchmark's stages
    python benchmarks/latent_space_analysis.py --lam runs/lam --decoder runs/decoder --data runs/data
    python benchmarks/latent_space_analysis.py --basis-variances 0.9 0.95 0.99 --basis-stds 3   # other PCA boxes
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tyro

from latent_gym.config_checks import check_int, check_number
from latent_gym.pipeline import PipelineConfig
from latent_gym.rl.latent_analysis import LatentSpread, StepEffect

RESULTS = Path(__file__).resolve().parent / "results"
RL_BENCHMARK_PIPELINE = PipelineConfig(episodes=60, steps=1500, score=False, progress=False)
"""``benchmarks/rl_latent_vs_physical.py``'s ``BENCHMARK_PIPELINE``: the same stages, so the same LAM and decoder (a test compares the keys)."""
PIPELINE_OWNED = ("env", "seed", "score", "score_episodes", "progress")
"""PipelineConfig fields set as the RL benchmark sets them (the task, seed 0, unscored)."""
FLAGS = {PipelineConfig: {name: tyro.conf.Suppress for name in PIPELINE_OWNED}}
CLONE_LOG_STD = -3.0
"""The RL benchmark's ``BENCHMARK_BC.log_std``: the cloned latent agent's exploration."""
FRANKA_ACTIONS = ("dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper")
"""Names of the Franka tasks' action dimensions (``envs/franka/controller.py``)."""


@dataclass
class Args:
    """The annotated expert latents in the unit box, exploration steps through the decoder, the decoder's reach."""

    task: str = "FrankaLiftCube"
    """latent_gym/TASK-v0 (its pipeline's recording and decoder, unless --lam/--decoder/--data)."""
    pipeline: PipelineConfig = field(default_factory=lambda: RL_BENCHMARK_PIPELINE)
    """The LAM and decoder, built as the RL benchmark builds them (``--pipeline.episodes``, ``--pipeline.steps``, ...)."""
    lam: str | None = None
    """LAM checkpoint (with --decoder and --data; default: the pipeline's)."""
    decoder: str | None = None
    """Decoder checkpoint (with --lam and --data)."""
    data: str | None = None
    """Recording with actions whose frame pairs the LAM annotates (with --lam and --decoder)."""
    log_stds: tuple[float, ...] = (-1.0, -2.0, CLONE_LOG_STD)
    """Log stds of the exploration steps: PPOConfig's log_std_init first, the cloned start's last."""
    steps_per_latent: int = 16
    """Exploration steps taken from every annotated latent (and every expert action)."""
    box_samples: int = 20_000
    """Points decoded per sampled set of the reach table."""
    bins: int = 20
    """Equal bins of an interval for its coverage."""
    near: float = 0.25
    """Distance under which an expert action counts as reached by a decoded set."""
    basis_variances: tuple[float, ...] = (0.9, 0.95, 0.99)
    """Explained-variance thresholds of the PCA boxes measured in section 4 (one LatentBasis each; none: no section 4)."""
    basis_stds: float = 2.0
    """Standard deviations of the annotated latents that a unit action of the PCA boxes spans (PPOConfig.basis_stds)."""
    seed: int = 0
    """Seed of the samples."""
    threads: int = 1
    """torch threads."""
    work_dir: str = "runs/latent_space_analysis/pipeline"
    """The pipeline's stages (reused by a rerun; the RL benchmark's --work-dir reuses its LAM and decoder)."""
    name: str = "latent_space_analysis"
    """Result file stem under --results-dir."""
    results_dir: str = str(RESULTS)
    """Where the table and the PNG go."""

    def __post_init__(self) -> None:
        for name in ("steps_per_latent", "box_samples", "bins", "threads"):
            check_int(name, getattr(self, name))
        check_number("near", self.near, 0.0)
        if not self.log_stds or not all(np.isfinite(value) for value in self.log_stds):
            raise ValueError(f"log_stds must be finite numbers, got {self.log_stds!r}")
        if not all(0 < value <= 1 for value in self.basis_variances):
            raise ValueError(f"basis_variances must lie in (0, 1], got {self.basis_variances!r}")
        check_number("basis_stds", self.basis_stds, 1e-6)
        given = [self.lam is not None, self.decoder is not None, self.data is not None]
        if any(given) and not all(given):
            raise ValueError(
                f"--lam, --decoder and --data go together, got lam={self.lam!r}, decoder={self.decoder!r}, data={self.data!r}"
            )


def task_id(task: str) -> str:
    return f"latent_gym/{task}-v0"


def action_names(task: str, action_dim: int) -> tuple[str, ...]:
    return FRANKA_ACTIONS if task.startswith("Franka") and action_dim == 7 else tuple(f"a{i + 1}" for i in range(action_dim))


# ------------------------------------------------------------------------------ inputs
def pipeline_config(args: Args) -> PipelineConfig:
    """The task's pipeline as the RL benchmark configures it (its stages' keys, so its LAM and decoder)."""
    return dataclasses.replace(args.pipeline, env=task_id(args.task), seed=0, score=False, progress=True)


def latent_space(args: Args) -> tuple[Path, Path, Path]:
    """(LAM, decoder, recording): the given ones, or the pipeline's, built (or reused) under --work-dir."""
    if args.lam is not None:
        return Path(args.lam), Path(args.decoder), Path(args.data)
    from latent_gym.pipeline import run_pipeline
    from latent_gym.study.backends import make_backend

    result = run_pipeline(pipeline_config(args), args.work_dir, backend=make_backend("local", threads=args.threads))
    return result.lam, result.decoder, result.data


# ------------------------------------------------------------------------------ measurement
@dataclass
class ReachRow:
    """One decoded (or physical) set of actions and what of the physical box it reaches."""

    name: str
    actions: np.ndarray
    """(N, d_a) the set, clipped to the physical bounds."""
    box_coverage: np.ndarray
    """(d_a,) share of each dimension's bounds it covers (:func:`~latent_gym.rl.latent_analysis.bin_coverage`)."""
    expert_coverage: np.ndarray
    """(d_a,) share of each dimension's expert 1-99% range it covers."""
    expert_distances: np.ndarray
    """(N_expert,) distance from each expert action to the nearest of the set."""


@dataclass
class BoxSteps:
    """Section 2's steps of one std, taken in a box, with how far off the annotated latents they land."""

    box: str
    effect: StepEffect
    """From every annotated latent's action in the box."""
    closed: StepEffect | None
    """From those where the expert's gripper command is closed (> 0)."""
    off_data: np.ndarray
    """(N,) distance in the unit box from one step's latent to the nearest annotated latent."""
    range_clip_fraction: float
    """Share of the stepped latents' unit-box coordinates the basis clipped to the annotated range (0 in the unit box)."""


@dataclass
class BasisBox:
    """A PCA box (LatentBasis) fitted to the annotated latents and what it keeps of them."""

    threshold: float
    dimension: int
    kept: float
    """Share of the annotated latents' variance its directions explain."""
    outside_box: float
    """Share of the annotated latents' coordinates in the box outside [-1, 1] (their action is clipped)."""
    projection_off_data: np.ndarray
    """(N,) distance from each annotated latent's point in the box (its projection) to the nearest annotated latent."""
    projection_mse: float
    """MSE against the expert's actions of decoding each annotated latent's point in the box."""
    steps: list[BoxSteps]


@dataclass
class Analysis:
    """Everything the report shows."""

    pairs: int
    episodes: int
    spread: LatentSpread
    outside_range: float
    """Share of the annotated latents' coordinates outside the decoder's range (clipped into the box)."""
    steps: list[tuple[str, StepEffect]]
    """(the box and which origins, the steps' effect): from every origin and from those where the expert closes the gripper, per log std."""
    off_data: dict[str, np.ndarray]
    """Latents the agent may act with -> their distances to the nearest annotated latent (the annotated ones: to the nearest other)."""
    reach: list[ReachRow]
    expert_actions: np.ndarray
    expert_central: tuple[np.ndarray, np.ndarray]
    """Per-dimension 1% and 99% quantiles of the expert actions."""
    decoded_centre: np.ndarray
    """decode(0): where latent PPO's initial policy is centred."""
    sigma_ratio: float
    """PPO's initial std over the annotated latents' median per-dimension std."""
    decoded_mse: float = 0.0
    """MSE against the expert's actions of decoding the annotated latents themselves (the decoder's own error, train and held out)."""
    unit_steps: list[BoxSteps] = field(default_factory=list)
    """Section 4's reference: the steps of every std in the unit box."""
    boxes: list[BasisBox] = field(default_factory=list)
    direction_flips: list[tuple[float, float, float]] = field(default_factory=list)
    """Per leading principal direction: (its std in the unit box, closed-gripper flip share of a step along it alone at
    PPO's initial std in the PCA box, the same at the noise a unit-box step puts along it)."""


def analyse(args: Args, decoder, pairs, low: np.ndarray, high: np.ndarray) -> Analysis:
    """The three measurements for annotated ``pairs`` (:class:`~latent_gym.decoders.LatentActionPairs`:
    IDM latents in the LAM's units and the expert's actions), through ``decoder``, in a physical box ``[low, high]``."""
    from latent_gym.rl.latent_analysis import bin_coverage, latent_spread, nearest_distances, neighbour_spacing, step_effect

    latents, actions = pairs.latents, pairs.actions
    rng = np.random.default_rng(args.seed)
    units = decoder.unit_from_latent(latents)
    below, above = decoder.latent_low.cpu().numpy(), decoder.latent_high.cpu().numpy()
    spread = latent_spread(units)

    def decode(points: np.ndarray) -> np.ndarray:
        return decoder.decode(points.astype(np.float32))

    def identity(points: np.ndarray) -> np.ndarray:
        return points

    # A lift needs the gripper held closed for several steps: how often one step opens it there.
    closed = actions[:, -1] > 0
    subsets = [(slice(None), "")] + [(closed, ", expert gripper closed")] * (int(closed.sum()) >= 2)
    steps = []
    for origins, which in subsets:
        for log_std in args.log_stds:
            sigma = float(np.exp(log_std))
            latent = step_effect(decode, units[origins], sigma, args.steps_per_latent, rng, low, high)
            physical = step_effect(identity, np.clip(actions[origins], low, high), sigma, args.steps_per_latent, rng, low, high)
            steps += [(f"latent{which}", latent), (f"physical{which}", physical)]

    d_z, d_a, n = units.shape[1], actions.shape[1], args.box_samples
    q_low, q_high = np.quantile(units, 0.01, axis=0), np.quantile(units, 0.99, axis=0)
    expert_low, expert_high = np.quantile(actions, 0.01, axis=0), np.quantile(actions, 0.99, axis=0)
    ppo_sigma = float(np.exp(args.log_stds[0]))
    latent_sets = {
        "unit box, uniform": rng.uniform(-1, 1, (n, d_z)),
        "annotated 1-99% range, uniform": rng.uniform(q_low, q_high, (n, d_z)),
        "Gaussian fitted to the annotated latents": rng.multivariate_normal(units.mean(0), np.cov(units, rowvar=False), n),
        f"latent PPO's initial policy, N(0, {ppo_sigma:.2f}^2)": rng.normal(0.0, ppo_sigma, (n, d_z)),
        "the annotated latents (the decoder's fit)": units,
    }
    physical_sets = {
        f"physical PPO's initial policy, N(0, {ppo_sigma:.2f}^2)": rng.normal(0.0, ppo_sigma, (n, d_a)),
        "physical box, uniform": rng.uniform(low, high, (n, d_a)),
    }
    decoded_sets = {name: np.clip(decode(np.clip(points, -1, 1)), low, high) for name, points in latent_sets.items()}
    decoded_sets |= {name: np.clip(points, low, high) for name, points in physical_sets.items()}  # the physical box's own
    off_data = {"the annotated latents (to the nearest other)": neighbour_spacing(units)}
    for log_std in args.log_stds:
        sigma = float(np.exp(log_std))
        stepped = np.clip(units + rng.normal(0.0, sigma, units.shape), -1, 1)
        off_data[f"one step of sigma {sigma:.2f} from them"] = nearest_distances(stepped, units)
    for name in ("unit box, uniform", f"latent PPO's initial policy, N(0, {ppo_sigma:.2f}^2)"):
        off_data[name] = nearest_distances(np.clip(latent_sets[name], -1, 1), units)
    rows = [
        ReachRow(name, decoded, bin_coverage(decoded, low, high, args.bins),
                 bin_coverage(decoded, expert_low, np.maximum(expert_high, expert_low + 1e-6), args.bins),
                 nearest_distances(actions, decoded))
        for name, decoded in decoded_sets.items()
    ]  # fmt: skip
    analysis = Analysis(
        pairs=len(units),
        episodes=int(np.unique(pairs.episode).size),
        spread=spread,
        outside_range=float(np.mean((latents < below) | (latents > above))),
        steps=steps,
        off_data=off_data,
        reach=rows,
        expert_actions=actions,
        expert_central=(expert_low, expert_high),
        decoded_centre=np.clip(decode(np.zeros((1, d_z))), low, high)[0],
        sigma_ratio=ppo_sigma / float(np.median(spread.std)),
        decoded_mse=float(np.mean((np.clip(decode(units), low, high) - actions) ** 2)),
    )
    if args.basis_variances:
        measure_basis_boxes(args, analysis, decoder, units, low, high)
    return analysis


def measure_basis_boxes(args: Args, analysis: Analysis, decoder, units: np.ndarray, low, high) -> None:
    """Section 4: a LatentBasis per ``--basis-variances`` and section 2's steps in it and in the unit box
    (with a generator of their own, so that sections 1-3 draw what they drew without them)."""
    import torch

    from latent_gym.decoders import fit_latent_basis
    from latent_gym.rl.latent_analysis import bin_coverage, nearest_distances, step_effect

    rng = np.random.default_rng(args.seed + 1)
    actions = analysis.expert_actions
    closed = actions[:, -1] > 0
    expert_low, expert_high = analysis.expert_central

    def steps_in(box: str, origins: np.ndarray, to_unit, act) -> list[BoxSteps]:
        measured = []
        for log_std in args.log_stds:
            sigma = float(np.exp(log_std))
            effect = step_effect(act, origins, sigma, args.steps_per_latent, rng, low, high)
            in_closed = (
                step_effect(act, origins[closed], sigma, args.steps_per_latent, rng, low, high) if closed.sum() >= 2 else None
            )
            stepped = np.clip(origins + rng.normal(0.0, sigma, origins.shape), -1, 1).astype(np.float32)
            raw, mapped = to_unit(stepped, False), to_unit(stepped, True)
            measured.append(BoxSteps(box, effect, in_closed, nearest_distances(mapped, units), float(np.mean(raw != mapped))))
        return measured

    def decode(points: np.ndarray) -> np.ndarray:
        return decoder.decode(points.astype(np.float32))

    analysis.unit_steps = steps_in("unit box", units, lambda points, clip: points, decode)
    for threshold in args.basis_variances:
        basis = fit_latent_basis(units, explained_variance=threshold, stds=args.basis_stds)

        def to_unit(points: np.ndarray, clip: bool, basis=basis) -> np.ndarray:
            with torch.no_grad():
                return basis(torch.from_numpy(np.asarray(points, np.float32)), clip=clip).numpy()

        def act(points: np.ndarray, basis=basis) -> np.ndarray:
            return decoder.decode(basis.unit_from_action(points))

        unclipped = (units - basis.mean.numpy()) @ basis.components.numpy().T / basis.scales.numpy()
        origins = basis.action_from_unit(units)
        projected = basis.unit_from_action(origins)
        name = f"PCA box {threshold:.0%} (k {basis.dimension})"
        analysis.boxes.append(BasisBox(
            threshold=threshold, dimension=basis.dimension, kept=float(basis.explained_variance.sum()),
            outside_box=float(np.mean(np.abs(unclipped) > 1)), projection_off_data=nearest_distances(projected, units),
            projection_mse=float(np.mean((np.clip(decode(projected), low, high) - actions) ** 2)),
            steps=steps_in(name, origins, to_unit, act),
        ))  # fmt: skip
        n, k, sigma = args.box_samples, basis.dimension, float(np.exp(args.log_stds[0]))
        if threshold == args.basis_variances[-1] and closed.sum() >= 2:
            analysis.direction_flips = direction_flips(decoder, basis, origins[closed], sigma, rng)
        for label, points in ((f"{name}, uniform", rng.uniform(-1, 1, (n, k))),
                              (f"{name}, latent PPO's initial policy, N(0, {sigma:.2f}^2)", rng.normal(0.0, sigma, (n, k)))):  # fmt: skip
            decoded = np.clip(act(np.clip(points, -1, 1).astype(np.float32)), low, high)
            analysis.reach.append(ReachRow(label, decoded, bin_coverage(decoded, low, high, args.bins),
                                           bin_coverage(decoded, expert_low, np.maximum(expert_high, expert_low + 1e-6), args.bins),
                                           nearest_distances(actions, decoded)))  # fmt: skip


def direction_flips(
    decoder, basis, origins: np.ndarray, sigma: float, rng, directions: int = 6
) -> list[tuple[float, float, float]]:
    """For each of the leading ``directions`` of ``basis``: a step of std ``sigma`` along it alone
    from ``origins`` (box actions) and one of the noise an isotropic unit-box step of ``sigma`` has
    along it (``sigma / scale`` in the box); the share of each that flips the decoded gripper's sign."""
    start = decoder.decode(basis.unit_from_action(origins))[:, -1] > 0
    scales = basis.scales.numpy()
    rows = []
    for index in range(min(directions, basis.dimension)):
        shares = []
        for std in (sigma, sigma / scales[index]):
            stepped = origins.copy()
            stepped[:, index] = np.clip(stepped[:, index] + rng.normal(0.0, std, len(origins)), -1, 1)
            shares.append(float(np.mean((decoder.decode(basis.unit_from_action(stepped))[:, -1] > 0) != start)))
        rows.append((float(scales[index] / basis.config.stds), *shares))
    return rows


# ------------------------------------------------------------------------------ report
def numbers(values, digits: int = 2) -> str:
    return " ".join(f"{value:.{digits}f}" for value in values)


def report_lines(args: Args, analysis: Analysis, names: tuple[str, ...], sources: tuple[Path, Path, Path], argv) -> list[str]:
    from latent_gym.provenance import provenance_line

    spread, d_z = analysis.spread, len(analysis.spread.std)
    widths = spread.high - spread.low
    centre = ", ".join(f"{name} {value:+.2f}" for name, value in zip(names, analysis.decoded_centre))
    expert_mean = ", ".join(f"{name} {value:+.2f}" for name, value in zip(names, analysis.expert_actions.mean(0)))
    lam, decoder, data = sources
    lines = [
        f"# The latent action space of the RL benchmark, measured ({args.task})",
        "",
        provenance_line(["benchmarks/latent_space_analysis.py", *argv]),
        "",
        f"LAM `{lam}`, decoder `{decoder}`, annotated latents: the LAM's IDM on every frame pair of `{data}` "
        f"({analysis.pairs} pairs of {analysis.episodes} episodes), mapped into the decoder's unit box (`unit_from_latent`, the action an agent in "
        "`LatentActionSpace` takes for them). Uniform in the box would give std 0.58 per dimension and a participation "
        f"ratio and effective rank of {d_z}.",
        "",
        "## 1. The annotated expert latents in the unit box",
        "",
        "| d_z | per-dim std (min / median / max) | per-dim range width (min / median / max) | outside the decoder's range "
        "| participation ratio | effective rank | PCA components for 90 / 95 / 99% | top 5 explained variance |",
        "|---|---|---|---|---|---|---|---|",
        f"| {d_z} | {numbers(np.quantile(spread.std, [0, 0.5, 1]))} | {numbers(np.quantile(widths, [0, 0.5, 1]))} | "
        f"{analysis.outside_range:.1%} | {spread.participation_ratio:.2f} | {spread.effective_rank:.2f} | "
        f"{spread.components_for(0.9)} / {spread.components_for(0.95)} / {spread.components_for(0.99)} | "
        f"{numbers(spread.explained_variance[:5])} |",
        "",
        f"PPO's initial std {np.exp(args.log_stds[0]):.2f} is {analysis.sigma_ratio:.1f}x the median per-dimension std "
        f"of the annotated latents. decode(0), where latent PPO's initial policy is centred: {centre} (the expert's mean "
        f"action: {expert_mean}). A step of std sigma in the box has norm about sigma sqrt(d_z) = "
        f"{np.exp(args.log_stds[0]) * np.sqrt(d_z):.2f} at PPO's std; the annotated latents' whole spread, "
        f"sqrt(trace of their covariance), is {np.sqrt(np.sum(spread.std**2)):.2f}.",
        "",
        "How far from the annotated latents the agent acts (distance in the unit box to the nearest annotated latent; "
        "the decoder was fitted on those alone):",
        "",
        "| latents | median distance | 90th pct. |",
        "|---|---|---|",
        *(f"| {name} | {np.median(values):.2f} | {np.quantile(values, 0.9):.2f} |" for name, values in analysis.off_data.items()),
        "",
        "## 2. One Gaussian exploration step, in the latent and in the physical box",
        "",
        f"From every annotated latent (latent) and every expert action (physical), {args.steps_per_latent} steps "
        "x + eps, eps ~ N(0, sigma^2 I), clipped to the box as the wrappers and SB3 do; displacement = the "
        "(bound-clipped) physical action after the step minus the one before. Directions: participation ratio of "
        f"the displacements' covariance ({len(names)} for isotropic steps).",
        "",
        f"| box | sigma | median / 90th pct. ‖Δa‖ | RMS Δa per dim ({' '.join(names)}) | directions | coordinates clipped "
        "| steps with a clipped coordinate | decoded coordinates at the bounds | gripper sign flips |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for box, effect in analysis.steps:
        norms = effect.norms
        lines.append(
            f"| {box} | {effect.sigma:.2f} | {np.median(norms):.3f} / {np.quantile(norms, 0.9):.3f} | "
            f"{numbers(effect.per_dim_rms, 3)} | {effect.participation_ratio:.2f} | {effect.input_clip_fraction:.1%} | "
            f"{effect.clipped_step_fraction:.1%} | {effect.action_saturation_fraction:.1%} | {effect.sign_flip_fraction[-1]:.1%} |"
        )
    expert_low, expert_high = analysis.expert_central
    lines += [
        "",
        "## 3. What the decoder reaches",
        "",
        f"{args.box_samples:,} points per set, decoded and clipped to the physical bounds (the physical rows are "
        f"the physical box's own). Coverage: share of {args.bins} equal bins of an interval holding at least one "
        f"action, per action dimension ({' '.join(names)}); the expert's 1-99% range per dimension: "
        f"{', '.join(f'{name} [{lo:+.2f}, {hi:+.2f}]' for name, lo, hi in zip(names, expert_low, expert_high))}. "
        f"Distance: from each of the {analysis.pairs} expert actions to the nearest action of the set.",
        "",
        "| set | coverage of [-1, 1] per dim | coverage of the expert's range (mean over dims) | 1-99% range of the "
        f"gripper | expert actions within {args.near} | median distance |",
        "|---|---|---|---|---|---|",
    ]
    for row in analysis.reach:
        gripper = np.quantile(row.actions[:, -1], [0.01, 0.99])
        lines.append(
            f"| {row.name} | {numbers(row.box_coverage)} | {row.expert_coverage.mean():.2f} | "
            f"[{gripper[0]:+.2f}, {gripper[1]:+.2f}] | {np.mean(row.expert_distances <= args.near):.0%} | "
            f"{np.median(row.expert_distances):.3f} |"
        )
    if analysis.boxes:
        lines += basis_lines(args, analysis)
    lines += ["", f"![the latent space, measured]({args.name}.png)", ""]
    return lines


def basis_lines(args: Args, analysis: Analysis) -> list[str]:
    """Section 4: the PCA boxes, what they keep of the annotated latents, and section 2's steps in them."""
    lines = [
        "",
        "## 4. The PCA box: the agent acts along the annotated latents' principal directions",
        "",
        f"`LatentBasis` fitted to the {analysis.pairs} annotated latents in the unit box (`fit_latent_basis`, "
        f'`LatentActionSpace(..., basis=...)`, `PPOConfig(latent_box="pca")`): an action in [-1, 1]^k moves '
        f"{args.basis_stds:g} standard deviations of the data per unit along each of the top k principal directions, "
        "mapped back into the unit box and clipped to the annotated range there. An annotated latent's action in the box "
        "is its projection on those directions (clipped to [-1, 1]); decoding that point instead of the latent costs "
        f"what the table's MSE says (the decoder's own MSE on the annotated latents: {analysis.decoded_mse:.3f}; "
        "its held-out MSE and the mean-action baseline are the decoder's fit report's).",
        "",
        "| box | k | variance kept | annotated coordinates outside [-1, 1] | MSE of the decoded projections against the "
        "expert's actions | projections' distance to the nearest annotated latent, median / 90th pct. |",
        "|---|---|---|---|---|---|",
        f"| unit box | {len(analysis.spread.std)} | 100% | 0.0% | {analysis.decoded_mse:.3f} | 0.00 / 0.00 |",
    ]
    for box in analysis.boxes:
        distances = box.projection_off_data
        lines.append(
            f"| PCA box {box.threshold:.0%} | {box.dimension} | {box.kept:.1%} | {box.outside_box:.1%} | {box.projection_mse:.3f} | "
            f"{np.median(distances):.2f} / {np.quantile(distances, 0.9):.2f} |"
        )
    lines += [
        "",
        f"Section 2's steps (x + eps, eps ~ N(0, sigma^2 I) in the box the agent acts in, {args.steps_per_latent} per annotated "
        "latent, clipped to the box) from every annotated latent's action in each box. Distance: in the unit box, from the "
        "stepped latent to the nearest annotated latent (their own spacing, section 1: "
        f"{np.median(analysis.off_data['the annotated latents (to the nearest other)']):.2f}); range-clipped: the stepped "
        "latents' unit-box coordinates the basis clipped to the annotated range.",
        "",
        "| box | sigma | distance to the nearest annotated latent, median / 90th pct. | median / 90th pct. ‖Δa‖ | directions "
        "| coordinates clipped to the box | steps with a clipped coordinate | range-clipped coordinates | decoded coordinates "
        "at the bounds | gripper sign flips: all / where the expert closes it |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    by_sigma = [analysis.unit_steps, *(box.steps for box in analysis.boxes)]
    for index in range(len(args.log_stds)):
        for steps in by_sigma:
            row = steps[index]
            effect, norms, distances = row.effect, row.effect.norms, row.off_data
            closed = "-" if row.closed is None else f"{row.closed.sign_flip_fraction[-1]:.1%}"
            lines.append(
                f"| {row.box} | {effect.sigma:.2f} | {np.median(distances):.2f} / {np.quantile(distances, 0.9):.2f} | "
                f"{np.median(norms):.3f} / {np.quantile(norms, 0.9):.3f} | {effect.participation_ratio:.2f} | "
                f"{effect.input_clip_fraction:.1%} | {effect.clipped_step_fraction:.1%} | {row.range_clip_fraction:.1%} | "
                f"{effect.action_saturation_fraction:.1%} | {effect.sign_flip_fraction[-1]:.1%} / {closed} |"
            )
    if analysis.direction_flips:
        sigma = float(np.exp(args.log_stds[0]))
        lines += [
            "",
            f"Where the gripper lives: a step along one principal direction alone, from the latents where the expert closes "
            f"the gripper, at PPO's initial std {sigma:.2f} in the PCA box ({args.basis_stds:g} x {sigma:.2f} of the data's std "
            f"there) and at the std a unit-box step of {sigma:.2f} has along that direction ({sigma:.2f} in the unit box); "
            "share of the steps that flip the decoded gripper:",
            "",
            "| direction | its std in the unit box | flips, PCA box step | flips, unit-box step |",
            "|---|---|---|---|",
            *(
                f"| {index} | {std:.2f} | {whitened:.1%} | {isotropic:.1%} |"
                for index, (std, whitened, isotropic) in enumerate(analysis.direction_flips, start=1)
            ),
        ]
    return lines


def plot(analysis: Analysis, names: tuple[str, ...], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spread = analysis.spread
    figure, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    order = np.argsort(spread.std)[::-1]
    axis = axes[0, 0]
    axis.bar(np.arange(len(order)), spread.std[order], color="tab:orange", label="annotated latents")
    for box, effect in analysis.steps:
        if box == "latent":  # the exploration std next to the data's
            axis.axhline(effect.sigma, color="black", ls="--", lw=1)
            axis.text(len(order) - 0.5, effect.sigma, f" sigma {effect.sigma:.2f}", va="bottom", ha="right", fontsize=8)
    axis.axhline(1 / np.sqrt(3), color="tab:gray", ls=":", label="uniform in the box")
    axis.set(xlabel="latent dimension (by std)", ylabel="std in the unit box",
             title=f"1. per-dimension std (participation ratio {spread.participation_ratio:.1f})")  # fmt: skip
    axis.legend(fontsize=8)
    axis = axes[0, 1]
    components = np.arange(1, len(spread.explained_variance) + 1)
    axis.plot(components, np.cumsum(spread.explained_variance), marker=".", color="tab:orange", label="annotated latents")
    axis.plot(components, components / len(components), color="tab:gray", ls=":", label="uniform in the box")
    axis.set(xlabel="principal components", ylabel="explained variance", ylim=(0, 1.02), title="1. PCA of the annotated latents")
    axis.legend(fontsize=8)
    axis = axes[1, 0]
    top = max(float(np.quantile(effect.norms, 0.995)) for _, effect in analysis.steps)
    sigmas = (analysis.steps[0][1].sigma, analysis.steps[-1][1].sigma)  # PPO's and the clone's
    shown = [(box, effect) for box, effect in analysis.steps if box in ("latent", "physical") and effect.sigma in sigmas]
    for (box, effect), colour in zip(shown, ("tab:orange", "tab:blue", "gold", "lightblue")):
        axis.hist(effect.norms, bins=60, range=(0, top), histtype="step", lw=1.5, color=colour, density=True,
                  label=f"{box}, sigma {effect.sigma:.2f}")  # fmt: skip
    axis.set(xlabel="‖Δa‖ of one exploration step", ylabel="density", title="2. what a Gaussian step does to the action")
    axis.legend(fontsize=8)
    axis = axes[1, 1]
    reach = [row for row in analysis.reach if ("uniform" not in row.name or "unit box" in row.name) and "PCA box" not in row.name]
    expert = np.quantile(analysis.expert_actions, [0.01, 0.99], axis=0)
    rows = [("expert actions", expert), *((row.name, np.quantile(row.actions, [0.01, 0.99], axis=0)) for row in reach)]
    colours = plt.cm.tab10(np.arange(len(rows)))
    for index, ((label, (lo, hi)), colour) in enumerate(zip(rows, colours)):
        offset = (index - (len(rows) - 1) / 2) * 0.8 / len(rows)
        axis.hlines(np.arange(len(names)) + offset, lo, hi, color=colour, lw=3, label=label)
    axis.set_yticks(np.arange(len(names)), names)
    axis.invert_yaxis()
    axis.set(xlim=(-1.05, 1.05), xlabel="1-99% range of the action", title="3. what the decoder reaches")
    figure.legend(*axis.get_legend_handles_labels(), fontsize=8, loc="lower center", ncol=3)
    figure.tight_layout(rect=(0, 0.08, 1, 1))
    figure.savefig(out, dpi=110)
    plt.close(figure)


# ------------------------------------------------------------------------------ main
def main(args: Args, argv: list[str]) -> int:
    import gymnasium as gym
    import torch

    import latent_gym  # noqa: F401  (registers the ids)
    from latent_gym.data import load_episodes
    from latent_gym.decoders import encode_episode_pairs, load_decoder
    from latent_gym.lam import load

    torch.set_num_threads(args.threads)  # a shared CPU: torch's default oversubscribes it
    sources = latent_space(args)
    lam_dir, decoder_dir, data_dir = sources
    lam, decoder = load(lam_dir), load_decoder(decoder_dir)
    if not callable(getattr(decoder, "unit_from_latent", None)):
        raise TypeError(f"the analysis needs the decoder's latent range (unit_from_latent); {type(decoder).__name__} has none")
    pairs = encode_episode_pairs(lam, load_episodes(data_dir), progress=False)
    env = gym.make(task_id(args.task), obs_type="state")
    low, high = env.action_space.low, env.action_space.high
    env.close()
    analysis = analyse(args, decoder, pairs, low, high)
    names = action_names(args.task, pairs.actions.shape[1])
    results = Path(args.results_dir)
    results.mkdir(parents=True, exist_ok=True)
    plot(analysis, names, results / f"{args.name}.png")
    path = results / f"{args.name}.md"
    path.write_text("\n".join(report_lines(args, analysis, names, sources, argv)))
    print(f"wrote {path} and {results / f'{args.name}.png'}", flush=True)
    return 0


if __name__ == "__main__":
    import sys

    from latent_gym.cli import parse_script_args
    from latent_gym.stops import run_until_stopped

    parsed = parse_script_args(Args, flags=FLAGS)
    raise SystemExit(run_until_stopped("latent_space_analysis.py", lambda: main(parsed, sys.argv[1:])))
