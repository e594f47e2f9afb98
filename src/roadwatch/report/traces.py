"""Traces of the vehicles of an event: speed (km/h), gap to the leader (m), time to collision (s)
and deceleration (m/s²) against time, with the rule thresholds as dashed lines and, under the
speed panel, the moments each rule held (the paper's six rules together, rear contact, hard
braking) for each vehicle. Values are the detector's own features over the window
(:func:`roadwatch.report.data.window_features`).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from roadwatch.config import Config
from roadwatch.events import Event
from roadwatch.pipeline.stages import segment_age
from roadwatch.recording import Recording
from roadwatch.report.data import KMH, event_time, window_features
from roadwatch.report.style import event_colour, new_figure
from roadwatch.road.lanes import LaneMap
from roadwatch.rules import accident as acc_rules

#: s shown before the event's start and after its detection.
BEFORE_S = 8.0
AFTER_S = 6.0
#: s: TTC values above this are drawn at this value (infinite TTC: not closing).
TTC_CAP_S = 10.0
#: km/h: spacing below zero of the rows of rule marks, and of the vehicles within a row.
RULE_ROW_KMH = 12.0
RULE_TRACK_KMH = 2.0
#: Vehicles traced at most (the first ``track_ids`` of the event).
MAX_TRACKS = 4
#: Inches: figure height.
HEIGHT_IN = 7.0
#: Line colours of the traced vehicles.
TRACK_COLOURS: tuple[str, ...] = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def rule_masks(feat, cfg: Config) -> dict[str, np.ndarray]:
    """Per row: where each shown rule held (names as the figure labels them)."""
    return {
        "six rules": acc_rules.six_rules(feat, cfg.accident),
        "rear contact": acc_rules.rear_contact(feat, cfg.accident),
        "hard braking": acc_rules.braking(
            feat, cfg.accident, segment_age(feat.frames.t, feat.frames.segment_start)
        ),
    }


def event_traces(
    rec: Recording,
    lanes: LaneMap,
    event: Event,
    cfg: Config,
    *,
    before_s: float = BEFORE_S,
    after_s: float = AFTER_S,
) -> Figure:
    """The traces figure (see the module docstring) over ``start - before_s .. detected +
    after_s``."""
    t0 = event.start_time - before_s
    t1 = min(event.end_time, event_time(event)) + after_s
    wf = window_features(rec, lanes, cfg, t0, t1)
    fig = new_figure(HEIGHT_IN, fixed=True)
    axes = fig.subplots(4, 1, sharex=True)
    ax_v, ax_gap, ax_ttc, ax_dec = axes
    masks = rule_masks(wf.feat, cfg) if wf is not None else {}
    tracks = event.track_ids[:MAX_TRACKS]
    for n, tid in enumerate(tracks):
        rows = wf.rows_of(tid) if wf is not None else np.array([], dtype=np.int64)
        if not rows.size:
            continue
        colour = TRACK_COLOURS[n % len(TRACK_COLOURS)]
        fr = wf.feat.frames
        t = fr.t[rows]
        ax_v.plot(t, fr.speed[rows] * KMH, color=colour, label=f"track {tid}")
        ax_gap.plot(t, wf.feat.ctx.gap_m[rows], color=colour)
        ax_ttc.plot(t, np.minimum(wf.feat.ctx.ttc_s[rows], TTC_CAP_S), color=colour)
        ax_dec.plot(t, -fr.accel[rows], color=colour)
        for k, (name, mask) in enumerate(masks.items()):
            held = t[mask[rows]]
            level = -RULE_ROW_KMH * (k + 1) - RULE_TRACK_KMH * n
            ax_v.plot(held, np.full(held.shape, level), "|", color=colour, ms=5)
            if n == 0:
                ax_v.annotate(
                    name, (t1, -RULE_ROW_KMH * (k + 1)), fontsize=6, va="center", ha="right"
                )
    acc = cfg.accident
    ax_v.axhline(acc.min_speed_kmh, ls="--", color="grey", lw=0.8)
    ax_v.annotate(f"rule 1: {acc.min_speed_kmh:g} km/h", (t0, acc.min_speed_kmh), fontsize=7)
    ax_gap.axhline(acc.min_gap_m, ls="--", color="grey", lw=0.8)
    ax_gap.annotate(f"rule 4: gap ≥ {acc.min_gap_m:g} m", (t0, acc.min_gap_m), fontsize=7)
    ax_gap.axhline(acc.contact_gap_m, ls=":", color="grey", lw=0.8)
    ax_ttc.axhline(acc.ttc_s, ls="--", color="grey", lw=0.8)
    ax_ttc.annotate(f"rule 6: TTC ≤ {acc.ttc_s:g} s", (t0, acc.ttc_s), fontsize=7)
    ax_ttc.axhline(cfg.near_miss.ttc_s, ls=":", color="grey", lw=0.8)
    ax_ttc.annotate(f"near miss: {cfg.near_miss.ttc_s:g} s", (t0, cfg.near_miss.ttc_s), fontsize=7)
    ax_dec.axhline(acc.hard_decel_mps2, ls="--", color="grey", lw=0.8)
    ax_dec.annotate(
        f"hard braking: {acc.hard_decel_mps2:g} m/s²", (t0, acc.hard_decel_mps2), fontsize=7
    )
    colour = event_colour(event.type)
    for ax in axes:
        ax.axvline(event.start_time, color=colour, lw=1.0)
        ax.axvline(event_time(event), color=colour, lw=1.0, ls="--")
    ax_v.set_ylabel("speed (km/h)")
    ax_gap.set_ylabel("gap (m)")
    ax_ttc.set_ylabel("TTC (s)")
    ax_ttc.set_ylim(0.0, TTC_CAP_S * 1.05)
    ax_dec.set_ylabel("decel. (m/s²)")
    ax_dec.set_xlabel("time (s); solid: start, dashed: detected")
    ax_dec.set_xlim(t0, t1)
    if ax_v.lines:
        ax_v.legend(fontsize=7, loc="upper right")
    ax_v.set_title(f"{event.type.replace('_', ' ')}: vehicles {', '.join(tracks)}", fontsize=9)
    return fig
