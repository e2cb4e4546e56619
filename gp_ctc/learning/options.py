"""Settings of the learning scenarios, and the physically scaled GP prior for learning online."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..arms.pairs import ArmPair, training_box
from ..arms.robot import RobotModel
from ..arms.sources import LearningDefaults
from ..errors import InputError
from ..scenarios import RunConfig
from ..sim.control import DEFAULT_GP_QUERY, GP_QUERIES
from ..sim.estimation import DEFAULT_HALF_WINDOW
from .basis import BASES
from .dataset import DEFAULT_RELATIVE_NOISE
from .rigid_body_mean import PRIOR_MEANS

__all__ = ["DEFAULT_PRIOR_MEAN", "PRIOR_MEANS", "RESIDUAL_BASES", "TRAINING_DATA", "LearningOptions",
           "residual_prior"]

RESIDUAL_BASES = (*BASES, "combined")
"""Values of ``residual_basis``: one GP basis, or both combined (offline fits)."""

DEFAULT_PRIOR_MEAN = "rigid_body+friction"
"""The offline fits' prior mean when none is asked for: on every arm measured (ten arms of
example-robot-data, seeds 0–4, rigid and typical plants; RESULTS.md *arms*) it gave no joint
below the nominal model and ≥ 3× on every joint, where the GPs alone gave joints of 0.14×
(docs/uncertainty.md). The report's model is ``zero`` (``gp-ctc reproduce`` asks for it)."""
TRAINING_DATA = ("logs", "model")


