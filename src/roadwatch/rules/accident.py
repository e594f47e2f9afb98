"""Accident rules: the paper's six rules, rear contact, lateral contact, missed, pushed and
stopped impacts, and the crash evidence that confirms a candidate.

Each function is a vectorised per-frame predicate over :class:`~roadwatch.rules.features.Features`
(rows, or near pairs). Raising, confirming and withdrawing accidents over time is done by
:class:`roadwatch.pipeline.events.PairAssembler`. Speeds m/s in the features, km/h in the config.
"""

from __future__ import annotations

import numpy as np

from roadwatch.classes import DEFAULT_SIZE_TABLE
from roadwatch.config import AccidentConfig
from roadwatch.rules.features import Features

KMH = 3.6  # km/h per m/s


def six_rules(feat: Features, cfg: AccidentConfig) -> np.ndarray:
    """Per row: the paper's rules 1-6 against the leader in the lane.

    1. ``v_i >= min_speed_kmh``; 2. ``v_i > v_lead``; 3. ``v_i >= v_j`` for every vehicle ahead in
    the lane; 4. ``gap >= min_gap_m``; 5. ``gap < ((v_i - v_lead)[km/h] / closing_divisor_kmh)^2``;
    6. ``ttc <= ttc_s``. ``v`` is the speed, gaps are bumper to bumper in metres.
    """
    ctx = feat.ctx
    has = ctx.leader >= 0
    lead = np.maximum(ctx.leader, 0)
    v = feat.frames.speed
    v_lead = v[lead]
    r1 = v * KMH >= cfg.min_speed_kmh
    r2 = v > v_lead
    r4 = ctx.gap_m >= cfg.min_gap_m
    dv = (v - v_lead) * KMH / cfg.closing_divisor_kmh
    r5 = ctx.gap_m < dv * dv
    r6 = ctx.ttc_s <= cfg.ttc_s
    out = has & r1 & r2 & r4 & r5 & r6
    rows = out.nonzero()[0]
    if len(rows):  # rule 3 only where the others hold (it needs every vehicle ahead)
        out[rows] = ~(ctx.fastest_ahead(rows) > v[rows])
    return out


def rear_contact(feat: Features, cfg: AccidentConfig) -> np.ndarray:
    """Per row: the boxes of a vehicle and its leader touch (``gap <= contact_gap_m``) while it
    closes in faster than ``contact_closing_mps`` at ``min_speed_kmh`` or more."""
    ctx = feat.ctx
    return (
        (ctx.leader >= 0)
        & (ctx.gap_m <= cfg.contact_gap_m)
        & (ctx.closing_mps >= cfg.contact_closing_mps)
        & (feat.frames.speed * KMH >= cfg.min_speed_kmh)
    )


def lateral_contact(feat: Features, cfg: AccidentConfig) -> np.ndarray:
    """Per near pair: both vehicles faster than ``lateral_min_speed_kmh`` and their boxes overlap
    by at least ``lateral_overlap_m`` or (``lateral_graze_enabled``) graze: touch (each grown by
    ``contact_margin_m``) while both do ``lateral_graze_min_speed_kmh`` or more and their speeds
    differ by at most ``lateral_graze_max_dv_kmh``.

    Why the graze: a side swipe is a lane change into a vehicle alongside. The boxes close only
    at the changer's lateral speed (at most ~1.2 m/s, a few degrees off the lane), and at contact
    the drivers steer apart and both brake, so the boxes interpenetrate by about one frame of
    lateral travel (<= 0.12 m at 10 Hz, 0.05 m at 25 Hz) and never by ``lateral_overlap_m``:
    they only touch. A touch between vehicles at clearly different speeds is no side swipe but a
    close pass (one overtakes the other, e.g. zipping past a blocked lane); a real impact at such
    a relative speed interpenetrates and is caught by the overlap or the rear rules. Nor is a
    touch at low speed: vehicles zipping past a blocked lane or merging in a slow queue pass at
    centimetres of lateral clearance (SUMO's sublane model does too). Like every
    lateral hit, a graze is a candidate only: it needs both vehicles braking hard (or stopped
    touching) within the evidence horizon to be confirmed.
    """
    sp = feat.frames.speed
    i, j = feat.pair_i, feat.pair_j
    moving = (sp[i] * KMH >= cfg.lateral_min_speed_kmh) & (sp[j] * KMH >= cfg.lateral_min_speed_kmh)
    touch = feat.pair_lateral
    if cfg.lateral_graze_enabled:
        fast = np.minimum(sp[i], sp[j]) * KMH >= cfg.lateral_graze_min_speed_kmh
        alongside = fast & (np.abs(sp[i] - sp[j]) * KMH <= cfg.lateral_graze_max_dv_kmh)
        touch = touch | (feat.pair_contact & alongside)
    return touch & moving & feat.is_vehicle[i] & feat.is_vehicle[j]


