"""Typed detector configuration: one frozen dataclass per section, loaded from TOML.

Every threshold of the detector lives here, with its unit in its name (``min_speed_kmh``,
``ttc_s``, ``gap_m``, ``speed_mps`` …). Two presets ship as package data:

* ``paper`` — the six accident rules and thresholds of Zimmer et al. (TUMTraf-A), with gaps in
  metres (bumper to bumper along the lane), standing below 0.04 m/s for 1 s, breakdown after 30 s,
  jam below 20 km/h, speeding above 130 km/h; no crash evidence is required.
* ``default`` — roadwatch's own values, tuned on the simulation suite at moderate noise.

:func:`load_config` takes a preset name or a TOML file. A file may name its base preset with a
top-level ``base = "paper"`` (default ``"default"``) and override any subset of keys; unknown
sections or keys, wrong types and wrong units are :class:`~roadwatch.errors.InputError` naming
the file and the key. Presets themselves must set every key (one source of truth: the TOML).

Adding a section (e.g. ``[vision]``): write a frozen dataclass, add it as a field of
:class:`Config`, and add the section to both presets. The loader discovers sections from the
fields of :class:`Config`.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, fields, is_dataclass
from importlib import resources
from pathlib import Path
from typing import Any, get_type_hints

from roadwatch.errors import InputError

#: Names of the presets shipped in ``roadwatch/presets/*.toml``.
PRESETS: tuple[str, ...] = ("default", "paper")
#: Unit suffixes of key names; a key with the right stem but another unit is reported as such.
UNIT_SUFFIXES: tuple[str, ...] = ("_kmh", "_mps", "_mps2", "_s", "_m", "_deg", "_hz")
#: Keys whose value may be negative (all other numbers must be >= 0).
SIGNED_KEYS: frozenset[str] = frozenset({"min_gap_m", "contact_gap_m", "leader_lateral_margin_m"})


@dataclass(frozen=True)
class InputConfig:
    """Which detections the detector uses: those with ``score`` at least ``min_score`` (0..1);
    detections without a score are always used."""

    min_score: float


@dataclass(frozen=True, kw_only=True)
class KinematicsConfig:
    """Velocity, speed and acceleration per track (causal fixed-window regression).

    Velocity is the least-squares slope of the positions over the last ``window_s`` seconds (at
    most ``max_samples`` samples, at least 2) of the current track segment; acceleration the slope
    of the speeds over ``accel_window_s``. A segment restarts after a gap longer than
    ``max_gap_s`` or a position jump implying more than ``max_jump_mps`` (an ID switch).
    """

    window_s: float
    max_samples: int
    accel_window_s: float
    max_gap_s: float
    max_jump_mps: float
    use_given_velocity: bool
    min_heading_speed_mps: float


@dataclass(frozen=True)
class LanesConfig:
    """Lane context: ``margin_m`` widens lanes on each side when locating (m); leaders farther
    than ``max_leader_gap_m`` (bumper to bumper) are ignored; a vehicle ahead is a leader only if
    it overlaps laterally, give or take ``leader_lateral_margin_m`` (m)."""

    margin_m: float
    max_leader_gap_m: float
    leader_lateral_margin_m: float


@dataclass(frozen=True, kw_only=True)
class AccidentConfig:
    """Accidents: the paper's six rules, crash evidence, missed impacts and lateral contact.

    Six rules (vehicle *i*, leader *l*): ``v_i >= min_speed_kmh``; ``v_i > v_l``; ``v_i`` at least
    the speed of every vehicle ahead in the lane; ``gap >= min_gap_m``;
    ``gap < ((v_i - v_l) / closing_divisor_kmh)^2`` (speeds km/h, gap m); ``ttc <= ttc_s``.
    With ``require_evidence`` such a hit is a candidate, confirmed within ``evidence_horizon_s``
    by crash evidence, else withdrawn. Evidence is either both vehicles at or below
    ``stop_speed_mps`` with their boxes (grown by ``contact_margin_m`` on each side) touching, or
    contact (a rear or lateral contact hit, or boxes interpenetrating by ``penetration_m`` while
    their velocities differ by ``contact_closing_mps`` or more) together with a vehicle of the
    incident braking at ``hard_decel_mps2`` or harder, counted only where the track segment is at
    least ``brake_min_span_s`` old (the speed slope of a younger segment spans a few samples:
    under heavy noise it swings by tens of m/s²). For the box tests a vehicle at
    ``box_velocity_speed_mps`` or faster is oriented along its velocity, not its yaw (a noisy
    yaw swings the ends of a long vehicle by metres; 0: the yaw where given). ``contact_*``: rear contact
    (gap <= ``contact_gap_m`` while closing faster than ``contact_closing_mps``) as a candidate.
    ``lateral_*``: boxes of two vehicles both faster than ``lateral_min_speed_kmh`` overlapping by
    at least ``lateral_overlap_m``; with ``lateral_graze_enabled`` also boxes merely touching
    (grown by ``contact_margin_m`` on each side) while both do ``lateral_graze_min_speed_kmh`` or
    more and their speeds differ by at most ``lateral_graze_max_dv_kmh`` (a graze between vehicles alongside, see
    :func:`roadwatch.rules.accident.lateral_contact`). ``missed_enabled``: a vehicle stopped in a driving lane within
    ``abrupt_within_s`` of last moving at ``abrupt_from_kmh`` or more, having lost that speed at
    ``abrupt_decel_mps2`` or more on average (harder than any braking), touching (boxes grown by
    ``neighbour_margin_m``) another stopped vehicle: confirmed at once. ``braking_contact_enabled``:
    two vehicles at ``min_speed_kmh`` or more touching (``contact_margin_m``) while both brake
    hard: confirmed at once (wrecks sliding together after an unseen impact). ``pushed_enabled``:
    a vehicle whose speed rose by ``push_dv_mps`` or more from one detection to the next (in a
    track segment at least ``push_min_age_s`` old: no engine gives that, an impact from behind
    does) with another vehicle behind it in its lane at most ``push_gap_m`` bumper to bumper
    within ``push_within_s`` after: a candidate (the collider is often unseen at the impact
    itself). ``stopped_impact_enabled``: two vehicles stopped in driving/ramp lanes with their
    boxes interpenetrating by ``penetration_m``, both last doing ``abrupt_from_kmh`` or more at
    most ``stopped_impact_within_s`` before, in track segments at least ``push_min_age_s`` old,
    their boxes at most ``stopped_impact_max_length_rel`` times their class's default length:
    a candidate (the wrecks of an impact nobody saw: one of them unseen at the impact and until
    after it stopped). Hits within
    ``merge_radius_m`` of an open accident, or sharing a vehicle, join it (one joining a
    confirmed accident by place alone adds no vehicle: the vehicles queued at a scene are no
    participants); hits that close to a confirmed accident that ended at most ``scene_hold_s``
    before are its aftermath (no new accident); a track at most ``successor_s`` old touching
    one of its vehicles joins it (a crashed vehicle's new id); a confirmed accident lasts while
    one of its vehicles stands, and ends when none did and no hit or evidence was seen for
    ``merge_gap_s``. While an accident is in progress, the other vehicles within
    ``scene_radius_m`` of it raise no standing / breakdown events (the accident explains them).
    An accident raised less than ``evidence_horizon_s`` before the input ends is written as a
    ``candidate``.
    """

    enabled: bool
    min_speed_kmh: float
    min_gap_m: float
    closing_divisor_kmh: float
    ttc_s: float
    require_evidence: bool
    evidence_horizon_s: float
    stop_speed_mps: float
    contact_margin_m: float
    penetration_m: float
    hard_decel_mps2: float
    brake_min_span_s: float
    box_velocity_speed_mps: float
    contact_enabled: bool
    contact_gap_m: float
    contact_closing_mps: float
    lateral_enabled: bool
    lateral_min_speed_kmh: float
    lateral_overlap_m: float
    lateral_graze_enabled: bool
    lateral_graze_min_speed_kmh: float
    lateral_graze_max_dv_kmh: float
    missed_enabled: bool
    braking_contact_enabled: bool
    abrupt_from_kmh: float
    abrupt_decel_mps2: float
    abrupt_within_s: float
    pushed_enabled: bool
    push_dv_mps: float
    push_min_age_s: float
    push_within_s: float
    push_gap_m: float
    stopped_impact_enabled: bool
    stopped_impact_within_s: float
    stopped_impact_max_length_rel: float
    neighbour_margin_m: float
    merge_radius_m: float
    merge_gap_s: float
    scene_radius_m: float
    scene_hold_s: float
    successor_s: float
    confidence: float


@dataclass(frozen=True, kw_only=True)
class StandingConfig:
    """Standing vehicles: speed below ``speed_mps`` held for ``min_s`` (gaps in the condition up
    to ``tolerance_s`` do not break it); once stopped, a vehicle stays stopped until it reaches
    ``leave_speed_mps`` (hysteresis against noisy speeds; at most ``speed_mps``: none). Driving/ramp lane → ``standing_vehicle``, shoulder →
    ``standing_shoulder``. A stop is explained by what is ahead when the next vehicle ahead in
    the lane is at most ``queue_gap_m`` ahead (bumper to bumper) and slower than
    ``queue_speed_kmh`` (``queue_gap_m`` 0: nothing explains a stop); a stop explained within
    the last ``queue_hold_s`` is queued, not a standing vehicle
    (:mod:`roadwatch.rules.standing`); nor is a vehicle at the scene of an accident in progress
    (its own vehicles are: wrecks stand in their lanes); nor, in a driving lane, one in a jam
    (see :class:`BreakdownConfig`).
    A new id that starts standing within ``stitch_radius_m`` of a standing vehicle lost at most
    ``stitch_gap_s`` before continues its stop, and a stop survives a gap of up to
    ``stitch_gap_s`` in its own track (:mod:`roadwatch.pipeline.stitch`; radius 0: neither).
    A standing event (in a lane or on the shoulder) that starts at most ``rejoin_s`` after one of
    the same type with a track in common ended, within ``stitch_radius_m`` of its place, is that
    event (the same vehicle's stop, interrupted by noisy speeds for longer than ``tolerance_s``;
    live, it is raised again; 0: never).
    A stop is also explained by a blocked point just ahead in its lane (a closed lane the sensors
    do not see): one of the lane's ``block_exits`` latest head exits (a slow vehicle with nothing
    slow ahead that left the lane by changing lanes) at most ``block_memory_s`` s ago, from
    ``block_behind_m`` m behind to ``queue_gap_m`` ahead of it (:mod:`roadwatch.pipeline.blocked`;
    ``block_memory_s`` or ``block_exits`` 0: off).
    A **merge wait**: a stop within ``merge_end_m`` of the end of a lane that merges into a
    neighbour (``LaneMap.merge_targets``, an acceleration lane) while a vehicle moves on that
    neighbour is waiting for a gap, not a standing vehicle; such a stop becomes a breakdown only
    after ``merge_wait_max_s`` more than ``breakdown.min_s`` (``merge_end_m`` 0: off). So is a
    stop in the lane it merges into whose box is over the merging lane (halfway through the lane
    change) or within ``merge_beside_m`` of its last ``merge_end_m`` (letting a merger in)."""

    enabled: bool
    speed_mps: float
    leave_speed_mps: float
    queue_gap_m: float
    queue_speed_kmh: float
    queue_hold_s: float
    min_s: float
    tolerance_s: float
    confidence: float
    stitch_gap_s: float
    stitch_radius_m: float
    rejoin_s: float
    block_memory_s: float
    block_behind_m: float
    block_exits: int
    merge_end_m: float
    merge_wait_max_s: float
    merge_beside_m: float


@dataclass(frozen=True, kw_only=True)
class BreakdownConfig:
    """Breakdowns: standing for ``min_s``, on the shoulder, or in a driving lane with nothing
    ahead explaining the stop for ``min_s`` (see :class:`StandingConfig`) and no jam around
    it: at least :data:`roadwatch.rules.standing.JAM_MIN_VEHICLES` vehicles around it (within
    about ``local_window_m`` along the road, centred on it; with ``jam_other_lanes`` only those
    of the other lanes) with a mean speed below ``jam_speed_kmh``. A breakdown that starts at
    most ``rejoin_s`` after another ended at its place (``standing.stitch_radius_m``) is that
    breakdown (0: never). A stop within ``accident.scene_radius_m`` of a confirmed accident that
    ended at most ``after_accident_s`` before is that accident's (a wreck under a new id, a
    vehicle still at the scene), not a breakdown (0: off); so is a stop within
    ``beside_wreck_m`` of one of an accident's vehicles standing, where it was last seen at most
    ``kinematics.max_gap_s`` before (a car waiting beside the wrecks, wherever the accident was
    first seen; 0: off)."""

    enabled: bool
    min_s: float
    jam_speed_kmh: float
    local_window_m: float
    jam_other_lanes: bool
    rejoin_s: float
    after_accident_s: float
    beside_wreck_m: float
    confidence: float


@dataclass(frozen=True, kw_only=True)
class TrafficJamConfig:
    """Traffic jams per carriageway: at least ``min_vehicles`` on its driving lanes with a mean
    speed below ``speed_kmh``, or (``queues``) at least ``min_vehicles`` of them queued
    (:mod:`roadwatch.rules.standing`: a queue behind a blocked lane while the others flow), held
    for ``min_s`` (tolerating gaps of ``tolerance_s``). With ``hold_blocked``, a jam goes on
    while its carriageway has a blocked point (a head exit within ``standing.block_memory_s``:
    a closed lane) and a vehicle standing on its driving lanes, however few wait (such samples
    continue a raised jam, never start or raise one). A jam whose queue's head is at most
    ``cause_radius_m`` from an accident or breakdown is linked to it. Its details are kept
    current while it lasts; live, an update is sent at most every ``update_min_s`` s, when the
    vehicles waiting changed by ``update_vehicles`` or more, the queue's tail moved
    ``update_tail_m`` m or more, or ``update_every_s`` s passed and anything changed (each 0:
    that trigger off; :mod:`roadwatch.pipeline.stages.jams`)."""

    enabled: bool
    speed_kmh: float
    min_vehicles: int
    queues: bool
    cause_radius_m: float
    min_s: float
    tolerance_s: float
    hold_blocked: bool
    confidence: float
    update_min_s: float
    update_vehicles: int
    update_tail_m: float
    update_every_s: float


@dataclass(frozen=True, kw_only=True)
class SpeedingConfig:
    """Speeding: faster than the limit plus ``tolerance_kmh`` for ``min_s``. The limit is the
    lane's ``speed_limit`` where ``use_lane_limit`` and the lane has one, else ``limit_kmh``."""

    enabled: bool
    limit_kmh: float
    use_lane_limit: bool
    tolerance_kmh: float
    min_s: float
    tolerance_s: float
    confidence: float


