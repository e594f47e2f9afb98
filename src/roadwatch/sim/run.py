"""Run a scenario plan in SUMO (a separate process) and collect its raw output.

SUMO comes from the optional ``sim`` extra (PyPI ``eclipse-sumo``, ``libsumo``, ``sumolib``
1.28). The network is built with ``netconvert`` from plain XML, the scenario runs in
:mod:`roadwatch.sim._sumo_worker` under libsumo, and SUMO's floating-car data come back as a
Parquet table (read here with this process's pyarrow; libsumo never loads in this process).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from roadwatch.evaluate.conflicts import ReferenceConflict
from roadwatch.sim.network import JAM_TLS, RAMP_EDGE, write_network
from roadwatch.sim.scenarios import (
    BARRIER_GAP_M,
    BARRIER_LENGTH_M,
    LANE_CHANGE_S,
    ScenarioPlan,
    recording_time,
    routes_xml,
)
from roadwatch.sumo import SumoUnavailable, sumo_home

#: m: SUMO's lateral resolution (sublane model: vehicles can share and straddle lanes).
LATERAL_RESOLUTION_M = 0.8
#: s: vehicles that could not be inserted for this long are dropped (queues reaching the start).
MAX_DEPART_DELAY_S = 60.0
#: s: wall-clock limit of one SUMO run.
SUMO_TIMEOUT_S = 900.0
WORKER = Path(__file__).with_name("_sumo_worker.py")


@dataclass(frozen=True)
class SumoOutput:
    """What one SUMO run produced: the floating-car data and the worker's log.

    ``fcd`` columns (SUMO's names): ``timestep_time`` s, ``vehicle_id``, ``vehicle_x``,
    ``vehicle_y`` (front bumper, m), ``vehicle_angle`` (degrees clockwise from north),
    ``vehicle_type``, ``vehicle_speed`` m/s, ``vehicle_lane``, ``vehicle_pos`` m.
    ``log`` has ``collisions`` (SUMO's collision records) and ``incident`` (what was scripted).
    """

    fcd: pa.Table
    log: dict[str, Any]
    loops: tuple[LoopInterval, ...] = ()
    ssm: tuple[SsmConflict, ...] = ()


@dataclass(frozen=True, kw_only=True)
class SsmConflict:
    """One conflict of SUMO's SSM device (``ego`` the equipped vehicle, ``foe`` the other; every
    vehicle is equipped, so an encounter appears once from each side). Times on SUMO's clock
    (s), positions in SUMO's straight frame (m); NaN where SUMO writes NA."""

    ego: str
    foe: str
    begin: float
    end: float
    min_ttc_s: float
    min_ttc_time: float
    min_ttc_x: float
    max_drac_mps2: float
    max_drac_time: float
    pet_s: float
    pet_time: float


#: The SSM device's measures and the thresholds at which it logs a conflict: TTC 3 s (SSM's
#: default, twice SSAM's 1.5 s, so that both thresholds can be checked), DRAC 3 m/s2, PET 2 s.
SSM_MEASURES = ("TTC", "DRAC", "PET")
SSM_THRESHOLDS = (3.0, 3.0, 2.0)
#: m: how far the SSM device looks for foes.
SSM_RANGE_M = 50.0


def read_ssm(path: Path) -> tuple[SsmConflict, ...]:
    """The ``<conflict>`` elements of an SSM output file."""
    import xml.etree.ElementTree as ET

    def num(el: Any, key: str) -> float:
        v = None if el is None else el.get(key)
        try:
            return float(v) if v not in (None, "NA") else float("nan")
        except ValueError:
            return float("nan")

    out = []
    for c in ET.parse(path).getroot().iter("conflict"):
        ttc, dr, pet = c.find("minTTC"), c.find("maxDRAC"), c.find("PET")
        pos = (ttc.get("position", "NA") if ttc is not None else "NA").split(",")
        x = float(pos[0]) if len(pos) == 2 and pos[0] != "NA" else float("nan")
        out.append(
            SsmConflict(
                ego=c.get("ego", ""),
                foe=c.get("foe", ""),
                begin=num(c, "begin"),
                end=num(c, "end"),
                min_ttc_s=num(ttc, "value"),
                min_ttc_time=num(ttc, "time"),
                min_ttc_x=x,
                max_drac_mps2=num(dr, "value"),
                max_drac_time=num(dr, "time"),
                pet_s=num(pet, "value"),
                pet_time=num(pet, "time"),
            )
        )
    return tuple(out)


def ssm_reference(
    conflicts: Sequence[SsmConflict], plan: ScenarioPlan, *, edge_margin_m: float | None = None
) -> list[ReferenceConflict]:
    """SSM's conflicts with a minimum TTC, once per vehicle pair and time (SSM logs each from
    both sides), on the recording clock; with ``edge_margin_m`` only those whose minimum lies
    in the field of view at least that far from its ends (the tracks end there, so the minimum
    a sensor sees may be another)."""
    seen: set[tuple[frozenset[str], float]] = set()
    out = []
    lo, hi = plan.road.fov_start_m, plan.road.fov_end_m
    for c in conflicts:
        if not math.isfinite(c.min_ttc_s):
            continue
        t = recording_time(c.min_ttc_time, plan.rate_hz)
        key = (frozenset((c.ego, c.foe)), round(t, 3))
        if key in seen or not 0.0 <= t <= plan.duration_s:
            continue
        seen.add(key)
        if edge_margin_m is not None and not (
            lo + edge_margin_m <= c.min_ttc_x <= hi - edge_margin_m
        ):
            continue
        out.append(ReferenceConflict(c.ego, c.foe, t, c.min_ttc_s))
    return out


@dataclass(frozen=True)
class LoopInterval:
    """One aggregation interval of one SUMO E1 induction loop: the loop's straight-road ``x``
    (m) and ``lane_id`` (the lane map's), ``begin`` / ``end`` (s), ``vehicles`` (SUMO's
    nVehContrib), ``speed_mps`` (its arithmetic mean speed) and ``harmonic_speed_mps`` (NaN
    without a vehicle)."""

    x: float
    lane_id: str
    begin: float
    end: float
    vehicles: int
    speed_mps: float
    harmonic_speed_mps: float


#: Edge of the field of view, where :func:`run_plan`'s induction loops lie.
LOOP_EDGE = "fov"


def loops_xml(plan: ScenarioPlan, loops: Sequence[float], period_s: float, out: Path) -> str:
    """SUMO additional file: an E1 induction loop on every driving lane of the field-of-view
    edge at each straight-road x of ``loops`` (m), writing ``period_s`` aggregates to ``out``."""
    start, end = plan.road.edges[LOOP_EDGE]
    rows = []
    for k, x in enumerate(loops):
        if not start < x < end:
            raise ValueError(f"loop x {x} m is outside the field of view ({start}..{end} m)")
        for lane in range(1, plan.road.n_lanes + 1):  # SUMO lane 0 is the shoulder
            rows.append(
                f'<inductionLoop id="loop{k}_{lane}" lane="{LOOP_EDGE}_{lane}" '
                f'pos="{x - start:.3f}" period="{period_s:g}" file="{out}"/>'
            )
    return "<additional>\n" + "\n".join(rows) + "\n</additional>\n"


def read_loops(path: Path, plan: ScenarioPlan, loops: Sequence[float]) -> tuple[LoopInterval, ...]:
    """The E1 intervals of :func:`loops_xml`'s loops (SUMO writes -1 for a speed without a
    vehicle: NaN here)."""
    import xml.etree.ElementTree as ET

    def speed(text: str | None) -> float:
        v = float(text if text is not None else "-1")
        return v if v >= 0 else float("nan")

    out = []
    for iv in ET.parse(path).getroot().iter("interval"):
        k, lane = iv.get("id", "").removeprefix("loop").split("_")
        out.append(
            LoopInterval(
                x=float(loops[int(k)]),
                lane_id=plan.road.lane_id(int(lane)),
                begin=float(iv.get("begin")),
                end=float(iv.get("end")),
                vehicles=int(iv.get("nVehContrib")),
                speed_mps=speed(iv.get("speed")),
                harmonic_speed_mps=speed(iv.get("harmonicMeanSpeed")),
            )
        )
    return tuple(out)


def sumo_available() -> bool:
    """True when SUMO and libsumo can be used."""
    try:
        sumo_home()
        import importlib.util

        return importlib.util.find_spec("libsumo") is not None
    except SumoUnavailable:
        return False


def run_plan(
    plan: ScenarioPlan,
    workdir: Path | None = None,
    *,
    loops: Sequence[float] = (),
    loop_period_s: float = 60.0,
    ssm: bool = False,
) -> SumoOutput:
    """Build the network and routes, run the worker, read the FCD table and the log; with
    ``loops`` (straight-road x, m, inside the field of view) also SUMO's own E1 induction loops
    on every driving lane there (:func:`read_loops`), the reference for traffic statistics;
    with ``ssm`` every vehicle carries SUMO's SSM device (:func:`read_ssm`: TTC, DRAC, PET),
    the reference for the conflicts."""
    home = sumo_home()
    with tempfile.TemporaryDirectory(prefix="roadwatch-sumo-") as tmp:
        folder = Path(workdir) if workdir is not None else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        net = write_network(
            plan.road,
            folder,
            home / "bin" / "netconvert",
            jam_light=plan.kind == "jam",
            wrong_way=plan.kind == "wrong_way",
            sweeps=plan.incident["sweeps"] if plan.kind == "unmapped_beside" else None,
        )
        routes = folder / "routes.rou.xml"
        routes.write_text(routes_xml(plan))
        fcd = folder / "fcd.parquet"
        result = folder / "result.json"
        cmd = [
            "sumo",
            "--net-file", str(net),
            "--route-files", str(routes),
            "--step-length", f"{plan.step_s:.6f}",
            "--begin", "0",
            "--end", f"{plan.sumo_end_time:.6f}",
            "--seed", str(plan.sumo_seed),
            "--collision.action", "warn",
            "--collision.mingap-factor", "0",
            "--collision.check-junctions", "true",
            "--collision-output", str(folder / "collisions.xml"),
            "--time-to-teleport", "-1",
            "--max-depart-delay", str(MAX_DEPART_DELAY_S),
            "--fcd-output", str(fcd),
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--xml-validation", "never",
            "--duration-log.disable", "true",
        ]  # fmt: skip
        if loops:
            add = folder / "loops.add.xml"
            add.write_text(loops_xml(plan, loops, loop_period_s, folder / "e1.xml"))
            cmd += ["--additional-files", str(add)]
        if ssm:
            cmd += [
                "--device.ssm.probability", "1",
                "--device.ssm.file", str(folder / "ssm.xml"),
                "--device.ssm.measures", " ".join(SSM_MEASURES),
                "--device.ssm.thresholds", " ".join(f"{v:g}" for v in SSM_THRESHOLDS),
                "--device.ssm.range", f"{SSM_RANGE_M:g}",
                "--device.ssm.trajectories", "false",
            ]  # fmt: skip
        if plan.sublane:
            cmd += ["--lateral-resolution", str(LATERAL_RESOLUTION_M)]
        else:
            cmd += ["--lanechange.duration", str(LANE_CHANGE_S)]
        config = {
            "sumo_cmd": cmd,
            "kind": plan.kind,
            "step_s": plan.step_s,
            "end_time": plan.sumo_end_time,
            "incident_time": plan.incident_time,
            "incident": plan.incident,
            "road": plan.to_dict()["road"],
            "edges": plan.road.edges,
            "jam_tls": JAM_TLS,
            "ramp_edge": RAMP_EDGE,
            "barrier_length_m": BARRIER_LENGTH_M,
            "barrier_gap_m": BARRIER_GAP_M,
            "result": str(result),
        }
        cfg_path = folder / "worker.json"
        cfg_path.write_text(json.dumps(config, indent=1, sort_keys=True))
        env = dict(os.environ, SUMO_HOME=str(home), LIBSUMO_AS_TRACI="quiet")
        done = subprocess.run(
            [sys.executable, "-I", str(WORKER), str(cfg_path)],  # -I: no script dir on sys.path
            capture_output=True,
            text=True,
            env=env,
            timeout=SUMO_TIMEOUT_S,
            check=False,
        )
        if done.returncode != 0 or not result.exists():
            tail = (done.stderr or done.stdout).strip()[-3000:]
            raise RuntimeError(f"SUMO run failed (exit {done.returncode}): {tail}")
        log = json.loads(result.read_text())
        table = pq.read_table(fcd)
        e1 = read_loops(folder / "e1.xml", plan, loops) if loops else ()
        conflicts = read_ssm(folder / "ssm.xml") if ssm else ()
    return SumoOutput(fcd=table, log=log, loops=e1, ssm=conflicts)
