"""SUMO worker: carries out one scenario plan in libsumo, in a process of its own.

Run by :mod:`roadwatch.sim.run` as ``python _sumo_worker.py CONFIG.json`` (by path, so that it
imports neither roadwatch nor pyarrow: libsumo 1.28 is built against Arrow 23 and must not share
a process with another pyarrow). SUMO writes the floating-car data (``--fcd-output`` Parquet);
this script steers the scripted vehicles through TraCI calls and writes a JSON result with every
collision SUMO reported and what the incident logic did.

Only the standard library and libsumo are used. Units: s, m, m/s, m/s².
"""

from __future__ import annotations

import json
import math
import os
import sys

os.environ.setdefault("LIBSUMO_AS_TRACI", "quiet")

import libsumo as ls

#: m/s²: how hard a wreck slides to a standstill after the impact.
WRECK_DECEL = 8.0
#: m: bumper gap a rear-ender is put back to after the impact (crumpled, touching).
WRECK_CONTACT_GAP_M = 0.05
#: kg: vehicle masses for the momentum of an impact, by SUMO type.
MASS_KG = {"car": 1500.0, "van": 2500.0, "truck": 12000.0, "semi": 25000.0, "wrongway": 1500.0}
DEFAULT_MASS_KG = 1500.0
#: m/s²: the hardest a scripted driver brakes.
MAX_DECEL = 9.5
#: Speed mode / lane-change mode that switch all of SUMO's safety checks off.
ALL_CHECKS_OFF = 0
#: SUMO's default speed mode, and the same without the deceleration limit (emergency braking).
SPEED_MODE_DEFAULT = 31
SPEED_MODE_NO_DECEL_LIMIT = 27
#: SUMO's default lane-change mode.
LC_MODE_DEFAULT = 1621
#: s: a search for the incident's vehicles gives up after this long.
SEEK_TIMEOUT_S = 120.0
#: m: rear-end / pile-up / near-miss leaders are picked this far into the FOV edge (front bumper).
LEADER_WINDOW_M = (20.0, 110.0)
#: m: largest bumper gap (SUMO's follower distance + minGap) of a rear-end / pile-up chain link.
CHAIN_MAX_GAP_M = {"rear_end": 45.0, "pileup": 60.0}
#: m/s: slowest speed of a vehicle picked for a crash or a near miss.
MIN_PICK_SPEED = 15.0
#: m: side-swipe pairs: largest difference of the front bumpers when picked.
SIDE_MAX_OFFSET_M = 4.0
SIDE_WINDOW_M = (10.0, 150.0)
#: m: breakdown candidates are this far (front bumper) before the stop position.
BREAKDOWN_LEAD_M = (180.0, 320.0)
#: s: stop duration of a broken-down vehicle (for the rest of the run).
BREAKDOWN_STOP_S = 1.0e6
#: m: a ramp breakdown's vehicle is picked at least this far before the ramp's end.
RAMP_BREAKDOWN_LEAD_M = 50.0
#: s: yellow time of the jam's queue-head signal before each red.
JAM_YELLOW_S = 4.0
#: m: near miss: follower bumper gap range at the pick.
NEAR_GAP_M = (10.0, 38.0)
#: s: the leader keeps its low speed this long after the follower has matched it ...
NEAR_HOLD_S = 2.0
#: s: ... or this long, if the follower never had to brake.
NEAR_RELEASE_S = 6.0
#: m/s: the follower has matched the leader's speed once it closes in slower than this (its
#: last-moment braking approaches the leader's speed only asymptotically, step by step).
NEAR_MATCHED_MPS = 0.05
#: s: a near-miss manoeuvre not over this long after the pick is abandoned (and the scenario
#: redrawn).
NEAR_MAX_MANOEUVRE_S = 40.0
#: m: wrong way: oncoming vehicles beside its lane are held out of it, and those in its way
#: brake, within this distance ahead of it.
EVADE_AHEAD_M = 300.0
#: s: duration of the requested evasive lane change; m/s² of the evasive braking.
EVADE_HOLD_S = 10.0
EVADE_DECEL = 7.0
#: m/s: lateral speed of a standing vehicle blocked by the wrong-way driver (SUMO's default 0
#: would leave both standing face to face); the SUMO lane-change parameter that sets it.
EVADE_LAT_STANDING_MPS = 0.4
LAT_STANDING_PARAM = "laneChangeModel.lcMaxSpeedLatStanding"
#: Wrong-way driver: m/s² braking and acceleration, m gap it keeps to what blocks its way,
#: m lateral clearance below which a vehicle blocks it.
WW_DECEL = 6.0
WW_ACCEL = 2.0
WW_STOP_GAP_M = 6.0
WW_LAT_MARGIN_M = 0.5
#: rad: a car's yaw off the road direction, at most (as in roadwatch.sim.tracks: atan 0.3).
MAX_YAW_OFF_ROAD = math.atan(0.3)
#: m: the wrong-way driver leaves the simulation this far behind the FOV (upstream end).
WW_REMOVE_BEHIND_M = 300.0
#: s: oncoming drivers start clearing the lane this long before the wrong-way driver appears.
WW_PRECLEAR_S = 30.0
#: m: the inner lane is closed within this distance ahead of it (in the network on the edges
#: that end within the field of view; everywhere its drivers are asked to leave it); the classes
#: still allowed on a closed lane.
WW_CLOSE_AHEAD_M = 800.0
WW_CLOSED_ALLOW = ["emergency", "authority"]
#: m: half the width of the wrong-way car (before it is on the road).
WW_HALF_WIDTH_M = 0.925
WW_LENGTH_M = 4.6
#: m: the longest vehicle type (bounds the search for vehicles beside the wrong-way car).
MAX_VEHICLE_LENGTH_M = 16.5


