"""Tuning mode: an Optuna study whose trials are campaigns (docs/campaigns.md "Tuning").

A spec with a ``tune`` section is a study over ``tune.params`` (uniform ranges and grids of
flight-software parameters) with the spec's one or two ``objectives`` (TPE, multi-objective
for two). Each trial is the spec's campaign with the trial's values set in every flight
(``LoadedSpec.with_params``), flown by ``run_campaign`` on the same local workers or Ray
cluster into ``trials/<its spec hash>/``; the trial's objective values are the means over its
flights. A flight that is not ``ok`` (crashed, left the geofence, incomplete) makes the trial
infeasible: TPE's constraint is the count of such flights, so the sampler learns to avoid
them and the best trials are feasible ones. Trials run one after the other, each trial's
flights in parallel on workers kept for the whole study (started once).

Resumable as a campaign is: the study is an Optuna journal file (``study.journal``), a trial
interrupted mid-way is asked again with its own values on the next run (its campaign
directory is named by its spec's hash, so it resumes), and a finished one is never flown
again. Outputs: ``tuning.json`` (every trial), the best
parameters as QGroundControl ``.params`` files (``best.params``; with two objectives the
Pareto front as ``pareto/trial-NNNN.params`` and ``best.params`` its knee, the trial nearest
the ideal point in objectives scaled to the front's range), loadable by ``voliro-sim run
--params``, ``voliro-sim fly --params`` and the ground station's parameter editor.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import pyarrow.parquet as pq
from voliro_core.analysis.pareto import OBJECTIVES

from voliro_sim.campaign.local import LocalWorkers
from voliro_sim.campaign.runner import FAILED, run_campaign
from voliro_sim.campaign.spec import Dist, LoadedSpec
from voliro_sim.campaign.store import MANIFEST as CAMPAIGN_MANIFEST
from voliro_sim.campaign.store import PARTS, StoreError, atomic_write
from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.params_file import params_file_text

MANIFEST = "tuning.json"
STUDY_FILE = "study.journal"
TRIALS = "trials"
BEST_FILE = "best.params"
PARETO_DIR = "pareto"
CONSTRAINT_ATTR = "flights_not_ok"  # TPE's constraint: <= 0 is feasible


@dataclass(frozen=True)
class TrialResult:
    number: int
    params: dict[str, float]
    values: list[float] | None  # None: no flight of the trial produced metrics
    flights_not_ok: int
    dir: str  # its campaign's results directory, relative to the tuning's


def trial_dir(out_dir: Path, trial_spec: LoadedSpec) -> Path:
    """A trial's campaign directory, named by its spec's hash: the same values fly into the
    same directory, so an interrupted trial asked again resumes its flights."""
    return out_dir / TRIALS / trial_spec.hash[:16]


def _distributions(loaded: LoadedSpec) -> dict[str, Any]:
    import optuna

    assert loaded.spec.tune is not None
    out: dict[str, Any] = {}
    for name, dist in sorted(loaded.spec.tune.params.items()):
        out[name] = _distribution(optuna, dist)
    return out


def _distribution(optuna: Any, dist: Dist) -> Any:
    if dist.uniform is not None:
        return optuna.distributions.FloatDistribution(*dist.uniform)
    assert dist.grid is not None
    return optuna.distributions.CategoricalDistribution(list(dist.grid))


def trial_values(out_dir: Path, objectives: list[str]) -> tuple[list[float] | None, int]:
    """(the means of the objectives over the ok flights, the flights not ok) of one trial's
    results directory; values None when a flight failed or none is ok or a mean is not
    finite."""
    parts = sorted((out_dir / PARTS).glob("flight-*.parquet"))
    rows = pq.read_table(parts).to_pylist() if parts else []
    ok = [r for r in rows if r["status"] == "ok"]
    not_ok = len(rows) - len(ok)
    if not ok or any(r["status"] in FAILED for r in rows):
        return None, not_ok
    values = [sum(float(r[m]) for r in ok) / len(ok) for m in objectives]
    return (values if all(math.isfinite(v) for v in values) else None), not_ok


def _study(loaded: LoadedSpec, out_dir: Path) -> Any:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    directions = [optuna.study.StudyDirection.MINIMIZE if OBJECTIVES[m] == "min"
                  else optuna.study.StudyDirection.MAXIMIZE for m in loaded.spec.objectives]
    sampler = optuna.samplers.TPESampler(seed=loaded.spec.seed)
    storage = JournalStorage(JournalFileBackend(str(out_dir / STUDY_FILE)))
    return optuna.create_study(study_name=f"tune-{loaded.hash[:16]}", storage=storage,
                               directions=directions, sampler=sampler, load_if_exists=True)


def _open(loaded: LoadedSpec, out_dir: Path) -> None:
    manifest = out_dir / MANIFEST
    if manifest.exists():
        try:
            existing = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise StoreError(f"cannot read {manifest}: {exc}") from exc
        if existing.get("spec_hash") != loaded.hash:
            raise StoreError(f"{out_dir} holds tuning {existing.get('name')!r} with another "
                             f"spec: choose another --out directory")
        return
    if (out_dir / CAMPAIGN_MANIFEST).exists():
        raise StoreError(f"{out_dir} holds a campaign, not a tuning: choose another --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_manifest(loaded, out_dir, [])


def run_tuning(loaded: LoadedSpec, out_dir: Path, workers: int = 1,
               ray_address: str | None = None, stream: TextIO | None = None
               ) -> list[TrialResult]:
    """Run the study until ``tune.trials`` trials are finished; every trial's result."""
    from optuna.trial import TrialState

    tune = loaded.spec.tune
    if tune is None:
        raise ValueError("the spec has no tune section")
    err = stream if stream is not None else sys.stderr
    _open(loaded, out_dir)
    study = _study(loaded, out_dir)
    dists = _distributions(loaded)
    # A trial left running by an interrupted run is closed and asked again with its values
    # (enqueued): its campaign directory is the same, so only its missing flights are flown.
    for stale in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(stale.number, state=TrialState.FAIL)
        study.enqueue_trial(stale.params)
    with contextlib.ExitStack() as stack:
        pool = None if ray_address else stack.enter_context(LocalWorkers(workers))
        while len(_flown(study)) < tune.trials:
            _fly_trial(study, study.ask(dists), loaded, out_dir, pool, ray_address, err)
    results = results_of(study)
    _write_outputs(loaded, out_dir, results)
    return results