def kicked(
    feat: Features, prev_speed: np.ndarray, segment_age_s: np.ndarray, cfg: AccidentConfig
) -> np.ndarray:
    """Per row: a vehicle whose speed rose by ``push_dv_mps`` or more since its previous
    detection (``prev_speed`` m/s, NaN where that began a new track segment) in a segment at
    least ``push_min_age_s`` old. Engines give 2-4 m/s2, so 5 m/s between two detections
    (0.04-0.1 s) is an impact from behind; heavy position noise moves a window-fitted speed by
    about 1 m/s, a restarted segment's first speeds by tens (hence the age)."""
    return (
        feat.is_vehicle
        & (feat.frames.speed - prev_speed >= cfg.push_dv_mps)
        & (segment_age_s >= cfg.push_min_age_s)
    )


def pushed(feat: Features, kick_t: np.ndarray, cfg: AccidentConfig) -> np.ndarray:
    """Per row: a vehicle right behind its leader (bumper gap at most ``push_gap_m``) at most
    ``push_within_s`` after that leader was kicked forward (``kick_t`` per row: when the row's
    vehicle was last :func:`kicked`, s; -inf never)."""
    ctx = feat.ctx
    lead = np.maximum(ctx.leader, 0)
    since = feat.frames.t - kick_t[lead]
    return (
        (ctx.leader >= 0)
        & (ctx.gap_m <= cfg.push_gap_m)
        & (since >= 0)
        & (since <= cfg.push_within_s)
        & feat.is_vehicle
        & feat.is_vehicle[lead]
    )


def stopped_impact(
    feat: Features, last_fast_t: np.ndarray, segment_age_s: np.ndarray, cfg: AccidentConfig
) -> np.ndarray:
    """Per near pair: two vehicles stopped in driving/ramp lanes with their boxes
    interpenetrating by ``penetration_m``, each of which did ``abrupt_from_kmh`` or more at most
    ``stopped_impact_within_s`` before (``last_fast_t`` per row, s) and has a track segment at
    least ``push_min_age_s`` old (``segment_age_s`` per row).

    The wrecks of an impact nobody saw: one vehicle unseen at the impact and until after it had
    stopped (occluded, or dropped under heavy noise), so no contact, kick or abrupt stop was
    observed. Queued vehicles stop metres apart, and their boxes overlap by a metre only through
    errors of several metres; a vehicle that stopped long ago (parked, queued) is none. Nor is a
    box longer than ``stopped_impact_max_length_rel`` times its class's default length: a
    size error (a truck's box measured 25 m long reached into the car stopped behind it)."""
    fr = feat.frames
    plausible = fr.length <= cfg.stopped_impact_max_length_rel * DEFAULT_SIZE_TABLE[fr.cls, 0]
    st = stopped(feat, cfg) & feat.on_road_lane & (segment_age_s >= cfg.push_min_age_s) & plausible
    recent = feat.frames.t - last_fast_t <= cfg.stopped_impact_within_s
    ok = st & recent
    i, j = feat.pair_i, feat.pair_j
    return feat.pair_deep & ok[i] & ok[j]


def stopped(feat: Features, cfg: AccidentConfig) -> np.ndarray:
    """Per row: a vehicle with known speed at most ``stop_speed_mps``."""
    sp = feat.frames.speed
    return feat.is_vehicle & (sp <= cfg.stop_speed_mps)