def _safe(fn, *args):
    try:
        return fn(*args)
    except ls.TraCIException:
        return None


class Wrecks:
    """Every vehicle SUMO reports in a collision becomes a wreck: it slides to a halt and stays.

    At each impact collider and victim take their common speed (an inelastic collision), so a
    wreck does not slide through the vehicle it hit.
    """

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.speed: dict[str, float] = {}
        self.seen: set[tuple[str, str]] = set()
        self.collisions: list[dict] = []

    def observe(self, t: float) -> None:
        for c in ls.simulation.getCollisions():
            key = (c.collider, c.victim)
            if key in self.seen:
                continue
            self.seen.add(key)
            self.collisions.append(
                {
                    "time": t,
                    "collider": c.collider,
                    "victim": c.victim,
                    "collider_type": c.colliderType,
                    "victim_type": c.victimType,
                    "collider_speed": c.colliderSpeed,
                    "victim_speed": c.victimSpeed,
                    "type": c.type,
                    "lane": c.lane,
                    "pos": c.pos,
                }
            )
            # a plastic impact: both move on at the common speed (momentum kept), then slide
            m_c = MASS_KG.get(c.colliderType.split("@")[0], DEFAULT_MASS_KG)
            m_v = MASS_KG.get(c.victimType.split("@")[0], DEFAULT_MASS_KG)
            v_c = self.speed.get(c.collider, c.colliderSpeed)
            v_v = self.speed.get(c.victim, c.victimSpeed)
            v_common = (m_c * v_c + m_v * v_v) / (m_c + m_v)
            for vid in (c.collider, c.victim):
                self.make(vid, v_common)
            if c.type == "collision":
                self.separate(c.collider, c.victim)

    def separate(self, collider: str, victim: str) -> None:
        """SUMO sees the contact a step late: put a rear-ender back to touching its victim."""
        lane = _safe(ls.vehicle.getLaneID, collider)
        if lane is None or lane != _safe(ls.vehicle.getLaneID, victim):
            return
        back = ls.vehicle.getLanePosition(victim) - ls.vehicle.getLength(victim)
        if ls.vehicle.getLanePosition(collider) > back - WRECK_CONTACT_GAP_M and back > 0.0:
            _safe(ls.vehicle.moveTo, collider, lane, back - WRECK_CONTACT_GAP_M)

    def make(self, vid: str, speed: float) -> None:
        if vid not in self.speed:
            if _safe(ls.vehicle.getSpeed, vid) is None:
                return
            ls.vehicle.setSpeedMode(vid, ALL_CHECKS_OFF)
            ls.vehicle.setLaneChangeMode(vid, ALL_CHECKS_OFF)
            _safe(ls.vehicle.changeSublane, vid, 0.0)
        self.speed[vid] = speed

    def step(self) -> None:
        for vid, v in self.speed.items():
            v = max(0.0, v - WRECK_DECEL * self.dt)
            self.speed[vid] = v
            _safe(ls.vehicle.setSpeed, vid, v)


def lane_vehicles(edge: str, index: int) -> list[tuple[str, float]]:
    """(vehicle, lane position of its front bumper) on lane ``index`` of ``edge``."""
    ids = _safe(ls.lane.getLastStepVehicleIDs, f"{edge}_{index}") or ()
    return [(v, ls.vehicle.getLanePosition(v)) for v in ids]


