"""Agreement of roadwatch's conflicts with a reference list (SUMO's SSM device, or any other
conflict log with a vehicle pair, a time and a minimum TTC).

A conflict of ours *matches* a reference conflict when they name the same two vehicles (in
either role; ours translated to the reference's ids by ``source_of`` when the tracks were
renamed, e.g. under perception noise) and the reference's time of minimum TTC lies within our
encounter, widened by ``slack_s`` on each side.

* **recall**: the share of the reference conflicts with min TTC <= ``ttc_max_s`` (inside the
  field of view: ``recall_reference``) that one of ours matches;
* **precision**: the share of ours (min TTC <= ``ttc_max_s``) that match any reference conflict
  (the whole reference log, at its own, looser threshold: a conflict of ours at 1.4 s that SSM
  logged at 1.6 s is a real encounter, not a false one);
* **TTC error**: ``|ours - reference|`` of the minimum TTC over the matched recall pairs.

Units: s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from roadwatch.rules.ssm import Conflict

#: s: our encounter widened by this much when matching a reference time.
MATCH_SLACK_S = 0.5


@dataclass(frozen=True)
class ReferenceConflict:
    """A reference conflict: the two vehicles, the time (s) and value (s) of its minimum TTC."""

    a: str
    b: str
    time: float
    min_ttc_s: float


@dataclass(frozen=True, kw_only=True)
class ConflictAgreement:
    """:func:`agreement`'s figures (module docstring); NaN where there is nothing to count."""

    ttc_max_s: float
    reference: int
    found: int
    recall: float
    ours: int
    matched: int
    precision: float
    ttc_error_max_s: float
    ttc_error_mean_s: float
    missed: tuple[ReferenceConflict, ...]
    unmatched: tuple[Conflict, ...]


def _matches(c: Conflict, r: ReferenceConflict, name: Callable[[str], str], slack: float) -> bool:
    return {name(c.follower), name(c.leader)} == {r.a, r.b} and (
        c.start_s - slack <= r.time <= c.end_s + slack
    )


def agreement(
    ours: Sequence[Conflict],
    recall_reference: Sequence[ReferenceConflict],
    precision_reference: Sequence[ReferenceConflict],
    *,
    ttc_max_s: float,
    source_of: Callable[[str], str] | None = None,
    slack_s: float = MATCH_SLACK_S,
) -> ConflictAgreement:
    """Recall, precision and TTC error of ``ours`` against the reference (module docstring)."""
    name = source_of or (lambda s: s)
    mine = [c for c in ours if c.min_ttc_s <= ttc_max_s]
    wanted = [r for r in recall_reference if r.min_ttc_s <= ttc_max_s]
    errors: list[float] = []
    missed = []
    for r in wanted:
        hit = [c for c in mine if _matches(c, r, name, slack_s)]
        if hit:
            errors.append(min(abs(c.min_ttc_s - r.min_ttc_s) for c in hit))
        else:
            missed.append(r)
    unmatched = tuple(
        c for c in mine if not any(_matches(c, r, name, slack_s) for r in precision_reference)
    )
    matched = len(mine) - len(unmatched)
    return ConflictAgreement(
        ttc_max_s=ttc_max_s,
        reference=len(wanted),
        found=len(errors),
        recall=len(errors) / len(wanted) if wanted else math.nan,
        ours=len(mine),
        matched=matched,
        precision=matched / len(mine) if mine else math.nan,
        ttc_error_max_s=max(errors) if errors else math.nan,
        ttc_error_mean_s=sum(errors) / len(errors) if errors else math.nan,
        missed=tuple(missed),
        unmatched=unmatched,
    )
