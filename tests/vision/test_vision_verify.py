"""Temporal confirmation, projection-based association and camera aggregation of the verifier."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.vision.decode import Detections
from roadwatch.vision.render import look_at_view, to_camera
from roadwatch.vision.verify import (
    Candidate,
    Verifier,
    candidate_region,
    confirm_run,
    overlap_share,
)

# camera at (0, 0, 2) m looking along +x, level, f = 1000 px, 1000 x 600 px:
# a point (x, y, z) maps to u = 500 - 1000 y / x, v = 300 + 1000 (2 - z) / x
CAM = to_camera(
    look_at_view((0.0, 0.0, 2.0), 0.0, 0.0, focal_px=1000.0, width=1000, height=600), "cam"
)
ON_CANDIDATE = np.array([[480.0, 310.0, 540.0, 360.0]])
ELSEWHERE = np.array([[0.0, 0.0, 100.0, 100.0]])


@pytest.mark.parametrize(
    ("frames", "supported", "best", "at"),
    [
        ([10, 11, 12], [1, 1, 1], 3, 12),
        ([10, 11], [1, 1], 2, None),  # 2 consecutive frames are not enough
        ([10, 11, 13, 14], [1, 1, 1, 1], 2, None),  # a missing frame breaks the run
        ([0, 1, 2, 3], [1, 0, 1, 1], 2, None),  # an unsupported frame breaks it
        ([0, 1, 2, 3, 4, 5], [1, 1, 0, 1, 1, 1], 3, 5),
        ([], [], 0, None),
    ],
)
def test_confirm_run(frames, supported, best, at) -> None:
    assert confirm_run(np.array(frames), np.array(supported, dtype=bool), 3) == (best, at)


def test_overlap_share_by_hand() -> None:
    region = np.array([0.0, 0.0, 10.0, 10.0])
    # 5x10 overlap / smaller area 50 -> 1.0; 5x5 / 100 -> 0.25; none -> 0
    boxes = np.array([[5.0, 0.0, 10.0, 10.0], [5.0, 5.0, 15.0, 15.0], [20.0, 20.0, 30.0, 30.0]])
    np.testing.assert_allclose(overlap_share(boxes, region), [1.0, 0.25, 0.0])


def test_candidate_region_by_hand() -> None:
    # disc of 4 m around (30, 0) on the road, up to 2 m: widest at the ring point (30, +-4):
    # u = 500 -+ 1000 * 4 / 30; top v = 300 (z = 2), bottom at the nearest point (26, 0, 0):
    # v = 300 + 2000 / 26
    region = candidate_region(CAM, Candidate(0, 0.0, 30.0, 0.0), radius_m=4.0)
    np.testing.assert_allclose(region, [500 - 4000 / 30, 300.0, 500 + 4000 / 30, 300 + 2000 / 26])
    assert candidate_region(CAM, Candidate(0, 0.0, -30.0, 0.0), radius_m=4.0) is None  # behind


class FakeSource:
    """Images are 1x1 arrays holding the frame index; ``detections[frame]`` what the detector sees."""

    def __init__(self, cameras, frames):
        self.cameras = cameras
        self._frames = np.asarray(frames, dtype=np.int64)

    def frames(self, camera):
        return self._frames

    def load(self, camera, frame):
        return np.full((1, 1, 3), frame, dtype=np.uint8)


def fake_detector(per_frame):
    calls = []

    def run(images):
        out = []
        for im in images:
            f = int(im[0, 0, 0])
            calls.append(f)
            boxes, score = per_frame.get(f, (np.zeros((0, 4)), 0.0))
            out.append(
                Detections(boxes, np.full(len(boxes), score), np.zeros(len(boxes), dtype=np.int64))
            )
        return out

    return run, calls


def _verifier(per_frame, n_frames=20, **cfg):
    # the paper's thresholds, stated here so the test does not depend on a preset's tuning
    paper = {"confidence": 0.8, "min_consecutive_frames": 3, "min_cameras": 1, "min_overlap": 0.3}
    vision = dataclasses.replace(load_config("default").vision, **{**paper, **cfg})
    det, calls = fake_detector(per_frame)
    times = np.arange(n_frames) * 0.1  # 10 Hz
    return Verifier(det, FakeSource({"cam": CAM}, np.arange(n_frames)), vision, times), calls


CAND = Candidate(frame=5, time_s=0.5, x=30.0, y=0.0)


@pytest.mark.parametrize(("score", "confirmed"), [(0.79, False), (0.8, True)])
def test_confidence_threshold(score: float, confirmed: bool) -> None:
    per_frame = {f: (ON_CANDIDATE, score) for f in (5, 6, 7)}
    ver, _ = _verifier(per_frame)
    v = ver.verify(CAND)
    assert v.seen and v.confirmed is confirmed
    assert v.confirmed_frame == (7 if confirmed else None)


@pytest.mark.parametrize(
    ("frames", "confirmed"), [((5, 6), False), ((5, 6, 7), True), ((5, 6, 8, 9), False)]
)
def test_consecutive_frames(frames, confirmed: bool) -> None:
    ver, _ = _verifier({f: (ON_CANDIDATE, 0.9) for f in frames})
    assert ver.verify(CAND).confirmed is confirmed


def test_box_elsewhere_does_not_support() -> None:
    ver, _ = _verifier({f: (ELSEWHERE, 0.99) for f in range(20)})
    v = ver.verify(CAND)
    assert v.seen and not v.confirmed and v.confidence == 0.0


def test_window_limits_the_frames_run_and_stops_when_confirmed() -> None:
    # window: 1 s before (t = -0.5 -> frame 0) to 6 s after; confirmation at frame 2 stops it
    ver, calls = _verifier(
        {f: (ON_CANDIDATE, 0.9) for f in range(20)},
        n_frames=100,
        window_before_s=1.0,
        window_after_s=6.0,
    )
    v = ver.verify(CAND)
    assert v.confirmed and v.confirmed_frame == 2 and calls == [0, 1, 2]
    ver.verify(CAND)  # cached: no new detector calls
    assert calls == [0, 1, 2]
    # without any support: frames 0 .. 65 (t <= 6.5 s) are all checked, then it stops
    ver, calls = _verifier({}, n_frames=100, window_before_s=1.0, window_after_s=6.0)
    assert not ver.verify(CAND).confirmed
    assert calls == list(range(66))


def test_unseen_candidate_and_min_cameras() -> None:
    ver, calls = _verifier({f: (ON_CANDIDATE, 0.9) for f in range(20)})
    v = ver.verify(Candidate(frame=5, time_s=0.5, x=-30.0, y=0.0))
    assert not v.seen and not v.confirmed and calls == []
    ver, _ = _verifier({f: (ON_CANDIDATE, 0.9) for f in range(20)}, min_cameras=2)
    assert not ver.verify(CAND).confirmed  # only one camera can confirm