def lane_order(cfg: dict, first: int) -> list[int]:
    """Driving lanes, the planned one first."""
    n = cfg["road"]["n_lanes"]
    return [first] + [k for k in range(1, n + 1) if k != first]


class Incident:
    """Base: picks its vehicles after ``incident_time``, then steers them every step."""

    def __init__(self, cfg: dict, wrecks: Wrecks) -> None:
        self.cfg = cfg
        self.inc = cfg["incident"]
        self.dt = cfg["step_s"]
        self.wrecks = wrecks
        self.t0: float | None = None
        self.log: dict = {"vehicles": [], "events": []}
        self.scripted: set[str] = set()

    def step(self, t: float) -> None:
        if self.t0 is None:
            if t >= self.cfg["incident_time"] and self.seek(t):
                self.t0 = t
                self.log["trigger_time"] = t
            elif t >= self.cfg["incident_time"] + SEEK_TIMEOUT_S and "failed" not in self.log:
                self.log["failed"] = f"no suitable vehicles found within {SEEK_TIMEOUT_S} s"
            return
        self.drive(t)

    def seek(self, t: float) -> bool:
        return False

    def drive(self, t: float) -> None:
        pass

    def take(self, vid: str) -> None:
        """Switch SUMO's safety checks off for a scripted vehicle."""
        ls.vehicle.setSpeedMode(vid, ALL_CHECKS_OFF)
        ls.vehicle.setLaneChangeMode(vid, ALL_CHECKS_OFF)
        self.scripted.add(vid)


class Normal(Incident):
    def step(self, t: float) -> None:
        pass


class RearEnd(Incident):
    """A leader stops abruptly; ``followers`` drivers behind it react late and crash into it."""

    def seek(self, t: float) -> bool:
        n = int(self.inc["followers"])
        max_gap = CHAIN_MAX_GAP_M[self.cfg["kind"]]
        for lane in lane_order(self.cfg, self.inc["lane"]):
            for vid, pos in lane_vehicles("fov", lane):
                if not LEADER_WINDOW_M[0] <= pos <= LEADER_WINDOW_M[1]:
                    continue
                if ls.vehicle.getSpeed(vid) < MIN_PICK_SPEED:
                    continue
                chain = [vid]
                while len(chain) <= n:
                    fol = ls.vehicle.getFollower(chain[-1], max_gap)
                    if not fol or not fol[0]:
                        break
                    fid, dist = fol
                    gap = dist + ls.vehicle.getMinGap(fid)
                    if gap > max_gap or ls.vehicle.getSpeed(fid) < MIN_PICK_SPEED:
                        break
                    if ls.vehicle.getLaneIndex(fid) != lane:
                        break
                    chain.append(fid)
                if len(chain) == n + 1:
                    self.chain = chain
                    self.v = {c: ls.vehicle.getSpeed(c) for c in chain}
                    for c in chain:
                        self.take(c)
                    self.log["vehicles"] = chain
                    self.log["lane"] = lane
                    return True
        return False

    def drive(self, t: float) -> None:
        a_lead = self.inc["leader_decel"]
        a_fol = self.inc["follower_decel"]
        react = self.inc["reaction_s"]
        for k, vid in enumerate(self.chain):
            if vid in self.wrecks.speed:
                continue
            if k == 0:
                self.v[vid] = max(0.0, self.v[vid] - a_lead * self.dt)
            elif t - self.t0 >= k * react:
                self.v[vid] = max(0.0, self.v[vid] - a_fol * self.dt)
            _safe(ls.vehicle.setSpeed, vid, self.v[vid])


class SideSwipe(Incident):
    """A driver changes lane into a vehicle driving alongside (sublane model)."""

    def seek(self, t: float) -> bool:
        d = int(self.inc["direction"])
        width = self.cfg["road"]["lane_width_m"]
        for lane in lane_order(self.cfg, self.inc["lane"]):
            other = lane + d
            if not 1 <= other <= self.cfg["road"]["n_lanes"]:
                continue
            beside = lane_vehicles("fov", other)
            for vid, pos in lane_vehicles("fov", lane):
                if not SIDE_WINDOW_M[0] <= pos <= SIDE_WINDOW_M[1]:
                    continue
                if ls.vehicle.getSpeed(vid) < MIN_PICK_SPEED:
                    continue
                for bid, bpos in beside:
                    if (
                        abs(bpos - pos) <= SIDE_MAX_OFFSET_M
                        and ls.vehicle.getSpeed(bid) >= MIN_PICK_SPEED
                    ):
                        self.pair = (vid, bid)
                        v = ls.vehicle.getSpeed(vid)
                        for c in self.pair:
                            self.take(c)
                            ls.vehicle.setSpeed(c, v)
                        ls.vehicle.changeSublane(vid, d * width)
                        self.log["vehicles"] = [vid, bid]
                        self.log["lane"] = lane
                        self.log["target_lane"] = other
                        return True
        return False