@dataclass(frozen=True, kw_only=True)
class WrongWayConfig:
    """Wrong-way drivers: faster than ``min_speed_kmh`` with the velocity more than
    ``min_angle_deg`` away from the lane's direction of travel, the box centre at least
    ``edge_margin_m`` inside a lane edge that borders unmapped space and ``end_margin_m`` along
    the lane from an end that opens onto unmapped space, for ``min_s`` and ``min_distance_m``
    (straight-line distance since the condition began). A new wrong-way event is the
    continuation of an earlier one (the same driver after an id switch or a gap in its track)
    when it is detected at most ``continue_s`` after that one's driver was last seen driving the
    wrong way, within ``continue_gate_m`` plus ``continue_gate_mps`` per second of the gap of
    where that driver would be now (carried on along its lane, against the direction of
    travel, at its speed); ``continue_s = 0`` turns this off (see
    :mod:`roadwatch.pipeline.stages.wrong_way`)."""

    enabled: bool
    min_speed_kmh: float
    min_angle_deg: float
    edge_margin_m: float
    end_margin_m: float
    min_distance_m: float
    min_s: float
    tolerance_s: float
    confidence: float
    continue_s: float = 0.0
    continue_gate_m: float = 0.0
    continue_gate_mps: float = 0.0


@dataclass(frozen=True, kw_only=True)
class NearMissConfig:
    """Near misses: the frames of an encounter (:class:`SafetyConfig`) whose smoothed TTC is at
    most ``ttc_s`` (s; with ``ttc_s`` <= ``safety.ttc_max_s`` every near miss is a conflict) while closing at ``min_closing_mps`` (m/s)
    or more, the follower a vehicle at ``min_speed_kmh`` or more, for ``min_duration_s`` (s)
    running (the near miss starts where that run began). Raised as a candidate once the frame's smoothing window is
    complete, confirmed ``confirm_after_s`` later unless an accident involving either vehicle
    was raised meanwhile (then withdrawn); ends after ``merge_gap_s`` without a hit."""

    enabled: bool
    ttc_s: float
    min_closing_mps: float
    min_speed_kmh: float
    min_duration_s: float
    confirm_after_s: float
    merge_gap_s: float
    confidence: float


