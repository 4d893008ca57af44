"""The copies of the cycle a design NLP holds (docs/model.md section 8, robust design).

The nominal cycle always; for a robust design of a problem with an uncertainty set, also the corners of
the declared relative errors of ``rc``, ``I`` (and ``r``) and the other models that must hold. Every copy
shares the plate motion and the gains; each has its own orbit and fixed point (with integral action at
the target, with its own corrected parameters).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..problem import ObjectSpec, Problem


@dataclass(frozen=True)
class Scenario:
    name: str
    model: str
    obj: ObjectSpec
    corner: tuple[tuple[str, float], ...] = ()    # the relative errors of this copy's object; () for its model's own


def _perturbed(obj: ObjectSpec, corner: dict[str, float]) -> ObjectSpec:
    values = obj.model_dump()
    values["I"] = obj.inertia
    for k, e in corner.items():
        values[k] = values[k] * (1 + e)
    return ObjectSpec(**values)


def scenarios(problem: Problem, model: str, robust: bool) -> list[Scenario]:
    """The nominal copy first; then, when ``robust`` and the problem declares an uncertainty set, every
    corner of its relative errors for every model that must hold (each model's nominal first)."""
    obj = problem.object
    out = [Scenario("nominal", model, obj)]
    unc = problem.uncertainty
    if not robust or unc is None:
        return out
    models = list(unc.models) or [model]
    for m in [model] + [x for x in models if x != model]:
        if m != model:
            out.append(Scenario(m, m, obj))
        if m not in models:
            continue
        for corner in unc.corners():
            label = ",".join(f"{k}{'+' if e > 0 else '-'}{100 * abs(e):g}%" for k, e in corner.items())
            out.append(Scenario(f"{m}:{label}" if m != model else label, m, _perturbed(obj, corner),
                                tuple(corner.items())))
    return out


NOMINAL_WEIGHT = 2.0 / 3.0
"""A model's nominal copy's share of its weight in a design's cost where the model has corners (the corners share
the rest equally): with the relative errors drawn uniformly within the set, as the Monte-Carlo draws them, a
quadratic function of the errors has the mean ``f(0) + sum_k H_kk e_k^2 / 6`` (``E[u^2] = 1/3`` on ``[-1, 1]``),
which the nominal at 2/3 and the corners at 1/3 together give exactly."""


def weights(copies: list[Scenario]) -> list[float]:
    """Each copy's weight in a design's predicted-spread cost (they sum to 1): the mean over the uncertainty set as
    the Monte-Carlo draws it, exact for a quadratic (:data:`NOMINAL_WEIGHT`); every model that must hold alike."""
    groups: dict[str, tuple[list[int], list[int]]] = {}
    for j, c in enumerate(copies):
        groups.setdefault(c.model, ([], []))[bool(c.corner)].append(j)
    w = [0.0] * len(copies)
    for heads, corners in groups.values():
        if len(heads) != 1:
            raise ValueError(f"weights: a model needs exactly one unperturbed copy, found {len(heads)}")
        w[heads[0]] = (NOMINAL_WEIGHT if corners else 1.0) / len(groups)
        for j in corners:
            w[j] = (1.0 - NOMINAL_WEIGHT) / len(corners) / len(groups)
    return w


__all__ = ["NOMINAL_WEIGHT", "Scenario", "scenarios", "weights"]