class Breakdown(Incident):
    """A vehicle breaks down and comes to rest at ``stop_x`` on the shoulder or a driving lane."""

    def seek(self, t: float) -> bool:
        lane_target = int(self.inc["lane"])
        fov_start = self.cfg["road"]["fov_start_m"]
        stop_x = float(self.inc["stop_x"])
        lanes = (
            [1, *range(2, self.cfg["road"]["n_lanes"] + 1)]
            if lane_target == 0
            else lane_order(self.cfg, lane_target)
        )
        for lane in lanes:
            for edge, offset in (("up", 0.0), ("fov", fov_start)):
                for vid, pos in lane_vehicles(edge, lane):
                    ahead = stop_x - (offset + pos)
                    if not BREAKDOWN_LEAD_M[0] <= ahead <= BREAKDOWN_LEAD_M[1]:
                        continue
                    if vid in self.wrecks.speed:
                        continue
                    stop_lane = lane_target if lane_target == 0 else lane
                    if stop_lane == 0:
                        ls.vehicle.setVehicleClass(vid, "emergency")
                    try:
                        ls.vehicle.setStop(
                            vid,
                            "fov",
                            pos=stop_x - fov_start,
                            laneIndex=stop_lane,
                            duration=BREAKDOWN_STOP_S,
                        )
                    except ls.TraCIException:
                        continue
                    self.log["vehicles"] = [vid]
                    self.log["lane"] = stop_lane
                    self.log["stop_x"] = stop_x
                    return True
        return False


class RampBreakdown(Incident):
    """A vehicle from the on-ramp breaks down on the acceleration lane (lane 0 of the ``fov``
    edge) and comes to rest at ``stop_x``; the ramp's other vehicles merge past it."""

    def seek(self, t: float) -> bool:
        fov_start = self.cfg["road"]["fov_start_m"]
        stop_x = float(self.inc["stop_x"])
        ramp = self.cfg["ramp_edge"]
        length = ls.lane.getLength(f"{ramp}_0")
        for vid, pos in lane_vehicles(ramp, 0):
            if pos > length - RAMP_BREAKDOWN_LEAD_M or vid in self.wrecks.speed:
                continue
            try:
                ls.vehicle.setStop(
                    vid, "fov", pos=stop_x - fov_start, laneIndex=0, duration=BREAKDOWN_STOP_S
                )
            except ls.TraCIException:
                continue
            ls.vehicle.setLaneChangeMode(vid, ALL_CHECKS_OFF)  # it stays on the lane it stops in
            self.log["vehicles"] = [vid]
            self.log["lane"] = self.inc["lane"]
            self.log["stop_x"] = stop_x
            return True
        return False


class Jam(Incident):
    """A queue: a signal past the FOV (out of the sensors' sight) cycles long red, short green."""

    def __init__(self, cfg: dict, wrecks: Wrecks) -> None:
        super().__init__(cfg, wrecks)
        self.tls = cfg["jam_tls"]
        self.n_links = len(ls.trafficlight.getRedYellowGreenState(self.tls))
        self.state = ""
        self.set("G")

    def set(self, s: str) -> None:
        if s != self.state:
            ls.trafficlight.setRedYellowGreenState(self.tls, s * self.n_links)
            self.state = s

    def step(self, t: float) -> None:
        t_start = self.cfg["incident_time"]
        if t < t_start:
            return
        if self.t0 is None:
            self.t0 = t
            self.log["trigger_time"] = t
        # yellow, red, green, yellow, red, ... (the first yellow starts at incident_time)
        cycle = JAM_YELLOW_S + self.inc["red_s"] + self.inc["green_s"]
        phase = (t - t_start) % cycle
        if phase < JAM_YELLOW_S:
            self.set("y")
        elif phase < JAM_YELLOW_S + self.inc["red_s"]:
            self.set("r")
        else:
            self.set("G")