@dataclass(frozen=True, kw_only=True)
class SafetyConfig:
    """Surrogate safety measures (:mod:`roadwatch.pipeline.stages.conflicts`, docs/safety.md).

    An *encounter* is a follower behind the same leader in its lane in consecutive frames (gaps
    up to ``encounter_gap_s``); it is a *conflict* when its TTC (bumper-to-bumper gap over
    closing speed) falls to ``ttc_max_s`` (SSAM's 1.5 s) or its PET to ``pet_max_s``, while
    closing at ``min_closing_mps`` or more, for at least ``min_duration_s``; gap and closing
    speed are smoothed by a line fitted over ``smooth_s`` centred on each frame (noise would
    otherwise dig false minima), leaving out the closing speeds of frames where either vehicle's
    speed is estimated in a kinematic track segment younger than ``min_track_age_s`` (the
    estimate does not yet span the velocity window: a restarted track's first speeds can be tens
    of m/s off; speeds the input gives are used at once). Types (SSAM): a
    lane change of either vehicle within ``lane_change_window_s`` before the encounter, or paths
    at ``lane_change_angle_deg`` or more, make it ``lane_change``; paths at
    ``crossing_angle_deg`` or more make it ``crossing``; else ``rear_end``. Severity ``high``
    at min TTC <= ``high_ttc_s`` or max DRAC >= ``high_drac_mps2`` (the DRAC of an ordinary
    hard stop, 3.35 m/s2), ``medium`` at min TTC <= ``medium_ttc_s``, else ``low``. A PET is
    looked for within ``pet_horizon_s`` and ``pet_max_rows`` detections of a vehicle's lane
    run before or after the lane change (NaN beyond: the live driver keeps no more)."""

    ttc_max_s: float
    pet_max_s: float
    min_closing_mps: float
    min_duration_s: float
    smooth_s: float
    min_track_age_s: float
    encounter_gap_s: float
    lane_change_window_s: float
    lane_change_angle_deg: float
    crossing_angle_deg: float
    high_ttc_s: float
    high_drac_mps2: float
    medium_ttc_s: float
    pet_horizon_s: float
    pet_max_rows: int