def _flown(study: Any) -> list[Any]:
    """The trials flown to their end (an interrupted one has no constraint value)."""
    from optuna.trial import TrialState

    return [t for t in study.get_trials(deepcopy=False,
                                        states=(TrialState.COMPLETE, TrialState.FAIL))
            if CONSTRAINT_ATTR in t.user_attrs]


def _fly_trial(study: Any, trial: Any, loaded: LoadedSpec, out_dir: Path,
               pool: LocalWorkers | None, ray_address: str | None, err: TextIO) -> None:
    from optuna.trial import TrialState

    params = {k: float(v) for k, v in trial.params.items()}
    shown = ", ".join(f"{k}={v:g}" for k, v in sorted(params.items()))
    print(f"tune: trial {trial.number} ({shown})", file=err, flush=True)
    trial_spec = loaded.with_params(params)
    where = trial_dir(out_dir, trial_spec)
    run_campaign(trial_spec, where, ray_address=ray_address, stream=err, pool=pool)
    values, not_ok = trial_values(where, loaded.spec.objectives)
    trial.set_constraint(CONSTRAINT_ATTR, float(not_ok))  # TPE's feasibility
    trial.set_user_attr(CONSTRAINT_ATTR, not_ok)
    trial.set_user_attr("dir", str(where.relative_to(out_dir)))
    if values is None:
        study.tell(trial, state=TrialState.FAIL)
    else:
        study.tell(trial, values)


def results_of(study: Any) -> list[TrialResult]:
    from optuna.trial import TrialState

    return [TrialResult(number=t.number, params={k: float(v) for k, v in t.params.items()},
                        values=list(t.values) if t.state == TrialState.COMPLETE else None,
                        flights_not_ok=int(t.user_attrs[CONSTRAINT_ATTR]),
                        dir=str(t.user_attrs.get("dir", "")))
            for t in _flown(study)]


def results_of_manifest(manifest: dict[str, Any]) -> list[TrialResult]:
    """The trials as ``tuning.json`` lists them."""
    return [TrialResult(number=int(t["number"]), params=dict(t["params"]),
                        values=None if t["values"] is None else list(t["values"]),
                        flights_not_ok=int(t["flights_not_ok"]), dir=str(t["dir"]))
            for t in manifest["trials"]]