class NearMiss(Incident):
    """A leader brakes hard; its follower brakes at the last moment and stops short of it."""

    def seek(self, t: float) -> bool:
        for lane in lane_order(self.cfg, self.inc["lane"]):
            for vid, pos in lane_vehicles("fov", lane):
                if not LEADER_WINDOW_M[0] <= pos <= LEADER_WINDOW_M[1]:
                    continue
                v = ls.vehicle.getSpeed(vid)
                if v < MIN_PICK_SPEED:
                    continue
                fol = ls.vehicle.getFollower(vid, NEAR_GAP_M[1])
                if not fol or not fol[0]:
                    continue
                fid, dist = fol
                gap = dist + ls.vehicle.getMinGap(fid)
                vf = ls.vehicle.getSpeed(fid)
                if not NEAR_GAP_M[0] <= gap <= NEAR_GAP_M[1] or vf < MIN_PICK_SPEED:
                    continue
                if ls.vehicle.getLaneIndex(fid) != lane:
                    continue
                self.leader, self.follower = vid, fid
                self.vl, self.vf = v, vf
                self.v_end = v * self.inc["leader_end_ratio"]
                self.phase_l = "brake"
                self.phase_f = "cruise"
                self.t_hold = None
                self.min_ttc = math.inf
                self.min_gap = math.inf
                self.take(vid)
                self.take(fid)
                self.log["vehicles"] = [vid, fid]
                self.log["lane"] = lane
                return True
        return False

    def gap(self) -> float:
        xl, _yl = ls.vehicle.getPosition(self.leader)
        xf, _yf = ls.vehicle.getPosition(self.follower)
        return (xl - ls.vehicle.getLength(self.leader)) - xf

    def release(self, vid: str) -> None:
        _safe(ls.vehicle.setSpeed, vid, -1.0)
        _safe(ls.vehicle.setSpeedMode, vid, SPEED_MODE_DEFAULT)
        _safe(ls.vehicle.setLaneChangeMode, vid, LC_MODE_DEFAULT)
        self.scripted.discard(vid)

    def abandon(self, t: float, why: str) -> None:
        """Stop steering the pair (releasing whichever is still driving) and report ``failed``
        (so that the scenario is redrawn)."""
        for vid in (self.leader, self.follower):
            if vid in self.scripted and vid not in self.wrecks.speed:
                self.release(vid)
        self.phase_l = self.phase_f = "free"
        self.log.setdefault("failed", f"near miss at {t:.2f} s: {why}")

    def drive(self, t: float) -> None:
        if self.phase_l == "free" and self.phase_f == "free":
            return
        present = set(ls.vehicle.getIDList())
        gone = [v for v in (self.leader, self.follower) if v not in present]
        if gone and self.phase_f == "free":  # the near miss is over: nothing left to steer
            self.phase_l = "free"
            return
        if gone:  # arrived at the end of the road (or removed) while still steered
            self.abandon(t, f"{', '.join(gone)} left the network during the manoeuvre")
            return
        if self.leader in self.wrecks.speed or self.follower in self.wrecks.speed:
            self.abandon(t, "a vehicle of the pair collided")
            return
        if self.phase_f != "free" and t - self.t0 > NEAR_MAX_MANOEUVRE_S:
            self.abandon(t, f"the manoeuvre was not over after {NEAR_MAX_MANOEUVRE_S:g} s")
            return
        a_l = 0.0
        if self.phase_l == "brake":
            a_l = self.inc["leader_decel"]
            self.vl = max(self.v_end, self.vl - a_l * self.dt)
            ls.vehicle.setSpeed(self.leader, self.vl)
            if self.vl <= self.v_end:
                self.phase_l, self.t_hold = "hold", t
        elif self.phase_l == "hold":
            follower_done = self.phase_f == "free"
            waited = t - self.t_hold >= NEAR_RELEASE_S and self.phase_f == "cruise"
            if (follower_done and t - self.t_follower_free >= NEAR_HOLD_S) or waited:
                self.release(self.leader)
                self.phase_l = "free"
                self.log["leader_released"] = t
        if self.phase_f == "free":
            return
        vl = ls.vehicle.getSpeed(self.leader)
        gap = self.gap()
        closing = self.vf - vl
        self.min_gap = min(self.min_gap, gap)
        if closing > 0:
            self.min_ttc = min(self.min_ttc, gap / closing)
        rel = (
            closing * closing / (2.0 * max(gap - self.inc["min_gap"], 0.05)) if closing > 0 else 0.0
        )
        if self.phase_f == "cruise" and rel >= self.inc["rel_decel"]:
            self.phase_f = "brake"
            self.log["follower_brake_time"] = t
        # braking ends when it has matched the leader's speed or reached its closest approach
        matched = closing <= NEAR_MATCHED_MPS or gap <= self.inc["min_gap"]
        if (self.phase_f == "brake" and matched) or self.phase_l == "free":
            self.release(self.follower)
            self.phase_f = "free"
            self.t_follower_free = t
            self.log["follower_released"] = t
        elif self.phase_f == "brake":
            self.vf = max(0.0, self.vf - min(a_l + rel, MAX_DECEL) * self.dt)
            ls.vehicle.setSpeed(self.follower, self.vf)
        else:
            ls.vehicle.setSpeed(self.follower, self.vf)
        self.log["worker_min_gap"] = self.min_gap
        self.log["worker_min_ttc"] = self.min_ttc if math.isfinite(self.min_ttc) else None


