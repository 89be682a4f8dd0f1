"""Stage-by-stage motor selection against a reference trajectory (docs/model.md, "Selection and
coast sweep", study §4.3).

The study keeps, for stage 1, the motor whose altitude-versus-downrange trajectory after burnout
is nearest the reference while still flying; then stage 2 with stage 1 fixed; then stage 3. The
study does not define "nearest"; ascent_jax uses this stated metric:

    d(candidate, stage n) = sqrt( mean_k ( h_c(x_k) − h_ref,k )² )   over reference samples k with
                            x_k ≥ x_bo,n (the candidate's downrange at stage-n burnout),

in km, where h_c(x) is the candidate's altitude linearly interpolated in downrange along its whole
flight (burnouts, coasts, final coast to t_final). Beyond the candidate's last downrange the
interpolation holds its last altitude, so a short flight is not rewarded for covering less of the
reference. A candidate that does not fly (status other than OK, e.g. 1A–1C striking the ground)
or whose downrange is not increasing gets d = inf and is never picked; a candidate with fewer
than two reference samples after its burnout also gets inf.
"""

import dataclasses
import itertools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .._util import numeric_repr
from ..flight import BURN_PHASES, fly
from ..model import Catalogue, Design, Scenario, Status, Vehicle, load_catalogue
from ..runtime import memo
from ..study import STUDY_PICKS

__all__ = ["SelectionResult", "select_motors", "trajectory_distance"]



def trajectory_distance(ref_x_km, ref_h_km, cand_x_km, cand_h_km, x_start_km=0.0) -> float:
    """RMS altitude difference, km, of a candidate trajectory from the reference over the
    reference samples with downrange ≥ `x_start_km` (see the module docstring). inf if the
    candidate's downrange is not non-decreasing, or fewer than two samples qualify."""
    ref_x, ref_h = np.asarray(ref_x_km, float), np.asarray(ref_h_km, float)
    cx, ch = np.asarray(cand_x_km, float), np.asarray(cand_h_km, float)
    if not (np.all(np.isfinite(cx)) and np.all(np.isfinite(ch))):
        return float("inf")
    # Repeated samples of a zero-length phase differ by rounding (1e-14 km); a real reversal
    # (the vehicle flying back) is far larger.
    if np.any(np.diff(cx) < -1e-9 * max(1.0, float(np.max(np.abs(cx))))):
        return float("inf")
    cx = np.maximum.accumulate(cx)
    keep = ref_x >= x_start_km
    if keep.sum() < 2:
        return float("inf")
    h = np.interp(ref_x[keep], cx, ch)
    return float(np.sqrt(np.mean((h - ref_h[keep]) ** 2)))


@dataclasses.dataclass(frozen=True)
class SelectionResult:
    """Outcome of `select_motors`.

    picks: the stage-by-stage choice (stage 1, 2, 3 codes).
    stage_distances: for each stage n (1, 2, 3), {code: d} of its candidates, km.
    best_overall: the combination with the smallest d over every combination flown, where d is
        measured after stage-1 burnout (the whole post-liftoff trajectory), km.
    best_overall_distance: its d, km.
    all_distances: {(c1, c2, c3): d after stage-1 burnout}, km.
    metric: a one-line statement of the metric.
    """

    picks: tuple[str, str, str]
    stage_distances: dict
    best_overall: tuple[str, str, str]
    best_overall_distance: float
    all_distances: dict
    metric: str

    def __repr__(self) -> str:
        return numeric_repr(self)



METRIC = ("RMS over reference samples with downrange >= the candidate's stage-n burnout "
          "downrange of (candidate altitude interpolated at the reference downrange − reference "
          "altitude), km; non-flying candidates excluded")

def _fly_dense(n_save, rtol):
    return memo("selection_flights", (n_save, rtol), lambda: jax.jit(jax.vmap(
        lambda v, s, d: fly(d, v, s, rtol=rtol, atol=rtol, n_save=n_save),
        in_axes=(None, None, 0))))