@dataclass(frozen=True)
class LearningOptions:
    """Settings of the GP scenarios (``RunConfig.options`` overrides any of them).

    Attributes:
        feature: GP input map, ``periodic`` ([sin q, cos q, q̇, q̈]), ``raw`` ([q, q̇, q̈]) or
            ``auto``: periodic when a joint's training range exceeds 2π (it wraps), else raw.
            None: the arm's ``LearningDefaults.feature``.
        n_trajectories: Random training trajectories (4 segments each); None: the arm's
            ``LearningDefaults.trajectories_per_joint`` times its joint count.
        crossing_time: Speed of the random training motions: no joint moves faster on average
            than crossing its whole training-box range in this many seconds [s]. None: the
            arm's ``LearningDefaults.crossing_time``.
        sample_dt: Sampling period of the training data along each trajectory [s].
        training_data: Offline fits: ``logs`` (run the nominal controller on the real plant
            along each training motion, record the sensors, estimate q̇, q̈ and form the
            targets, as with a real arm's logs) or ``model`` (the model difference
            ID_real − ID_nominal at the desired states plus noise, the report's idealisation).
            None: ``logs`` under encoder sensing, ``model`` under ideal sensing.
        half_window: Savitzky–Golay half window L of the offline target estimates from logs
            [samples] (encoder sensing).
        relative_noise: Torque-measurement noise std of the training data, relative to each
            joint's RMS nominal torque (see ``dataset.DEFAULT_RELATIVE_NOISE``).
        n_test_trajectories: Held-out random trajectories (the test nMSE, the held-out-log
            check and the std calibration). None: the arm's ``LearningDefaults.test_trajectories``.
        em_starts: Offline fits: how many of the best multi-start pilots each run the full EM
            fit, the highest final objective kept (``FitOptions(em_starts=...)``). None: the arm's
            ``LearningDefaults.em_starts``.
        objective: Hyperparameter objective, ``dtc`` (report eq. 20, the default here) or
            ``vfe`` (eq. 37); the measurements behind the choice are in docs/design-choices.md
            (``benchmarks/bench_choices.py``).
        prior_mean: Offline fits: ``rigid_body+friction`` (None: the default,
            :data:`DEFAULT_PRIOR_MEAN`; the regressor below with per-joint viscous and Coulomb
            columns), ``zero`` (the GPs alone, the report's model) or
            ``rigid_body``: the rigid-body regressor Δu = Y(q, q̇, q̈) Δπ fitted by least squares
            under the GPs (:class:`~gp_ctc.learning.rigid_body_mean.RigidBodyMean`). A mismatch of masses,
            COMs and inertias, as on every randomly perturbed URDF arm here, lies wholly in its
            span, so the GPs are left what a real arm adds (friction, flexibility) or, on the
            2R, the changed link lengths; docs/any-arm.md.
        calibrate_std: Offline fits with held-out logs: scale each GP's std on them
            (:mod:`~gp_ctc.learning.calibration`; the default). False keeps the std as fitted:
            wider on most arms, so a more conservative tracking-error bound, and a predictive
            band that holds more than the held-out targets need (docs/uncertainty.md).
        gp_query: Where the controller evaluates the GPs: ``desired_velocity`` ((q, q̇_d, v):
            the measured position, the desired velocity, the commanded acceleration; the
            default), ``measured`` ((q, q̂̇, v), q̂̇ a Kalman estimate with encoder sensing; the
            report's setting) or ``desired`` ((q_d, q̇_d, q̈_d): a pure feedforward). GPs with a
            short lengthscale on their joint's velocity (friction near q̇ = 0) turn the
            estimate's noise into torque jitter (docs/plant.md); GPs evaluated at v change the
            loop's gain through ∂μ/∂v (docs/uncertainty.md).
        residual_basis: Offline fits: what the GPs learn, ``torque`` (Δu [N m], the report's),
            ``acceleration`` (M̂(q)⁻¹ Δu [rad/s²], the tracking loop's own drive, mapped back
            through M̂(q); :mod:`gp_ctc.learning.basis`), or ``combined`` (both, combined by
            their posteriors' precisions in the acceleration space;
            :mod:`gp_ctc.learning.combined`); docs/uncertainty.md.
        online_half_window: Online: the fixed-lag smoother's half window L [samples]: a target
            for step k − L is formed at step k (encoder sensing). 15 (15 ms), shorter than the
            offline 25: over seeds 0–19 of gp-online the worst joint went from 8.9× to 13.2× and
            the median from 17.4× to 22.5× (noisier targets, but the learner sees a new region
            10 ms sooner; docs/gp-notes.md).
        online_update_every: Online: learn from one measured sample every this many steps.
        online_window: Online: recent samples kept for the GP statistics.
        online_reoptimize_every: Online: updates between hyperparameter re-optimisations on
            the window (the report's online setting: 200); 0 (the default) keeps the
            physically scaled hyperparameters of :func:`residual_prior`. On gp-online (2R,
            encoder sensing) re-optimising every 200 updates made the worst joint over seeds
            0-19 7.2× instead of 19.9× (median 22.5× against 20.5×), over seeds 20-39 10.0×
            instead of 19.2×: a 2 s window of one motion does not pin down ten hyperparameters,
            and the optimum lands on the bounds' corners that differ from one re-optimisation
            to the next (docs/gp-notes.md).
        online_reoptimize: Online: where they run (``OnlineOptions.reoptimize``):
            ``background`` (a worker process; the result is swapped in between two control
            steps, at the earliest ``online_reoptimize_delay`` updates later, so the loop's
            per-step work stays bounded), ``deferred`` (the deterministic stand-in: computed in
            the loop, applied exactly that many updates later) or ``inline`` (inside the update
            that is due: the loop stalls for the whole optimisation, ~10–100 ms).
        online_reoptimize_delay: Online: updates from a re-optimisation's start to its
            application (50 updates = 250 ms at the default rate; a job takes ~10–50 ms of the
            worker's time, and the simulation runs several times faster than real time, so a
            shorter delay leaves background results late and thus unlike deferred ones).
        online_spread: Online: spread the learning work over the control steps instead of
            doing a sample's updates in the step that forms it: a queue of work items, of which
            each step does ⌈backlog / online_update_every⌉ (``learning.online``): ``stages``
            (one stage of a GP update at a time: the ordinary update is one stage of ~0.1 ms;
            an insertion, a deletion, a re-optimisation's submission and each 50 window points
            of a refactorisation add one), ``joints`` (one joint's whole update at a time) or
            ``off``. The same models up to rounding, each joint's a few steps later. None:
            ``stages``, or ``off`` with ``inline`` re-optimisation.
        online_passes: Online: how many times the reference trajectory is run in a row.
        online_novelty: Online: insert a sample whose GP prior variance given the active set
            exceeds this fraction of the signal variance, even if its error is small. 0.01
            (chosen on seeds 5–9, docs/gp-notes.md): the active sets grow to ~25 points
            instead of ~10, and the commanded accelerations stay inside what they cover.
        q_noise, dq_noise, ddq_noise: Online measurement noise std [rad, rad/s, rad/s^2].
    """

    feature: str | None = None
    n_trajectories: int | None = None
    crossing_time: float | None = None
    em_starts: int | None = None
    sample_dt: float = 0.02
    training_data: str | None = None
    half_window: int = DEFAULT_HALF_WINDOW
    online_half_window: int = 15
    relative_noise: float = DEFAULT_RELATIVE_NOISE
    n_test_trajectories: int | None = None
    objective: str = "dtc"
    prior_mean: str | None = None
    calibrate_std: bool = True
    gp_query: str = DEFAULT_GP_QUERY
    residual_basis: str = "torque"
    online_update_every: int = 5
    online_window: int = 400
    online_reoptimize_every: int = 0
    online_reoptimize: str = "background"
    online_reoptimize_delay: int = 50
    online_spread: str | None = None
    online_passes: int = 1
    online_novelty: float = 0.01
    q_noise: float = 1e-5
    dq_noise: float = 1e-3
    ddq_noise: float = 0.02

    def resolved(self, arms: ArmPair | RobotModel, sensing: str = "ideal") -> LearningOptions:
        """These options with None / ``auto`` settings decided from the (nominal) arm's learning
        defaults and the run's ``sensing`` (``ideal`` or ``encoder``)."""
        nominal = arms.nominal if isinstance(arms, ArmPair) else arms
        arm = nominal.source.learning if nominal.source is not None else LearningDefaults()
        feature = arm.feature if self.feature is None else self.feature
        if feature == "auto":
            lo, hi = training_box(nominal)
            feature = "periodic" if np.any(hi - lo > 2 * np.pi) else "raw"
        n_traj = self.n_trajectories
        if n_traj is None:
            n_traj = arm.trajectories_per_joint * nominal.nv
        crossing = arm.crossing_time if self.crossing_time is None else self.crossing_time
        if not crossing > 0:
            raise InputError(f"crossing_time must be > 0 seconds, got {crossing}")
        prior_mean = DEFAULT_PRIOR_MEAN if self.prior_mean is None else self.prior_mean
        if prior_mean not in PRIOR_MEANS:
            raise InputError(f"unknown prior_mean '{prior_mean}'; choose from {PRIOR_MEANS}")
        starts = arm.em_starts if self.em_starts is None else self.em_starts
        if starts < 1:
            raise InputError(f"em_starts must be >= 1, got {starts}")
        n_test = arm.test_trajectories if self.n_test_trajectories is None else self.n_test_trajectories
        if n_test < 1:
            raise InputError(f"n_test_trajectories must be >= 1, got {n_test}")
        if self.residual_basis not in RESIDUAL_BASES:
            raise InputError(f"unknown residual_basis '{self.residual_basis}'; choose from "
                             f"{RESIDUAL_BASES}")
        if self.gp_query not in GP_QUERIES:
            raise InputError(f"unknown gp_query '{self.gp_query}'; choose from {GP_QUERIES}")
        if not isinstance(self.calibrate_std, bool):
            raise InputError(f"calibrate_std must be true or false, got {self.calibrate_std!r}")
        data = self.training_data or ("model" if sensing == "ideal" else "logs")
        if data not in TRAINING_DATA:
            raise InputError(f"unknown training_data '{data}'; choose from {TRAINING_DATA}")
        for name in ("half_window", "online_half_window"):
            if getattr(self, name) < 2:
                raise InputError(f"{name} must be >= 2 samples, got {getattr(self, name)}")
        return dataclasses.replace(self, feature=feature, n_trajectories=n_traj, training_data=data,
                                   crossing_time=crossing, em_starts=starts, prior_mean=prior_mean,
                                   n_test_trajectories=n_test)

    @classmethod
    def from_config(cls, config: RunConfig) -> LearningOptions:
        """Defaults overridden by ``config.options``; unknown keys are an error."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(config.options) - known)
        if unknown:
            raise InputError(f"unknown scenario options {unknown}; known: {sorted(known)}")
        return cls(**config.options)


def residual_prior(arms: ArmPair, feature: str, opts: LearningOptions) -> tuple[list, list]:
    """Physically scaled GP hyperparameters and bounds per joint, for learning from no data.

    Δu = ΔM(q) q̈ + Δc(q, q̇) + Δg(q) is linear in q̈ and quadratic in q̇, so its lengthscales
    in q̇ and q̈ must exceed the ranges of those inputs: 1.6 (hi − lo) [rad/s] for velocities and
    3.2 (hi − lo) [rad/s^2] for accelerations (hi − lo: the training box). Shorter ones make the
    GP revert to zero as soon as the commanded acceleration v leaves the measured q̈, which
    feeds back into a larger error. Positions: 1 for sin/cos features, half the box for raw.
    Signal std: 15 % of the joint's largest nominal gravity torque over the box (a 10–20 %
    parameter mismatch). Noise std: the acceleration noise through M(q)'s diagonal plus the
    relative torque noise of the largest gravity torque. Bounds keep re-optimisation on a short
    window near these scales: lengthscales × [1, 3], signal variance × [1/100, 4], noise
    variance × [1/10, 10].

    Returns:
        (params, param_bounds), one dict per joint each.
    """
    model = arms.nominal
    lo, hi = training_box(model)
    pos = np.ones(2 * model.nv) if feature == "periodic" else 0.5 * (hi - lo)
    lengthscales = np.concatenate([pos, 1.6 * (hi - lo), 3.2 * (hi - lo)])
    rng = np.random.default_rng(0)
    qs = rng.uniform(lo, hi, size=(64, model.nv))
    g_max = np.abs([model.gravity(q) for q in qs]).max(axis=0)
    m_diag = np.diag(model.mass_matrix(0.5 * (lo + hi)))
    noise = (opts.ddq_noise * m_diag) ** 2 + (opts.relative_noise * g_max) ** 2
    params, bounds = [], []
    for j in range(model.nv):
        signal = float((0.15 * g_max[j]) ** 2 + 1e-6)
        params.append({"lengthscales": lengthscales, "signal_var": signal,
                       "noise_var": float(noise[j])})
        bounds.append({"lengthscales": (lengthscales, 3.0 * lengthscales),
                       "signal_var": (signal / 100, signal * 4),
                       "noise_var": (noise[j] / 10, noise[j] * 10)})
    return params, bounds