class WrongWay(Incident):
    """A car drives against the traffic on the inner lane; oncoming drivers evade or brake."""

    VID = "wrongway.0"

    def __init__(self, cfg: dict, wrecks: Wrecks) -> None:
        super().__init__(cfg, wrecks)
        road = cfg["road"]
        speed = float(self.inc["speed"])
        depart = max(0.0, cfg["incident_time"] - (road["length_m"] - road["fov_end_m"]) / speed)
        ls.vehicle.add(
            self.VID,
            "ww_route",
            typeID="wrongway",
            depart=f"{depart:.2f}",
            departLane="0",
            departPos="0",
            departSpeed=f"{speed:.2f}",
        )
        self.speed = speed
        self.braking: set[str] = set()
        self.edges = cfg["edges"]
        self.log["vehicles"] = [self.VID]
        self.log["lane"] = road["n_lanes"]
        self.log["depart"] = depart
        self.depart = depart
        self.closed: set[str] = set()

    def step(self, t: float) -> None:
        road = self.cfg["road"]
        if self.VID not in self.cfg["_present"]:
            if self.t0 is None and t >= self.depart - WW_PRECLEAR_S:
                # not on the road yet: oncoming drivers clear its lane where it is about to be
                x_virtual = road["length_m"] + self.speed * (self.depart - t)
                y = road["shoulder_width_m"] + (road["n_lanes"] - 0.5) * road["lane_width_m"]
                self.evade(x_virtual, y, WW_HALF_WIDTH_M, brake=False)
            return
        if self.t0 is None:
            self.t0 = t
            self.log["trigger_time"] = t
            ls.vehicle.setSpeedMode(self.VID, ALL_CHECKS_OFF)
            ls.vehicle.setMaxSpeed(self.VID, self.speed)
            self.v = self.speed
            tc = ls.constants
            ls.vehicle.subscribeContext(
                self.VID,
                tc.CMD_GET_VEHICLE_VARIABLE,
                EVADE_AHEAD_M + MAX_VEHICLE_LENGTH_M,
                [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_LENGTH, tc.VAR_WIDTH],
            )
        x_ww, y_ww = ls.vehicle.getPosition(self.VID)  # front bumper, heading -x
        if x_ww < road["fov_start_m"] - WW_REMOVE_BEHIND_M:
            tc = ls.constants
            ls.vehicle.unsubscribeContext(
                self.VID, tc.CMD_GET_VEHICLE_VARIABLE, EVADE_AHEAD_M + MAX_VEHICLE_LENGTH_M
            )
            ls.vehicle.remove(self.VID)  # out of sight: no need to drive through the on-ramp zone
            self.cfg["_present"].discard(self.VID)
            for vid in self.braking:
                _safe(ls.vehicle.setSpeed, vid, -1.0)
                _safe(ls.vehicle.setSpeedMode, vid, SPEED_MODE_DEFAULT)
            self.braking.clear()
            self.close_lane(-math.inf)  # reopen everything
            return
        nearest = self.evade(x_ww, y_ww, 0.5 * ls.vehicle.getWidth(self.VID), brake=True)
        # the wrong-way driver, too, brakes for what is in its way and waits until it moved aside
        allow = math.sqrt(2.0 * WW_DECEL * max(0.5 * (nearest - WW_STOP_GAP_M), 0.0))
        allow = min(allow, self.speed)
        self.v = max(min(allow, self.v + WW_ACCEL * self.dt), self.v - MAX_DECEL * self.dt, 0.0)
        ls.vehicle.setSpeed(self.VID, self.v)

    def close_lane(self, x_ww: float) -> None:
        """Close the inner lane ahead of the wrong-way driver (a moving lane closure, as after a
        warning): SUMO's drivers leave it strategically and none enters; reopen it behind.

        Only edges that end within the field of view are closed. A closed edge ends the lane of
        the edge before it at their node, and the edges past the field of view are short (60 m
        to the jam node): closing them gave the drivers near those nodes a few metres to leave
        the lane, and in ~1,900 veh/h per lane one that found no gap stopped at the node for good
        (a gridlock of SUMO's sublane model; `wrong_way` seed 11 of the curved scenes). Past the
        field of view its drivers are asked to leave the lane instead (:meth:`evade`)."""
        road = self.cfg["road"]
        n = road["n_lanes"]
        for edge, (x0, x1) in self.edges.items():
            closed = x1 >= x_ww - WW_CLOSE_AHEAD_M and x0 <= x_ww and x1 <= road["fov_end_m"]
            if closed != (edge in self.closed):
                lane = f"{edge}_{n}"
                if closed:
                    ls.lane.setAllowed(lane, WW_CLOSED_ALLOW)
                    self.closed.add(edge)
                else:
                    ls.lane.setAllowed(lane, [])  # all classes again
                    self.closed.discard(edge)

    def evade(self, x_ww: float, y_ww: float, half_w: float, *, brake: bool) -> float:
        """Oncoming vehicles ahead of the front bumper ``x_ww`` clear the inner lane: those in it
        within :data:`WW_CLOSE_AHEAD_M` are asked to leave it, those beside it within
        :data:`EVADE_AHEAD_M` to stay out (and, with ``brake``, those that cannot brake); returns
        the distance to the nearest one in its way."""
        self.close_lane(x_ww)
        n = self.cfg["road"]["n_lanes"]
        for edge, (x0, x1) in self.edges.items():
            if x1 < x_ww - WW_CLOSE_AHEAD_M or x0 > x_ww:
                continue
            for lane in (n, n - 1):
                for vid, pos in lane_vehicles(edge, lane):
                    ahead = x_ww - (x0 + pos)
                    # lane n moves over to lane n - 1 (asked to in the whole closure, where it is
                    # not closed in the network), and lane n - 1 stays there near the driver
                    if 0.0 <= ahead <= (EVADE_AHEAD_M if lane < n else WW_CLOSE_AHEAD_M):
                        _safe(ls.vehicle.changeLane, vid, n - 1, EVADE_HOLD_S)
        if not brake:
            return math.inf
        nearest = math.inf
        blocking: set[str] = set()
        near = ls.vehicle.getContextSubscriptionResults(self.VID) or {}
        tc = ls.constants
        for vid in sorted(near):
            if vid == self.VID:
                continue
            var = near[vid]
            x_f, y_f = var[tc.VAR_POSITION]
            length, width = var[tc.VAR_LENGTH], var[tc.VAR_WIDTH]
            yaw = math.radians(90.0 - var[tc.VAR_ANGLE])
            if math.cos(yaw) <= 0.0:
                continue
            yaw = max(
                -MAX_YAW_OFF_ROAD, min(MAX_YAW_OFF_ROAD, math.atan2(math.sin(yaw), math.cos(yaw)))
            )
            # ahead of the wrong-way car or beside it, and in its way (box centre, SUMO's front
            # point swings out when a car edges sideways)
            if not (x_ww - EVADE_AHEAD_M <= x_f and x_f - length <= x_ww + WW_LENGTH_M):
                continue
            y_c = y_f - 0.5 * length * math.sin(yaw)
            if abs(y_c - y_ww) >= half_w + 0.5 * width + WW_LAT_MARGIN_M:
                continue
            gap = max(x_ww - x_f, 0.0)
            nearest = min(nearest, gap)
            # each side brakes so that it could stop within half the gap
            allow = math.sqrt(2.0 * EVADE_DECEL * max(0.5 * (gap - WW_STOP_GAP_M), 0.0))
            v = var[tc.VAR_SPEED]
            if allow < v or vid in self.braking:
                if vid not in self.braking:
                    _safe(ls.vehicle.setSpeedMode, vid, SPEED_MODE_NO_DECEL_LIMIT)
                    # blocked: it may edge aside while standing, to clear the way
                    _safe(
                        ls.vehicle.setParameter,
                        vid,
                        LAT_STANDING_PARAM,
                        str(EVADE_LAT_STANDING_MPS),
                    )
                    self.braking.add(vid)
                _safe(ls.vehicle.setSpeed, vid, max(min(allow, v), v - EVADE_DECEL * self.dt, 0.0))
                blocking.add(vid)
        for vid in sorted(self.braking - blocking):  # moved aside or passed: SUMO drives again
            _safe(ls.vehicle.setSpeed, vid, -1.0)
            _safe(ls.vehicle.setSpeedMode, vid, SPEED_MODE_DEFAULT)
            _safe(ls.vehicle.setParameter, vid, LAT_STANDING_PARAM, "0")
        self.braking &= blocking
        return nearest


