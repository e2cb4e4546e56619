"""Grouped SparseGP settings (fitting, online) and the conditional-variance floors."""

from __future__ import annotations

from dataclasses import dataclass, fields

from ..errors import InputError

__all__ = ["MIN_COND_VAR", "REOPTIMIZE_MODES", "SELECTION_MIN_COND_VAR", "FitOptions", "OnlineOptions"]

MIN_COND_VAR = 1e-8
"""Default of :attr:`OnlineOptions.min_cond_var`: an online point whose prior variance given the
active set is below this fraction of ``signal_var`` is a near-duplicate and is not inserted."""

SELECTION_MIN_COND_VAR = 1e-10
"""The same floor for batch greedy selection (:func:`~gp_ctc.gp.selection.greedy_max_error`).

Lower than :data:`MIN_COND_VAR`: selection only has to skip exact duplicates of active points,
while online insertion also keeps the incrementally updated factors well conditioned. Fitted
models depend on both values, so they are kept apart (see docs/gp-notes.md)."""

REOPTIMIZE_MODES = ("inline", "background", "deferred")
"""Values of :attr:`OnlineOptions.reoptimize`."""


def _coerce(obj, kinds: dict[str, type]) -> None:
    """Convert the fields of a frozen dataclass to their types (None stays None)."""
    for name, kind in kinds.items():
        value = getattr(obj, name)
        if value is None:
            continue
        try:
            object.__setattr__(obj, name, kind(value))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{type(obj).__name__}: {name} must be of type {kind.__name__}, "
                             f"got {value!r}") from exc


def _require(ok: bool, cls: type, message: str) -> None:
    """Raise :class:`InputError` naming the options class unless ``ok``."""
    if not ok:
        raise InputError(f"{cls.__name__}: {message}")


@dataclass(frozen=True)
class FitOptions:
    """How :meth:`SparseGP.fit <gp_ctc.gp.SparseGP.fit>` searches for hyperparameters.

    Attributes:
        multi_start: Without user ``params`` and with ``optimize``, start from the best of
            :func:`~gp_ctc.gp.hyper.init_candidates` (9 lengthscale/noise starts) after a short
            pilot optimisation of each on a data subset; False uses
            :func:`~gp_ctc.gp.hyper.init_params` alone. A single start can slide into the
            all-noise optimum when the noise is far from its assumed 10 %.
        em_starts: With ``multi_start``, how many of the best pilot starts each run the full EM
            fit; the fit whose final objective on all the data is highest is kept. EM ends in a
            local optimum, so several starts guard against an unlucky one, at that many times
            the cost.
        max_em_rounds: Maximum select/optimise rounds of the EM alternation.
        em_tol: Stop EM when the objective improves by less than ``em_tol * max(1, |F|)``.
        em_screen: Before a round's optimisation, evaluate the objective once at its new active
            set with the current hyperparameters, and stop EM if the selection did not raise
            it (the alternation has stopped ascending; such rounds' optimisations were nearly
            always discarded on the arms at m = 100). Only from
            :data:`~gp_ctc.gp.fitting.SCREEN_MIN_ACTIVE` (50) active points on: with fewer, such
            rounds' optimisations often lifted the objective above the best. False optimises
            every round's set.
        maxiter: L-BFGS-B iterations per hyperparameter optimisation (EM rounds and online
            re-optimisation).
        max_opt_points: Optimise hyperparameters on a random subset of at most this many
            points (selection always uses all); None = all points.
        refine_iters: After EM, move the active inputs continuously, jointly with the
            hyperparameters, along the objective's gradient (as SGPR does with its inducing
            inputs), on the optimisation subset, for at most this many L-BFGS-B iterations
            in two stages of half as many: with the lengthscales bounded by
            :data:`~gp_ctc.gp.fitting.REFINE_START_CAP` times their inputs' spread, then
            released; the refined fit is kept if its objective on all the data is higher.
            0: off (the inputs stay data points).
    """

    multi_start: bool = True
    em_starts: int = 1
    max_em_rounds: int = 5
    em_tol: float = 1e-4
    em_screen: bool = True
    maxiter: int = 100
    max_opt_points: int | None = 8000
    refine_iters: int = 0

    def __post_init__(self) -> None:
        _coerce(self, {"multi_start": bool, "em_starts": int, "max_em_rounds": int, "em_tol": float,
                       "em_screen": bool, "maxiter": int, "max_opt_points": int, "refine_iters": int})
        cls = type(self)
        _require(self.em_starts >= 1, cls, f"em_starts >= 1 is required, got {self.em_starts}")
        _require(self.max_em_rounds >= 1, cls,
                 f"max_em_rounds >= 1 is required, got {self.max_em_rounds}")
        _require(self.em_tol >= 0.0, cls, f"em_tol >= 0 is required, got {self.em_tol}")
        _require(self.maxiter >= 1, cls, f"maxiter >= 1 is required, got {self.maxiter}")
        _require(self.refine_iters >= 0, cls, f"refine_iters >= 0 is required, got {self.refine_iters}")
        _require(self.max_opt_points is None or self.max_opt_points >= 1, cls,
                 f"max_opt_points must be None or >= 1, got {self.max_opt_points}")


