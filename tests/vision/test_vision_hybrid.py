"""Hybrid and vision-only modes on a tiny recording with a fake detector and a level camera."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.events import Event
from roadwatch.recording import Recording
from roadwatch.vision.decode import Detections
from roadwatch.vision.hybrid import detector_input_px, fuse, ground_point, run_hybrid
from roadwatch.vision.render import look_at_view, to_camera

# camera at (0, 0, 2) m looking along +x, level, f = 1000 px, 1000 x 600 px:
# a road point (x, y, 0) is seen at u = 500 - 1000 y / x, v = 300 + 2000 / x
CAM = to_camera(
    look_at_view((0.0, 0.0, 2.0), 0.0, 0.0, focal_px=1000.0, width=1000, height=600), "cam"
)
N_FRAMES = 40  # 10 Hz, 4 s


def _recording() -> Recording:
    """Two cars standing at x = 30 m and x = 60 m for 4 s."""
    t = np.repeat(np.arange(N_FRAMES) * 0.1, 2)
    tid = np.tile(["a", "b"], N_FRAMES)
    x = np.tile([30.0, 60.0], N_FRAMES)
    return Recording.from_columns(t, tid, x, np.zeros_like(x), yaw=np.zeros_like(x))


class Source:
    def __init__(self):
        self.cameras = {"cam": CAM}

    def frames(self, camera):
        return np.arange(N_FRAMES)

    def load(self, camera, frame):
        return np.full((1, 1, 3), frame, dtype=np.uint8)


def detector_at(box, frames, score=0.9):
    def run(images):
        out = []
        for im in images:
            on = int(im[0, 0, 0]) in frames
            b = np.asarray([box], dtype=float) if on else np.zeros((0, 4))
            out.append(Detections(b, np.full(len(b), score), np.zeros(len(b), dtype=np.int64)))
        return out

    return run


# box around car "a": at x = 30 m the road is at v = 300 + 2000 / 30 = 366.7
BOX_A = (470.0, 320.0, 530.0, 367.0)
CFG = load_config("default")


def _event(
    tid: str, x: float, typ: str = "accident", status: str = "confirmed", conf=None
) -> Event:
    return Event(
        type=typ,
        track_ids=(tid,),
        start_time=1.0,
        end_time=2.0,
        x=x,
        y=0.0,
        detected_time=1.0,
        status=status,
        confidence=conf,
    )


def test_fuse() -> None:
    assert fuse(0.5, 0.8) == pytest.approx(0.9)  # 1 - 0.5 * 0.2
    assert fuse(None, 0.0) == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("x", "status", "recheck", "expected"),
    [
        (30.0, "confirmed", False, "confirmed"),  # the camera sees a wreck there
        # a rule accident withdrawn by the rules, confirmed by images when re-checked
        (30.0, "withdrawn", True, "confirmed"),
        (60.0, "confirmed", False, "withdrawn"),  # seen, but the box is elsewhere: dismissed
    ],
)
def test_hybrid_verdicts(x: float, status: str, recheck: bool, expected: str) -> None:
    rec = _recording()
    ev = _event("a" if x == 30.0 else "b", x, status=status, conf=0.6)
    res = run_hybrid(
        rec,
        None,
        CFG.with_(vision={"check_withdrawn": recheck}),
        detector=detector_at(BOX_A, set(range(N_FRAMES))),
        images=Source(),
        mode="hybrid",
        rule_events=[ev],
    )
    (out,) = [e for e in res.events if e.type == "accident"]
    assert out.status == expected
    assert out.sources == ("rules", "vision")
    if expected == "confirmed":
        # window starts 0.5 s before the candidate (t = 0.5 s, frame 5): confirmed at frame 7
        assert out.detected_time == pytest.approx(1.0)  # the rules' time is later than 0.7 s
        assert out.confidence == pytest.approx(1 - 0.4 * 0.1)
    assert res.candidates == 1 and 0 < res.frames_verified < N_FRAMES


def test_standing_vehicle_confirmed_adds_an_accident() -> None:
    rec = _recording()
    ev = _event("a", 30.0, typ="standing_vehicle")
    res = run_hybrid(
        rec,
        None,
        CFG,
        detector=detector_at(BOX_A, {10, 11, 12}),
        images=Source(),
        mode="hybrid",
        rule_events=[ev],
    )
    types = sorted(e.type for e in res.events)
    assert types == ["accident", "standing_vehicle"]
    acc = next(e for e in res.events if e.type == "accident")
    assert acc.detected_time == pytest.approx(1.2) and acc.track_ids == ("a",)


def test_ground_point_by_hand() -> None:
    # v = 300 + 2000 / x -> x = 2000 / (v - 300); u = 500 - 1000 y / x -> y = (500 - u) x / 1000
    x, y = ground_point(CAM, 400.0, 350.0)
    assert x == pytest.approx(40.0) and y == pytest.approx(4.0)
    assert ground_point(CAM, 500.0, 250.0) is None  # above the horizon


def test_vision_only_needs_three_consecutive_frames() -> None:
    rec = _recording()
    det = detector_at(BOX_A, {3, 4, 10, 11, 12, 13})
    res = run_hybrid(rec, None, CFG, detector=det, images=Source(), mode="vision")
    (ev,) = res.events
    assert ev.start_time == pytest.approx(1.0) and ev.detected_time == pytest.approx(1.2)
    assert ev.end_time == pytest.approx(1.3)
    # bottom centre (500, 367): x = 2000 / 67 = 29.85 m, y = 0
    assert ev.x == pytest.approx(2000 / 67) and ev.y == pytest.approx(0.0, abs=1e-9)
    assert ev.track_ids == ("a",) and ev.sources == ("vision",)
    assert res.frames_verified == N_FRAMES


@pytest.mark.parametrize(
    ("tid", "x", "expected"),
    [
        # place of car "a" (disc of 4 m at 30 m, up to 2 m; camera 2 m high): from v = 300 to the
        # road at the nearest point, 300 + 2000 / 26 -> 76.9 px, x 0.32 (1000 px -> 320) = 24.6 px
        ("a", 30.0, "confirmed"),
        # car "b" at 60 m: 2000 / 56 = 35.7 px -> 11.4 px < 20: the camera cannot see it, and
        # finds nothing there (the box is at car "a"), so the rules' verdict stands instead of
        # "withdrawn" (seen without evidence)
        ("b", 60.0, "confirmed"),
    ],
)
def test_tiny_place_keeps_the_rules_verdict(tid: str, x: float, expected: str) -> None:
    cfg = CFG.with_(vision={"min_region_px": 20.0, "min_visible_share": 0.5})
    res = run_hybrid(
        _recording(),
        None,
        cfg,
        detector=detector_at(BOX_A, set(range(N_FRAMES))),
        images=Source(),
        mode="hybrid",
        rule_events=[_event(tid, x, conf=0.6)],
        input_px=320,
    )
    (out,) = [e for e in res.events if e.type == "accident"]
    assert out.status == expected
    if tid == "b":
        assert out.sources == ("rules",) and not out.details["vision"]["seen"]
        blind = out.details["vision"]["not_seeing"]["cam"]
        assert blind["height_px"] == pytest.approx(2000 / 56 * 0.32, abs=0.01)
    else:
        assert out.sources == ("rules", "vision")


class Sized:
    imgsz = 416

    def detect(self, images):
        return []


def test_detector_input_px() -> None:
    assert detector_input_px(Sized().detect, CFG.vision) == 416  # from the bound method's object
    assert detector_input_px(Sized(), CFG.vision) == 416
    assert detector_input_px(lambda images: [], CFG.vision) is None
    with_size = CFG.with_(vision={"imgsz": 640}).vision
    assert detector_input_px(Sized().detect, with_size) == 640  # the config's imgsz wins


def test_withdrawn_rule_accident_not_rechecked_by_default_switch() -> None:
    ev = _event("a", 30.0, status="withdrawn", conf=0.6)
    res = run_hybrid(
        _recording(),
        None,
        CFG.with_(vision={"check_withdrawn": False}),
        detector=detector_at(BOX_A, set(range(N_FRAMES))),
        images=Source(),
        mode="hybrid",
        rule_events=[ev],
    )
    (out,) = res.events
    assert out.status == "withdrawn" and out.sources == ("rules",)
    assert res.candidates == 0 and res.frames_verified == 0


class LongSource(Source):
    def frames(self, camera):
        return np.arange(120)


@pytest.mark.parametrize(("hold_s", "accidents", "candidates"), [(900.0, 1, 1), (0.0, 2, 2)])
def test_candidates_at_a_confirmed_accident_site(
    hold_s: float, accidents: int, candidates: int
) -> None:
    # car "a" stands at x = 30 m for 12 s; the rules report it standing at 1 s, again under a
    # new track id "z" at 8 s (an id switch), and an accident "q" there at 9.5 s. With the site
    # held, the images are asked once: the later candidates are the accident confirmed at 0.7 s
    # (frames 5, 6, 7 of the window from 0.5 s). Without, "z" is checked anew and adds an
    # accident 6 s after the first one ended (beyond merge_gap_s, no shared track); "q" lies in
    # z's window and place, so it takes z's verdict without new images and merges into it.
    t = np.repeat(np.arange(120) * 0.1, 2)
    rec = Recording.from_columns(
        t, np.tile(["a", "b"], 120), np.tile([30.0, 60.0], 120), np.zeros(240), yaw=np.zeros(240)
    )
    events = [
        Event(
            type="standing_vehicle",
            track_ids=("a",),
            start_time=1.0,
            end_time=2.0,
            x=30.0,
            y=0.0,
            detected_time=1.0,
        ),
        Event(
            type="standing_vehicle",
            track_ids=("z",),
            start_time=8.0,
            end_time=9.0,
            x=30.5,
            y=0.0,
            detected_time=8.0,
        ),
        Event(
            type="accident",
            track_ids=("q",),
            start_time=9.5,
            end_time=10.0,
            x=31.0,
            y=0.0,
            detected_time=9.5,
            status="confirmed",
        ),
    ]
    res = run_hybrid(
        rec,
        None,
        CFG.with_(vision={"site_hold_s": hold_s}),
        detector=detector_at(BOX_A, set(range(120))),
        images=LongSource(),
        mode="hybrid",
        rule_events=events,
    )
    acc = [e for e in res.events if e.type == "accident" and e.counts]
    assert len(acc) == accidents and res.candidates == candidates
    assert acc[0].detected_time == pytest.approx(0.7)
    if hold_s:
        assert set(acc[0].track_ids) == {"a", "q"} and acc[0].end_time == pytest.approx(10.0)
        assert sum(e.type == "standing_vehicle" for e in res.events) == 2