class LaneClosure(Incident):
    """A lane closed from ``start_x`` to ``end_x`` (a work zone, from the start of the run): a row
    of stopped barrier vehicles that the traffic merges ahead of (left out of the tracks)."""

    def __init__(self, cfg: dict, wrecks: Wrecks) -> None:
        super().__init__(cfg, wrecks)
        fov_start = cfg["road"]["fov_start_m"]
        lane = int(self.inc["lane"])
        start, end = float(self.inc["start_x"]), float(self.inc["end_x"])
        length = float(cfg["barrier_length_m"])
        step = length + float(cfg["barrier_gap_m"])  # SUMO inserts them minGap apart
        fronts = []
        front = start - fov_start + length  # the first barrier begins at start_x
        while front <= end - fov_start + 1e-6:
            fronts.append(front)
            front += step
        for k, front in enumerate(fronts):
            vid = f"barrier.{k}"
            ls.vehicle.add(
                vid,
                "closure_route",
                typeID="barrier",
                depart="0",
                departLane=str(lane),
                departPos=f"{front:.2f}",
                departSpeed="0",
            )
            self.log["vehicles"].append(vid)
        self.waiting = set(self.log["vehicles"])
        self.log["lane"] = lane
        self.log["start_x"] = start
        self.log["end_x"] = fov_start + (fronts[-1] if fronts else start - fov_start)
        self.t0 = 0.0
        self.log["trigger_time"] = 0.0

    def step(self, t: float) -> None:
        for vid in sorted(self.waiting & self.cfg["_present"]):  # inserted: hold it in place
            ls.vehicle.setSpeedMode(vid, ALL_CHECKS_OFF)
            ls.vehicle.setLaneChangeMode(vid, ALL_CHECKS_OFF)
            ls.vehicle.setSpeed(vid, 0.0)
            self.waiting.discard(vid)
        if self.waiting and t > SEEK_TIMEOUT_S and "failed" not in self.log:
            self.log["failed"] = f"barriers {sorted(self.waiting)} could not be placed"