@dataclass(frozen=True, kw_only=True)
class PedestrianConfig:
    """Pedestrians on a driving or ramp lane (and the shoulder with ``include_shoulder``) for
    ``min_s``."""

    enabled: bool
    include_shoulder: bool
    min_s: float
    tolerance_s: float
    confidence: float


@dataclass(frozen=True, kw_only=True)
class VisionConfig:
    """The image verifier (:mod:`roadwatch.vision.verify`) and the hybrid detector.

    A detection counts at score >= ``confidence`` (0..1; the paper 0.8) where it overlaps the
    candidate's projected region by at least ``min_overlap`` (intersection over the smaller box,
    0..1); a camera confirms after ``min_consecutive_frames`` consecutive supported frames; a
    candidate is confirmed by ``min_cameras`` cameras. ``imgsz`` px is the network input (0: the
    model's own), ``nms_iou`` the NMS overlap, ``decode_confidence`` the score kept by decoding.
    The region is a disc of ``region_radius_m`` around the candidate plus its vehicles' boxes;
    frames from ``window_before_s`` before to ``window_after_s`` after the candidate are checked.
    ``candidate_types``: comma-separated rule event types the verifier checks. Accident events
    within ``merge_gap_s`` and ``merge_distance_m`` are one accident. A camera counts as seeing
    a candidate only where its place (the disc up to 2 m) is at least ``min_region_px`` tall in
    network-input pixels (image pixels x the letterbox scale) and at least ``min_visible_share``
    (0..1) of its image rectangle lies inside the image; other cameras may confirm it but
    cannot withdraw it. ``check_withdrawn``: also check the accidents the rules withdrew (a
    true one confirmed by the images counts again). A candidate within ``merge_distance_m`` of an
    accident the images confirmed, raised up to ``site_hold_s`` after it, is that accident.
    """

    confidence: float
    min_consecutive_frames: int
    min_cameras: int
    min_overlap: float
    imgsz: int
    nms_iou: float
    decode_confidence: float
    region_radius_m: float
    window_before_s: float
    window_after_s: float
    candidate_types: str
    merge_gap_s: float
    merge_distance_m: float
    min_region_px: float
    min_visible_share: float
    check_withdrawn: bool
    site_hold_s: float