@dataclass(frozen=True)
class OnlineOptions:
    """How :meth:`SparseGP.update <gp_ctc.gp.SparseGP.update>` learns one point at a time.

    Attributes:
        window: Number of most recent points kept (bounded memory); the online statistics are
            over this window.
        reoptimize_every: Re-optimise the hyperparameters on the window every this many updates
            (0 = never; needs ``optimize=True``).
        insert_threshold: Insert a point when ``|y - mu(x)| > insert_threshold *
            sqrt(noise_var)`` (the ME criterion, eq. 27).
        novelty_threshold: Also insert a point whose prior variance given the active set
            exceeds this fraction of ``signal_var`` (the set no longer covers the data); 0 keeps
            the pure ME criterion.
        min_auto_points: From scratch without ``params``: unit-scale defaults are used until the
            window holds this many points, then hyperparameters are initialised from the window
            (and optimised if ``optimize``).
        refactor_every: Recompute the factors from scratch every this many updates (0 = never)
            so that rounding errors of the up/downdates do not accumulate; the amortised cost is
            O(w m^2 / refactor_every) per update.
        min_cond_var: A point is not inserted when its conditional prior variance given the
            active set is below ``min_cond_var * signal_var`` (near-duplicates; keeps ``K_I``
            well conditioned).
        reoptimize: Where a due re-optimisation runs. ``inline``: inside the update that is due
            (L-BFGS-B on the window, then a refactorisation; tens to hundreds of milliseconds).
            ``background``: the update that is due submits the job (a pure function of the
            window, the active inputs and the current hyperparameters) to a worker process
            shared by all models of the process (:mod:`gp_ctc.gp.worker`) and returns; a
            later update applies the result (refactorises with the new hyperparameters), at
            the earliest ``reoptimize_delay`` updates later, else at the first update after the
            worker is done. ``deferred``: the deterministic stand-in for ``background``: the job
            runs synchronously when due and its result is applied exactly ``reoptimize_delay``
            updates later. Until a result is applied the model keeps its hyperparameters; a
            failed job leaves them and is counted (``SparseGP.reoptimizations_``).
        reoptimize_delay: Updates from the submission of a ``background`` / ``deferred``
            re-optimisation to its application (``deferred``: exactly; ``background``: at the
            earliest). A re-optimisation that falls due while another is pending is skipped.
        schedule_offset: Phase of the periodic work: re-optimisations fall due at updates n
            with ``n % reoptimize_every == schedule_offset % reoptimize_every`` and periodic
            refactorisations at ``n % refactor_every == schedule_offset % refactor_every``
            (n = 1, 2, ... counts the updates since the last fit). Models updated together
            (the outputs of a multi-output model) with different offsets never do this work
            in the same update.
    """

    window: int = 1000
    reoptimize_every: int = 0
    insert_threshold: float = 2.0
    novelty_threshold: float = 0.0
    min_auto_points: int = 20
    refactor_every: int = 1000
    min_cond_var: float = MIN_COND_VAR
    reoptimize: str = "inline"
    reoptimize_delay: int = 50
    schedule_offset: int = 0

    def __post_init__(self) -> None:
        _coerce(self, {f.name: {"float": float, "str": str}.get(f.type, int) for f in fields(self)})
        cls = type(self)
        _require(self.window >= 1, cls, f"window >= 1 is required, got {self.window}")
        _require(self.reoptimize_every >= 0, cls,
                 f"reoptimize_every >= 0 is required, got {self.reoptimize_every}")
        _require(self.insert_threshold >= 0.0, cls,
                 f"insert_threshold >= 0 is required, got {self.insert_threshold}")
        _require(0.0 <= self.novelty_threshold <= 1.0, cls,
                 f"novelty_threshold must be in [0, 1], got {self.novelty_threshold}")
        _require(self.min_auto_points >= 1, cls,
                 f"min_auto_points >= 1 is required, got {self.min_auto_points}")
        _require(self.refactor_every >= 0, cls,
                 f"refactor_every >= 0 is required, got {self.refactor_every}")
        _require(self.min_cond_var >= 0.0, cls,
                 f"min_cond_var >= 0 is required, got {self.min_cond_var}")
        _require(self.reoptimize in REOPTIMIZE_MODES, cls,
                 f"reoptimize must be one of {REOPTIMIZE_MODES}, got {self.reoptimize!r}")
        _require(self.reoptimize_delay >= 0, cls,
                 f"reoptimize_delay >= 0 is required, got {self.reoptimize_delay}")
        _require(self.schedule_offset >= 0, cls,
                 f"schedule_offset >= 0 is required, got {self.schedule_offset}")