class Composite(Incident):
    """Several incidents in one run (``incident["parts"]``), each one of the classes above with
    its own kind, time and parameters; they share the wrecks. It has started when all have."""

    def __init__(self, cfg: dict, wrecks: Wrecks) -> None:
        super().__init__(cfg, wrecks)
        self.parts: list[Incident] = []
        for part in self.inc["parts"]:
            sub_cfg = dict(cfg, **part)
            self.parts.append(INCIDENTS[part["kind"]](sub_cfg, wrecks))
        self.log = {"parts": [p.log for p in self.parts], "vehicles": [], "events": []}

    def step(self, t: float) -> None:
        for part in self.parts:
            part.step(t)
        failed = [p.log["failed"] for p in self.parts if "failed" in p.log]
        if failed and "failed" not in self.log:
            self.log["failed"] = "; ".join(failed)
        if self.t0 is None and all(p.t0 is not None for p in self.parts):
            self.t0 = t
            self.log["trigger_time"] = min(p.t0 for p in self.parts)
        self.log["vehicles"] = [v for p in self.parts for v in p.log.get("vehicles", [])]


INCIDENTS = {
    "normal": Normal,
    "unmapped_beside": Normal,  # traffic on roads the lane map leaves out: nothing scripted
    "rear_end": RearEnd,
    "pileup": RearEnd,
    "side_swipe": SideSwipe,
    "breakdown_shoulder": Breakdown,
    "breakdown_lane": Breakdown,
    "jam": Jam,
    "near_miss": NearMiss,
    "wrong_way": WrongWay,
    "crash_and_breakdown": Composite,
    "lane_closure": LaneClosure,
    "on_ramp": Normal,  # heavy traffic beside an acceleration lane: nothing scripted
    "breakdown_ramp": RampBreakdown,
}


def main(config_path: str) -> int:
    with open(config_path) as fh:
        cfg = json.load(fh)
    ls.start(cfg["sumo_cmd"])
    wrecks = Wrecks(cfg["step_s"])
    incident = INCIDENTS[cfg["kind"]](cfg, wrecks)
    n_steps = round(cfg["end_time"] / cfg["step_s"])
    present: set[str] = set()
    cfg["_present"] = present
    for _ in range(n_steps):
        ls.simulationStep()
        t = ls.simulation.getTime()
        present.update(ls.simulation.getDepartedIDList())
        present.difference_update(ls.simulation.getArrivedIDList())
        wrecks.observe(t)
        incident.step(t)
        wrecks.step()
    ls.close()
    if (
        INCIDENTS[cfg["kind"]] is not Normal
        and incident.t0 is None
        and "failed" not in incident.log
    ):
        incident.log["failed"] = "the incident's vehicles were not found before the end"
    result = {"collisions": wrecks.collisions, "incident": incident.log, "steps": n_steps}
    with open(cfg["result"], "w") as fh:
        json.dump(result, fh, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