@dataclass(frozen=True, kw_only=True)
class Config:
    """The whole detector configuration; ``name`` is the preset or file it came from."""

    input: InputConfig
    kinematics: KinematicsConfig
    lanes: LanesConfig
    accident: AccidentConfig
    standing: StandingConfig
    breakdown: BreakdownConfig
    traffic_jam: TrafficJamConfig
    speeding: SpeedingConfig
    wrong_way: WrongWayConfig
    near_miss: NearMissConfig
    safety: SafetyConfig
    pedestrian: PedestrianConfig
    vision: VisionConfig
    name: str = "custom"

    def with_(self, **sections: Any) -> Config:
        """A copy with some keys changed: ``cfg.with_(accident={"ttc_s": 0.5})`` (validated)."""
        data = self.as_dict()
        for sec, values in sections.items():
            if sec not in data:
                raise InputError(f"unknown section [{sec}]", source=self.name, field=sec)
            if is_dataclass(values) and not isinstance(values, type):
                values = dataclasses.asdict(values)
            data[sec].update(values)
        return _build(data, source=self.name, name=self.name)

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """``{section: {key: value}}`` (the TOML layout)."""
        return {
            f.name: dataclasses.asdict(getattr(self, f.name))
            for f in fields(self)
            if f.name != "name"
        }

    @property
    def max_lookback_s(self) -> float:
        """s: the longest time any per-track state must be remembered after a track was last seen
        (the stream frees a track's state after this; a jam's run is a carriageway's, not a
        track's: its tolerance does not count)."""
        k = self.kinematics
        tol = [
            self.standing.tolerance_s,
            self.standing.stitch_gap_s,
            self.speeding.tolerance_s,
            self.wrong_way.tolerance_s,
            self.pedestrian.tolerance_s,
            self.safety.pet_horizon_s,
            self.safety.lane_change_window_s,
        ]
        a = self.accident
        return max(k.max_gap_s, k.window_s, k.accel_window_s, a.abrupt_within_s, a.push_within_s,
                   *tol)  # fmt: skip


