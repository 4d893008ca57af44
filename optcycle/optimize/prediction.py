"""What the linear model predicts of a design's Monte-Carlo (docs/model.md section 9): each copy's closed-loop
radius and steady spreads, its start-up left in the Monte-Carlo's window, the limited quantities' mean plus three
standard deviations, and the medians of the errors as the copies' mixture gives them."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .gains import SIGMAS, GainProblem, _Batch, lyapunov

MEDIAN = 0.6745
"""The median of ``|e|`` for a zero-mean Gaussian ``e`` of unit spread (:func:`mixture_median` of one copy)."""


def predicted(gp: GainProblem, K: np.ndarray, Ki: np.ndarray) -> dict:
    """Each copy's closed-loop radius, the standard deviations of theta (deg) and X (m), and each limited
    quantity's mean plus three standard deviations against its limit, as the linear model predicts them; each
    copy's start-up left in the Monte-Carlo's window (``startup_theta_deg``, ``startup_X``: the root mean square
    over cycles ``transient`` to ``cycles - 1`` of a run from the nominal fixed point, :meth:`_Batch.startup`);
    the Monte-Carlo's median errors ``median_theta_deg``, ``median_X`` from the copies' mean squares in that
    window (variance and start-up) weighed by :attr:`GainProblem.shares`, and ``steady_median_theta_deg``,
    ``steady_median_X`` from their variances alone (what the steady floor minimises).

    Measured (2026-12-18, the rigid 15 deg floor's design): its Monte-Carlo with the parameters at their nominal
    values measured 0.469 deg where the nominal copy predicts 0.466; over the set, 0.527 deg in the declared window
    (cycles 30 to 149) and 0.477 over cycles 100 to 399, where the steady spread alone predicted 0.478: what the
    steady prediction misses is the start-up the window still holds."""
    batch = _Batch(gp)
    Acl, W, Kb, Kib = batch.loops(gp.pack(K, Ki)[None])
    radii = np.max(np.abs(np.linalg.eigvals(Acl[0])), axis=-1)
    out: dict = {"radii": radii.tolist(), "sd_theta_deg": [], "sd_X": [], "rows": [], "startup_theta_deg": [],
                 "startup_X": []}
    n = batch.window()
    for j, c in enumerate(gp.copies):
        if not radii[j] < 1:
            for k in ("sd_theta_deg", "sd_X", "startup_theta_deg", "startup_X"):
                out[k].append(math.inf)
            continue
        P = lyapunov(Acl[:, j], W[:, j])
        # a loop at the edge of stability leaves round-off of either sign on the diagonal of the covariance
        out["sd_theta_deg"].append(math.degrees(math.sqrt(max(float(P[0, 0, 0]), 0.0))))
        out["sd_X"].append(math.sqrt(max(float(P[0, 2, 2]), 0.0)))
        # the start-up's root mean square in the Monte-Carlo's window, theta's and X's
        for key, w, unit in (("startup_theta_deg", (1.0, 0.0), math.degrees), ("startup_X", (0.0, 1.0), float)):
            ms = (float(batch.startup(j, Acl[:, j], Kb[:, 0], Kib[:, 0], w)[1][0]) / n
                  if n and c.ds0 is not None and batch.ne else 0.0)
            out[key].append(unit(math.sqrt(max(ms, 0.0))))
        sd = np.sqrt(np.maximum(batch.row_variances(j, P, Kb[:, 0], Kib[:, 0])[0], 0.0))
        for i, name in enumerate(c.rows.names):
            out["rows"].append({"copy": c.name, "quantity": name, "key": c.rows.keys[i],
                                "value": float(c.rows.values[i]), "sd": float(sd[i]),
                                "limit": float(c.rows.limits[i])})
    # the Monte-Carlo's medians: the copies' mixture, each copy's mean square in the window its steady variance and
    # the start-up left there (inf where a copy is unstable)
    sh = gp.shares
    for med, sd, su in (("median_theta_deg", "sd_theta_deg", "startup_theta_deg"), ("median_X", "sd_X", "startup_X")):
        out[med] = mixture_median(sh, [math.hypot(v, u) for v, u in zip(out[sd], out[su])])
        out[f"steady_{med}"] = mixture_median(sh, out[sd])
    return out


def mixture_median(shares: Sequence[float], sds: Sequence[float]) -> float:
    """The median of ``|e|`` where ``e`` is drawn from the copies' zero-mean Gaussians, copy ``j`` with probability
    ``shares[j]`` and spread ``sds[j]``: the ``m`` with ``sum_j shares[j] erf(m / (sqrt 2 sds[j])) = 1/2``. The
    Monte-Carlo pools runs of every copy, each with its own spread; one Gaussian of the mean variance (``MEDIAN``
    times its root) is off where the spreads differ (measured 2026-12-18 at four designs: up to 6.5 % above the
    Monte-Carlo's median, where this is within 4 %). ``inf`` where any copy's spread is."""
    w, sd = np.asarray(shares, float), np.asarray(sds, float)
    if not np.all(np.isfinite(sd)):
        return math.inf
    w, sd = w[w > 0] / w.sum(), sd[w > 0]
    if not np.any(sd > 0):
        return 0.0
    from scipy.optimize import brentq
    from scipy.special import erf

    def excess(m: float) -> float:
        return float(np.sum(w * np.where(sd > 0, erf(m / (math.sqrt(2.0) * np.where(sd > 0, sd, 1.0))), 1.0))) - 0.5

    if excess(0.0) >= 0.0:                # copies without spread hold half the runs or more at zero error
        return 0.0
    return float(brentq(excess, 0.0, 10.0 * float(sd.max()), xtol=1e-14 * float(sd.max()), rtol=1e-12))


def broken(info: dict, tol: float = 1e-6) -> list[dict]:
    """The chance constraints the design cannot hold: mean + 3 sd beyond the limit (worst first)."""
    rows = [r for r in info.get("rows", []) if r["value"] + SIGMAS * r["sd"] > r["limit"] * (1 + tol)]
    return sorted(rows, key=lambda r: -(r["value"] + SIGMAS * r["sd"] - r["limit"]) / abs(r["limit"]))


__all__ = ["MEDIAN", "broken", "mixture_median", "predicted"]