def select_motors(
    ref_downrange_km,
    ref_altitude_km,
    *,
    baseline: Sequence[str] = STUDY_PICKS,
    stage1: Sequence[str] | None = None,
    stage2: Sequence[str] | None = None,
    stage3: Sequence[str] | None = None,
    coast1_s: float = 0.0,
    coast2_s: float = 0.0,
    vehicle: Vehicle | None = None,
    scenario: Scenario | None = None,
    catalogue: Catalogue | None = None,
    n_save: int = 64,
    rtol: float = 1e-8,
) -> SelectionResult:
    """Pick motors stage by stage as the study did, against any reference trajectory.

    ref_downrange_km, ref_altitude_km: the reference trajectory (1-D arrays, km).
    baseline: motors of the stages not yet picked (stage 1 is scored with stages 2 and 3 at
        baseline[1], baseline[2]; stage 2 with the stage-1 pick and baseline[2]).
    stage1, stage2, stage3: candidate codes (default: all of the stage).
    coast1_s, coast2_s: coasts of every candidate flight, s.
    n_save: dense samples per phase of each candidate trajectory.

    All combinations are flown in one vmapped `fly` call, so the stage-by-stage picks and the
    best of all combinations come from the same trajectories.
    """
    vehicle = Vehicle.from_shares(warn=False) if vehicle is None else vehicle
    scenario = Scenario() if scenario is None else scenario
    catalogue = load_catalogue() if catalogue is None else catalogue
    ref_x = np.asarray(ref_downrange_km, float)
    ref_h = np.asarray(ref_altitude_km, float)
    if ref_x.ndim != 1 or ref_x.shape != ref_h.shape or ref_x.size < 2:
        raise ValueError(f"reference has shapes {ref_x.shape} and {ref_h.shape}; expected two "
                         "1-D arrays of the same length >= 2")
    cands = _candidates(catalogue, (stage1, stage2, stage3), baseline)
    combos = list(itertools.product(*cands))
    dist = _distances(combos, ref_x, ref_h, coast1_s, coast2_s, vehicle, scenario, catalogue,
                      n_save, rtol)
    picks = list(baseline)
    stage_d = {}
    for stage in (1, 2, 3):
        scores = {}
        for code in cands[stage - 1]:
            combo = list(picks)
            combo[stage - 1] = code
            scores[code] = dist(tuple(combo), stage)
        stage_d[stage] = scores
        finite = {c: d for c, d in scores.items() if np.isfinite(d)}
        if finite:
            picks[stage - 1] = min(finite, key=finite.get)
    all_d = {c: dist(c, 1) for c in combos}
    best = min(all_d, key=all_d.get)
    return SelectionResult(picks=tuple(picks), stage_distances=stage_d, best_overall=best,
                           best_overall_distance=all_d[best], all_distances=all_d,
                           metric=METRIC)


def _candidates(catalogue, per_stage, baseline):
    """Candidate codes per stage (default: all of the stage), the baseline's included."""
    cands = []
    for n, codes in zip((1, 2, 3), per_stage, strict=True):
        valid = [m.code for m in catalogue.stage(n)]
        codes = valid if codes is None else list(codes)
        for c in codes:
            if c not in valid:
                raise ValueError(f"stage{n} = {c!r} is not a stage-{n} motor")
        cands.append(codes)
    for n, c in enumerate(baseline, start=1):
        if c not in cands[n - 1]:
            cands[n - 1].append(c)
    return cands


def _distances(combos, ref_x, ref_h, coast1_s, coast2_s, vehicle, scenario, catalogue, n_save,
               rtol):
    """Fly every combination once (one vmapped `fly`) and return d(combo, stage), km."""
    designs = [Design.from_catalogue(c, coast1_s, coast2_s, catalogue) for c in combos]
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *designs)
    flights = _fly_dense(n_save, rtol)(vehicle, scenario, batch)
    status = np.asarray(flights.status)
    traj = flights.trajectory.flat()
    xs = np.asarray(traj.state.x_km)
    hs = np.asarray(traj.state.altitude_km)
    x_bo = np.asarray(flights.phase_end.x_km)[:, list(BURN_PHASES)]
    index = {c: i for i, c in enumerate(combos)}

    def dist(combo, stage):
        i = index[combo]
        if status[i] != Status.OK:
            return float("inf")
        return trajectory_distance(ref_x, ref_h, xs[i], hs[i], x_bo[i, stage - 1])

    return dist