def touching_stopped(feat: Features, cfg: AccidentConfig) -> np.ndarray:
    """Per near pair: both vehicles stopped with their boxes touching (grown by
    ``contact_margin_m``): crash evidence by itself."""
    st = stopped(feat, cfg)
    i, j = feat.pair_i, feat.pair_j
    return feat.pair_contact & st[i] & st[j] & feat.is_vehicle[i] & feat.is_vehicle[j]


def impact(feat: Features, cfg: AccidentConfig) -> np.ndarray:
    """Per near pair: boxes interpenetrating by ``penetration_m`` while the velocities differ by
    ``contact_closing_mps`` or more: contact (evidence together with hard braking)."""
    fr = feat.frames
    i, j = feat.pair_i, feat.pair_j
    dvx = fr.vx[i] - fr.vx[j]
    dvy = fr.vy[i] - fr.vy[j]
    lim = cfg.contact_closing_mps
    both = feat.is_vehicle[i] & feat.is_vehicle[j]
    return both & feat.pair_deep & (dvx * dvx + dvy * dvy >= lim * lim)


def braking(feat: Features, cfg: AccidentConfig, segment_age_s: np.ndarray) -> np.ndarray:
    """Per row: a vehicle decelerating at ``hard_decel_mps2`` or harder, its track segment at
    least ``brake_min_span_s`` old (``segment_age_s`` per row, s). The deceleration is the slope
    of the speed over the segment's last ``accel_window_s``: right after a segment (re)starts it
    spans two or three samples, and under heavy noise (speeds ±0.6 m/s at 25 Hz) such a slope
    swings by ±20 m/s² — no evidence of anything."""
    return (
        feat.is_vehicle
        & (feat.frames.accel <= -cfg.hard_decel_mps2)
        & (segment_age_s >= cfg.brake_min_span_s)
    )


def braking_contact(feat: Features, cfg: AccidentConfig, segment_age_s: np.ndarray) -> np.ndarray:
    """Per near pair: two vehicles at ``min_speed_kmh`` or more, their boxes touching (grown by
    ``contact_margin_m``) while both brake hard (:func:`braking`): the slide of two wrecks
    locked together after an impact nobody saw (the collider occluded at the moment, or the
    impact between two frames), evidence by itself. Vehicles in traffic brake hard apart, not
    touching: on the heavy-noise tuning scenes no pair but crashed ones did both."""
    sp = feat.frames.speed
    i, j = feat.pair_i, feat.pair_j
    brk = braking(feat, cfg, segment_age_s) & (sp * KMH >= cfg.min_speed_kmh)
    return feat.pair_contact & brk[i] & brk[j]


def abrupt_stop(
    feat: Features, last_fast_t: np.ndarray, last_fast_v: np.ndarray, cfg: AccidentConfig
) -> np.ndarray:
    """Per row: stopped now, and within ``abrupt_within_s`` of last moving at
    ``abrupt_from_kmh`` or more (at time ``last_fast_t`` s with speed ``last_fast_v`` m/s), the
    speed lost at ``abrupt_decel_mps2`` or more on average."""
    t = feat.frames.t
    since = t - last_fast_t
    lost = last_fast_v - feat.frames.speed
    return (
        stopped(feat, cfg)
        & (since <= cfg.abrupt_within_s)
        & (lost >= cfg.abrupt_decel_mps2 * since)
    )


def missed_impact(feat: Features, recently_fast: np.ndarray, cfg: AccidentConfig) -> np.ndarray:
    """Per near pair: one vehicle stopped abruptly in a driving/ramp lane (``recently_fast``
    per row, see :func:`abrupt_stop`), touching another stopped vehicle (boxes grown by
    ``neighbour_margin_m``)."""
    st = stopped(feat, cfg)
    i, j = feat.pair_i, feat.pair_j
    abrupt = recently_fast & st & feat.on_road_lane
    return feat.pair_neighbour & st[i] & st[j] & (abrupt[i] | abrupt[j])