def _sections() -> dict[str, type]:
    hints = get_type_hints(Config)
    return {f.name: hints[f.name] for f in fields(Config) if f.name != "name"}


def _suggest(key: str, known: list[str]) -> str:
    stem = key
    for suf in UNIT_SUFFIXES:
        if key.endswith(suf):
            stem = key[: -len(suf)]
            break
    same_stem = [k for k in known if any(k == stem + suf for suf in UNIT_SUFFIXES) and k != key]
    if same_stem:
        return f"wrong unit: expected {' or '.join(repr(k) for k in same_stem)}"
    return f"unknown key (known: {', '.join(known)})"


def _check_value(
    value: Any, typ: type, key: str, section: str, source: str, *, partial: bool
) -> Any:
    where = f"{section}.{key}"
    if typ is bool:
        if not isinstance(value, bool):
            raise InputError(f"expected true or false, got {value!r}", source=source, field=where)
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"expected an integer, got {value!r}", source=source, field=where)
        if value < 0:
            raise InputError(f"must be >= 0, got {value}", source=source, field=where)
        return value
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"expected a number, got {value!r}", source=source, field=where)
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not key.startswith("max_")):
            raise InputError(f"expected a finite number, got {value!r}", source=source, field=where)
        if value < 0 and key not in SIGNED_KEYS:
            raise InputError(f"must be >= 0, got {value}", source=source, field=where)
        if key == "confidence" and value > 1:
            raise InputError(f"must be within 0..1, got {value}", source=source, field=where)
        return value
    if typ is str:
        if not isinstance(value, str):
            raise InputError(f"expected a string, got {value!r}", source=source, field=where)
        return value
    raise TypeError(f"unsupported config type {typ!r} for {where}")  # pragma: no cover