def pareto_trials(loaded: LoadedSpec, results: list[TrialResult]) -> list[TrialResult]:
    """The feasible, non-dominated trials (every flight ok), by trial number."""
    signs = [1.0 if OBJECTIVES[m] == "min" else -1.0 for m in loaded.spec.objectives]
    feasible = [r for r in results if r.values is not None and r.flights_not_ok == 0]

    def dominates(a: TrialResult, b: TrialResult) -> bool:
        assert a.values is not None and b.values is not None
        pa = [s * v for s, v in zip(signs, a.values, strict=True)]
        pb = [s * v for s, v in zip(signs, b.values, strict=True)]
        return all(x <= y for x, y in zip(pa, pb, strict=True)) and pa != pb

    return [r for r in feasible if not any(dominates(o, r) for o in feasible)]


def knee(loaded: LoadedSpec, front: list[TrialResult]) -> TrialResult | None:
    """The front's trial nearest the ideal point, each objective scaled to the front's range
    (the single best trial with one objective)."""
    if not front:
        return None
    signs = [1.0 if OBJECTIVES[m] == "min" else -1.0 for m in loaded.spec.objectives]
    cols = list(zip(*[[s * v for s, v in zip(signs, r.values or [], strict=True)]
                      for r in front], strict=True))
    lo = [min(c) for c in cols]
    span = [max(c) - min(c) or 1.0 for c in cols]

    def distance(r: TrialResult) -> float:
        assert r.values is not None
        return math.hypot(*[(s * v - a) / w for s, v, a, w
                            in zip(signs, r.values, lo, span, strict=True)])

    return min(front, key=lambda r: (distance(r), r.number))


def _write_manifest(loaded: LoadedSpec, out_dir: Path, trials: list[dict[str, Any]],
                    best: int | None = None, pareto: list[int] | None = None) -> None:
    assert loaded.spec.tune is not None
    data = {"name": loaded.spec.name, "spec_hash": loaded.hash, "source": loaded.source,
            "objectives": loaded.spec.objectives,
            "directions": [OBJECTIVES[m] for m in loaded.spec.objectives],
            "trials_wanted": loaded.spec.tune.trials, "trials": trials, "best": best,
            "pareto": pareto or [], "spec": loaded.spec.model_dump(mode="json")}
    atomic_write(out_dir / MANIFEST, json.dumps(data, indent=2, allow_nan=False).encode())


def _write_outputs(loaded: LoadedSpec, out_dir: Path, results: list[TrialResult]) -> None:
    front = pareto_trials(loaded, results)
    best = knee(loaded, front)
    store = ParameterStore(loaded.model)
    trials = [{"number": r.number, "params": r.params, "values": r.values,
               "flights_not_ok": r.flights_not_ok, "dir": r.dir} for r in results]
    if best is not None:
        atomic_write(out_dir / BEST_FILE, params_file_text(best.params, store).encode())
    if len(loaded.spec.objectives) == 2:
        (out_dir / PARETO_DIR).mkdir(exist_ok=True)
        for r in front:
            atomic_write(out_dir / PARETO_DIR / f"trial-{r.number:04d}.params",
                          params_file_text(r.params, store).encode())
    _write_manifest(loaded, out_dir, trials, best.number if best else None,
                    [r.number for r in front])


def summarise_tuning(out_dir: Path) -> dict[str, Any]:
    """The tuning's manifest (every trial, the Pareto front, the best) for ``campaign
    report``; StoreError when ``out_dir`` is not a tuning directory."""
    try:
        return dict(json.loads((out_dir / MANIFEST).read_text(encoding="utf-8")))
    except (OSError, ValueError) as exc:
        raise StoreError(f"{out_dir} is not a tuning results directory: {exc}") from exc


def format_tuning(s: dict[str, Any]) -> str:
    objectives = s["objectives"]
    done = len(s["trials"])
    lines = [f"tuning {s['name']}  (spec {s['spec_hash'][:12]}): {done}/{s['trials_wanted']} "
             f"trials, objectives " + ", ".join(
                 f"{m} ({d})" for m, d in zip(objectives, s["directions"], strict=True))]
    for t in s["trials"]:
        mark = "*" if t["number"] == s["best"] else ("p" if t["number"] in s["pareto"] else " ")
        vals = ("  ".join(f"{m} {v:.4g}" for m, v in zip(objectives, t["values"], strict=True))
                if t["values"] is not None else "no metrics")
        params = ", ".join(f"{k}={v:.4g}" for k, v in sorted(t["params"].items()))
        lines.append(f"{mark} trial {t['number']:>3}  {vals}  ({t['flights_not_ok']} flights "
                     f"not ok)  {params}")
    lines.append("* best (best.params), p Pareto front (pareto/*.params)")
    return "\n".join(lines)
