"""The rule stages (roadwatch.pipeline.stages): each stage's batch function and its live class
leave the same per-row signals (conditions, origins, queued rows, accident scenes) on every row
of a recording; and the live per-track table grows and resets as its columns declare."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.pipeline.batch import run_stages
from roadwatch.pipeline.stages import TrackTable
from roadwatch.pipeline.stream import StreamDetector, iter_frames
from roadwatch.pipeline.synthetic import free_flow
from roadwatch.recording import Recording
from roadwatch.road.lanes import straight_road
from roadwatch.rules.temporal import RunState

LANES = straight_road()


def _incidents(seed: int) -> Recording:
    """Free flow plus a vehicle standing in lane 1 that another one hits, a breakdown on the
    shoulder, a wrong-way driver and a queue behind the wreck; 3 % of detections dropped."""
    rng = np.random.default_rng(seed)
    base = free_flow(duration_s=60.0, hz=10.0, n_vehicles=30, noise_m=0.2, seed=seed)
    t, ids, x, y = [base.timestamp], [base.track_id.astype(str)], [base.x], [base.y]
    tt = np.round(np.arange(0, 60, 0.1), 3)

    def add(name: str, sel: np.ndarray, xs: np.ndarray, ys: float) -> None:
        t.append(tt[sel])
        ids.append(np.full(int(sel.sum()), name))
        x.append(xs[sel] + rng.normal(0, 0.2, int(sel.sum())))
        y.append(np.full(int(sel.sum()), ys) + rng.normal(0, 0.1, int(sel.sum())))

    add("A", tt >= 10, np.full(len(tt), 700.0), 5.375)  # stands in lane 1 from 10 s
    xb = np.where(tt < 20, 695.5 - 25 * (20 - tt), 695.8)
    add("B", tt >= 8, xb, 5.375)  # hits it at 20 s
    add("S", (tt >= 5) & (tt < 55), np.full(len(tt), 300.0), 1.75)  # shoulder, 50 s
    add("W", tt < 30, 950 - 28 * tt, 12.9)  # wrong way in lane 3
    for k in range(4):  # a queue behind the wreck from 30 s
        add(f"Q{k}", tt >= 30 + 2 * k, np.full(len(tt), 680.0 - 8.0 * k), 5.375)
    tc, idc = np.concatenate(t), np.concatenate(ids)
    keep = rng.uniform(size=len(tc)) > 0.03
    return Recording.from_columns(
        timestamp=tc[keep],
        track_id=idc[keep],
        x=np.concatenate(x)[keep],
        y=np.concatenate(y)[keep],
        frame=np.round(tc[keep] * 10).astype(np.int64),
    )


def _live_signals(rec: Recording, cfg) -> dict[tuple[str, float], dict[str, object]]:
    """Per (track, frame time): the live driver's signals of that row."""
    det = StreamDetector(LANES, cfg)
    out: dict[tuple[str, float], dict[str, object]] = {}
    for t, cols in iter_frames(rec):
        ids = cols.pop("track_id")
        det.push(t, ids, cols.pop("x"), cols.pop("y"), **cols)
        rows = det.last_rows
        assert rows is not None
        for k, name in enumerate(rows.names.tolist()):
            out[(str(name), float(t))] = _row(rows, k)
    return out


def _row(rows, k: int) -> dict[str, object]:
    sig: dict[str, object] = {f"pred:{kind}": bool(p[k]) for kind, p in rows.preds.items()}
    sig.update({f"origin:{kind}": float(o[k]) for kind, o in rows.origins.items()})
    sig["queued"] = bool(rows.queued[k])
    sig["in_accident"] = bool(rows.in_accident[k])
    sig["member"] = bool(rows.member[k])
    sig["stand_start"] = float(rows.stand_start[k])
    sig["segment_age"] = float(rows.segment_age[k])
    return sig


@pytest.mark.parametrize("preset", ["default", "paper"])
@pytest.mark.parametrize("seed", [3, 4])
def test_every_stage_leaves_the_same_signals_live_and_batch(preset: str, seed: int) -> None:
    cfg = load_config(preset)
    rec = _incidents(seed)
    rows, _ = run_stages(rec, LANES, cfg)
    live = _live_signals(rec, cfg)
    t = rows.feat.frames.t
    names = rows.name_of(np.arange(rows.rec.n_rows))
    assert len(live) == rows.rec.n_rows
    kinds = set()
    for r in range(rows.rec.n_rows):
        want = _row(rows, r)
        got = live[(str(names[r]), float(t[r]))]
        kinds |= {k for k, v in want.items() if v is True}
        assert got.keys() == want.keys()
        for key, v in want.items():
            g = got[key]
            same = (np.isnan(v) and np.isnan(g)) if isinstance(v, float) and np.isnan(v) else v == g
            assert same, f"row {r} ({names[r]} at {t[r]:.1f} s): {key} batch {v} live {g}"
    # the recording exercises the stages: wrong way, stops, an accident scene and (the default
    # preset: the paper's has no queues) vehicles queued behind the wreck
    exercised = {"pred:wrong_way", "pred:standing_vehicle", "in_accident"}
    assert exercised | ({"queued"} if preset == "default" else set()) <= kinds


def test_track_table_grows_and_resets_to_the_declared_fresh_values() -> None:
    table = TrackTable(2)
    table.add([("seen", "f8", -np.inf), ("flag", "?", False), ("xy", ("f8", (2,)), np.nan)])
    table.add([("link", "O", None)])
    run = table.member(RunState(2, 1.0, 0.5))
    table.build()
    table.data["seen"][:] = [1.0, 2.0]
    table.data["flag"][1] = True
    table.data["link"][0] = "a"
    run.update(np.array([0, 1]), 5.0, np.array([[True], [True]]))
    table.grow()
    assert table.capacity == 4 and len(table.data) == 4 and run.state.shape[0] == 4
    np.testing.assert_array_equal(table.data["seen"], [1.0, 2.0, -np.inf, -np.inf])
    assert table.data["flag"].tolist() == [False, True, False, False]
    assert table.data["link"].tolist() == ["a", None, None, None]
    assert np.isnan(table.data["xy"][2:]).all()
    table.reset(np.array([1]))
    assert table.data["seen"][1] == -np.inf and not table.data["flag"][1]
    assert np.isnan(run.state[1, RunState.START, 0]) and run.state[0, RunState.START, 0] == 5.0
    with pytest.raises(RuntimeError):
        table.add([("late", "f8", 0.0)])
