"""Optimisation studies: Optuna asks for a case, the cluster runs it, Optuna is told.

Optuna's ask-and-tell interface keeps ``parallel`` trials in flight (by default one
per worker thread); each trial is a case of the study's table (its id the trial's
order of asking), its objectives are KPIs. NSGA-II (``sampler = "nsga2"``) for
several objectives, TPE or random sampling otherwise. A failed case is a failed
trial, which the samplers leave out. A resumed optimisation tells Optuna every case
already in the table first, so the search goes on from where it stopped (with the
trials in the order of their case ids, not of their finishing: a resumed search is
not the same random sequence as an uninterrupted one, but it keeps what was learned).
"""
from __future__ import annotations

import math


def distributions(factors) -> dict:
    """Optuna's distribution of each factor (a range, an integer range, or values)."""
    from optuna.distributions import (CategoricalDistribution, FloatDistribution,
                                      IntDistribution)

    out = {}
    for f in factors:
        if f.values:
            out[f.name] = CategoricalDistribution(list(f.values))
        elif f.integer:
            out[f.name] = IntDistribution(int(f.low), int(f.high), log=f.log)
        else:
            out[f.name] = FloatDistribution(float(f.low), float(f.high), log=f.log)
    return out


def sampler(opt):
    """The Optuna sampler named by ``[optimize] sampler``."""
    import optuna

    if opt.sampler == "nsga2":
        kw = {} if opt.population is None else {"population_size": opt.population}
        return optuna.samplers.NSGAIISampler(seed=opt.seed, **kw)
    if opt.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=opt.seed, multivariate=True)
    return optuna.samplers.RandomSampler(seed=opt.seed)


def new_study(opt, objectives: dict):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(directions=list(objectives.values()), sampler=sampler(opt))


def values_of(row: dict, objectives) -> list[float] | None:
    """The objectives of a finished row, or None if it failed or one is not finite."""
    if row.get("status") != "done":
        return None
    values = [row.get(f"kpi.{k}") for k in objectives]
    if any(v is None or not math.isfinite(v) for v in values):
        return None
    return [float(v) for v in values]


def tell_finished(ostudy, rows: dict, dists: dict, objectives) -> None:
    """Tell a new Optuna study the cases of an earlier run (resume), by case id."""
    import optuna

    for case in sorted(rows):
        row = rows[case]
        params = {n: row.get(f"param.{n}") for n in dists}
        if any(v is None for v in params.values()):
            continue
        values = values_of(row, objectives)
        state = optuna.trial.TrialState.COMPLETE if values else optuna.trial.TrialState.FAIL
        ostudy.add_trial(optuna.trial.create_trial(params=params, distributions=dists,
                                                   values=values, state=state))


def run_trials(prepared, pool, rows, finished, keep_row, bar, threads) -> None:
    """Ask, run and tell until the table holds ``trials`` finished cases."""
    study = prepared.study
    opt, objectives = study.optimize, study.objectives
    dists = distributions(opt.factors)
    ostudy = new_study(opt, objectives)
    old = {c: r for c, r in rows.items() if c in finished}
    tell_finished(ostudy, old, dists, objectives)
    if not rows:
        for params in opt.enqueue:
            ostudy.enqueue_trial(params)
    next_case = max(rows, default=-1) + 1
    count = len(old)
    parallel = opt.parallel or max(1, threads)
    trials = {}
    while count < opt.trials or len(pool):
        while len(pool) < parallel and count + len(pool) < opt.trials:
            trial = ostudy.ask(dists)
            trials[next_case] = trial
            pool.submit(next_case, prepared.typed(trial.params, f"case {next_case}: "))
            next_case += 1
        for row in pool.collect():
            keep_row(row)
            tell(ostudy, trials.pop(row["case"]), row, objectives)
            count += 1
        bar.update(None, pool.running)


def tell(ostudy, trial, row, objectives) -> None:
    """Tell Optuna the outcome of ``trial``: its objectives, or that it failed."""
    import optuna

    values = values_of(row, objectives)
    if values is None:
        ostudy.tell(trial, state=optuna.trial.TrialState.FAIL)
    else:
        ostudy.tell(trial, values)


def optimize_function(opt, objectives: dict, evaluate, parallel: int = 1):
    """Run the optimisation ``opt`` on a plain function ``evaluate(params) -> {kpi:
    value}`` (no cluster), ``parallel`` trials asked before they are told, as the
    cluster's loop does; returns the Optuna study. For tests and quick checks."""
    dists = distributions(opt.factors)
    ostudy = new_study(opt, objectives)
    done = 0
    while done < opt.trials:
        batch = [ostudy.ask(dists) for _ in range(min(parallel, opt.trials - done))]
        for trial in batch:
            kpis = evaluate(dict(trial.params))
            tell(ostudy, trial, {"status": "done", **{f"kpi.{k}": v for k, v in kpis.items()}},
                 objectives)
            done += 1
    return ostudy