def _build(data: dict[str, Any], *, source: str, name: str) -> Config:
    """Validate a complete ``{section: {key: value}}`` mapping into a :class:`Config`."""
    built: dict[str, Any] = {}
    sections = _sections()
    for sec, value in data.items():
        if sec not in sections:
            raise InputError(
                f"unknown section (known: {', '.join(sections)})", source=source, field=sec
            )
        if not isinstance(value, dict):
            raise InputError("expected a table [section]", source=source, field=sec)
    for sec, cls in sections.items():
        values = data.get(sec)
        if values is None:
            raise InputError("missing section", source=source, field=sec)
        hints = get_type_hints(cls)
        known = [f.name for f in fields(cls)]
        for key in values:
            if key not in hints:
                raise InputError(_suggest(key, known), source=source, field=f"{sec}.{key}")
        kwargs = {}
        for key in known:
            if key not in values:
                raise InputError("missing key", source=source, field=f"{sec}.{key}")
            kwargs[key] = _check_value(values[key], hints[key], key, sec, source, partial=False)
        built[sec] = cls(**kwargs)
    cfg = Config(**built, name=name)
    _check_consistency(cfg, source)
    return cfg


def _check_consistency(cfg: Config, source: str) -> None:
    k = cfg.kinematics
    if k.max_samples < 2:
        raise InputError(
            f"must be at least 2, got {k.max_samples}",
            source=source,
            field="kinematics.max_samples",
        )
    for key in ("window_s", "accel_window_s", "max_gap_s", "max_jump_mps"):
        if getattr(k, key) <= 0:
            raise InputError("must be > 0", source=source, field=f"kinematics.{key}")
    if cfg.vision.min_visible_share > 1:
        raise InputError(
            f"must be within 0..1, got {cfg.vision.min_visible_share}",
            source=source,
            field="vision.min_visible_share",
        )
    if cfg.accident.closing_divisor_kmh <= 0:
        raise InputError("must be > 0", source=source, field="accident.closing_divisor_kmh")


def _read_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"not valid TOML ({err})", source=source) from None


def _preset_data(name: str) -> dict[str, Any]:
    text = resources.files("roadwatch").joinpath("presets", f"{name}.toml").read_text("utf-8")
    return _read_toml(text, f"preset {name}")


def load_config(preset_or_path: str | Path = "default") -> Config:
    """A :class:`Config` from a preset name (``default``, ``paper``) or a TOML file.

    A file overrides keys of its base preset (top-level ``base = "NAME"``, default ``default``).
    Raises :class:`InputError` naming the file and the ``section.key`` for unknown keys, wrong
    types, wrong units or values out of range, and for a name that is neither preset nor file.
    """
    text_name = str(preset_or_path)
    if text_name in PRESETS and not Path(text_name).is_file():
        return _build(_preset_data(text_name), source=f"preset {text_name}", name=text_name)
    path = Path(preset_or_path)
    if not path.is_file():
        raise InputError(
            f"no such config file, and not a preset (presets: {', '.join(PRESETS)})",
            source=path,
        )
    try:
        text = path.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read config ({err})", source=path) from None
    user = _read_toml(text, str(path))
    base = user.pop("base", "default")
    if not isinstance(base, str) or base not in PRESETS:
        raise InputError(
            f"base must be one of {', '.join(PRESETS)}, got {base!r}", source=path, field="base"
        )
    data = _preset_data(base)
    sections = _sections()
    for sec, values in user.items():
        if sec not in sections:
            raise InputError(
                f"unknown section (known: {', '.join(sections)})", source=path, field=sec
            )
        if not isinstance(values, dict):
            raise InputError("expected a table [section]", source=path, field=sec)
        data[sec] = {**data[sec], **values}
    return _build(data, source=str(path), name=str(path))
