"""Temporal confirmation, projection-based association and camera aggregation of the verifier."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from roadwatch.config import load_config
from roadwatch.errors import InputError
from roadwatch.vision.camera import Camera
from roadwatch.vision.decode import Detections
from roadwatch.vision.render import look_at_view, to_camera
from roadwatch.vision.verify import (
    Candidate,
    Verifier,
    candidate_region,
    confirm_run,
    input_scale,
    overlap_share,
    place_visibility,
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
    # without any support: of frames 0 .. 65 (t <= 6.5 s) every third is checked (any run of 3
    # consecutive frames holds one of them), then it stops
    ver, calls = _verifier({}, n_frames=100, window_before_s=1.0, window_after_s=6.0)
    assert not ver.verify(CAND).confirmed
    assert calls == list(range(0, 66, 3))


@pytest.mark.parametrize("start", [0, 1, 2, 3, 7, 8])
@pytest.mark.parametrize(("length", "confirmed"), [(2, False), (3, True), (5, True)])
def test_a_run_is_found_wherever_it_starts(start: int, length: int, confirmed: bool) -> None:
    # window frames 0 .. 15 (t from -0.5 .. 1.5 s is clipped to frames 0 .. 15 at 10 Hz)
    ver, calls = _verifier({f: (ON_CANDIDATE, 0.9) for f in range(start, start + length)})
    v = ver.verify(Candidate(frame=5, time_s=0.5, x=30.0, y=0.0))
    assert v.confirmed is confirmed
    assert v.confirmed_frame == (start + 2 if confirmed else None)
    assert len(set(calls)) <= 6 + 4  # samples 0, 3, .., 15 and at most 4 neighbours


def _dense_reference(support: np.ndarray, has_image: np.ndarray, k: int, need: int):
    """Every frame of every camera checked in order: the frame where the need-th camera's run
    first reached k frames (``None`` if fewer cameras get there)."""
    firsts = []
    for s_cam, img in zip(support, has_image, strict=True):
        frames = np.flatnonzero(img)
        _, at = confirm_run(frames, s_cam[frames], k)
        if at is not None:
            firsts.append(at)
    return sorted(firsts)[need - 1] if len(firsts) >= need else None


@pytest.mark.parametrize("seed", range(40))
def test_strided_search_agrees_with_checking_every_frame(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_cams, n_frames = int(rng.integers(1, 4)), 40
    k, need = int(rng.integers(1, 5)), int(rng.integers(1, n_cams + 1))
    support = rng.random((n_cams, n_frames)) < rng.uniform(0.2, 0.8)
    has_image = rng.random((n_cams, n_frames)) < 0.9
    cams = {f"c{i}": dataclasses.replace(CAM, name=f"c{i}") for i in range(n_cams)}

    class Source(FakeSource):
        def frames(self, camera):
            return np.flatnonzero(has_image[int(camera[1:])])

        def load(self, camera, frame):
            return np.full((1, 1, 3), int(camera[1:]) * 64 + frame, dtype=np.uint8)

    def detector(images):
        out = []
        for im in images:
            cam, f = divmod(int(im[0, 0, 0]), 64)
            boxes = ON_CANDIDATE if support[cam, f] else np.zeros((0, 4))
            out.append(Detections(boxes, np.full(len(boxes), 0.9), np.zeros(len(boxes), int)))
        return out

    paper = {"confidence": 0.8, "min_consecutive_frames": k, "min_cameras": need}
    vision = dataclasses.replace(
        load_config("default").vision, **paper, window_before_s=10.0, window_after_s=10.0
    )
    ver = Verifier(detector, Source(cams, []), vision, np.arange(n_frames) * 0.1)
    v = ver.verify(Candidate(frame=20, time_s=2.0, x=30.0, y=0.0))
    expected = _dense_reference(support, has_image, k, need)
    assert v.confirmed is (expected is not None)
    assert v.confirmed_frame == expected


def test_unseen_candidate_and_min_cameras() -> None:
    ver, calls = _verifier({f: (ON_CANDIDATE, 0.9) for f in range(20)})
    v = ver.verify(Candidate(frame=5, time_s=0.5, x=-30.0, y=0.0))
    assert not v.seen and not v.confirmed and calls == []
    ver, _ = _verifier({f: (ON_CANDIDATE, 0.9) for f in range(20)}, min_cameras=2)
    assert not ver.verify(CAND).confirmed  # only one camera can confirm


# ------------------------------------------------------------------ visibility (min_region_px)

# A camera built from P and pose directly: at (0, 0, 1) m looking along +x, level, f = 1000 px,
# 1000 x 600 px. pose maps the map frame to the camera frame (right = -y, down = 1 - z,
# forward = x), so a point (x, y, z) is seen at u = 500 - 1000 y / x, v = 300 + 1000 (1 - z) / x.
F_PX = 1000.0
LEVEL = Camera(
    "level",
    1000,
    600,
    P=np.array([[F_PX, 0.0, 500.0, 0.0], [0.0, F_PX, 300.0, 0.0], [0.0, 0.0, 1.0, 0.0]]),
    pose=np.array(
        [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 1.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    ),
)


def _hand_rect(x0: float, y0: float, r: float) -> tuple[float, float, float, float]:
    """The place's rectangle by the closed form above: 12 ring points at z = 0 and z = 2."""
    a = np.arange(12) * np.pi / 6
    x, y = x0 + r * np.cos(a), y0 + r * np.sin(a)
    u = 500 - F_PX * y / x
    v = np.concatenate([300 + F_PX * 1 / x, 300 - F_PX * 1 / x])  # z = 0 and z = 2
    return u.min(), v.min(), u.max(), v.max()


@pytest.mark.parametrize(
    ("distance_m", "input_px", "height_px"),
    [
        # the camera is at mid-height of the 2 m region, so top and bottom are both widest at the
        # nearest ring point, distance - 2 m away: h = f * 2 m / Z
        (42.0, None, 1000 * 2 / 40),  # 50 image px
        (42.0, 320, 1000 * 2 / 40 * 0.32),  # letterbox 1000 x 600 -> 320: scale 0.32 -> 16 px
        (82.0, 320, 1000 * 2 / 80 * 0.32),  # 8 px
        (22.0, 640, 1000 * 2 / 20 * 0.64),  # 64 px
    ],
)
def test_place_height_by_hand(distance_m: float, input_px: int | None, height_px: float) -> None:
    vis = place_visibility(
        LEVEL, Candidate(0, 0.0, distance_m, 0.0), radius_m=2.0, input_px=input_px
    )
    assert vis.height_px == pytest.approx(height_px)
    assert vis.visible_share == pytest.approx(1.0)
    assert input_scale(LEVEL, input_px) == pytest.approx(
        1.0 if input_px is None else input_px / 1000
    )


@pytest.mark.parametrize(("min_px", "sees"), [(15.9, True), (16.0, True), (16.1, False)])
def test_min_region_px_threshold(min_px: float, sees: bool) -> None:
    cfg = dataclasses.replace(load_config("default").vision, min_region_px=min_px)
    vis = place_visibility(LEVEL, Candidate(0, 0.0, 42.0, 0.0), radius_m=2.0, input_px=320)
    assert vis.sees(cfg) is sees


def test_partial_visibility_by_hand() -> None:
    # centre of the place 42 m ahead and 21 m to the left: u = 500 - 1000 * 21 / 42 = 0, on the
    # left image border; the near ring points lie farther left, so a little more than half of
    # the rectangle is cut off (the share follows from the closed form)
    x1, y1, x2, y2 = _hand_rect(42.0, 21.0, 2.0)
    assert x1 < 0 < x2
    share = (x2 - 0.0) / (x2 - x1)  # fully inside vertically: 300 -+ 1000 / 40 in 0..600
    vis = place_visibility(LEVEL, Candidate(0, 0.0, 42.0, 21.0), radius_m=2.0)
    assert vis.visible_share == pytest.approx(share)
    assert vis.height_px == pytest.approx(y2 - y1)
    cfg = load_config("default").vision
    half = dataclasses.replace(cfg, min_region_px=0.0, min_visible_share=0.5)
    assert vis.sees(half) is bool(share >= 0.5)
    assert vis.sees(dataclasses.replace(half, min_visible_share=share - 0.01))
    assert not vis.sees(dataclasses.replace(half, min_visible_share=share + 0.01))


def test_place_partly_behind_the_camera_is_not_seen() -> None:
    # ring points at x = 1 - 2 = -1 m are behind the camera
    vis = place_visibility(LEVEL, Candidate(0, 0.0, 1.0, 0.0), radius_m=2.0)
    assert vis.visible_share == 0.0 and vis.height_px == 0.0
    cfg = dataclasses.replace(
        load_config("default").vision, min_region_px=0.0, min_visible_share=0.0
    )
    assert not vis.sees(cfg)


def _level_verifier(per_frame, **cfg):
    paper = {"confidence": 0.8, "min_consecutive_frames": 3, "min_cameras": 1, "min_overlap": 0.3}
    vision = dataclasses.replace(
        load_config("default").vision, region_radius_m=2.0, **{**paper, **cfg}
    )
    det, calls = fake_detector(per_frame)
    ver = Verifier(
        det, FakeSource({"level": LEVEL}, np.arange(20)), vision, np.arange(20) * 0.1, input_px=320
    )
    return ver, calls


# a box standing on the place 42 m ahead: the road there is at v = 300 + 1000 / 40 .. 1000 / 44
ON_PLACE_42 = np.array([[480.0, 290.0, 520.0, 324.0]])


@pytest.mark.parametrize(
    ("min_px", "support", "seen", "confirmed"),
    [
        (12.0, True, True, True),  # 16 px tall in the input: seen, and the box confirms
        (12.0, False, True, False),  # seen without evidence (the hybrid withdraws)
        (20.0, True, True, True),  # too small to count as seeing, but a wreck found confirms
        (20.0, False, False, False),  # too small, nothing found: "could not see it"
    ],
)
def test_camera_that_sees_the_place_too_small_cannot_withdraw(
    min_px, support, seen, confirmed
) -> None:
    per_frame = {f: (ON_PLACE_42, 0.9) for f in range(20)} if support else {}
    ver, calls = _level_verifier(per_frame, min_region_px=min_px)
    v = ver.verify(Candidate(frame=5, time_s=0.5, x=42.0, y=0.0))
    assert v.seen is seen and v.confirmed is confirmed
    assert calls  # asked either way
    if min_px > 16:
        (blind,) = v.not_seeing
        assert blind.camera == "level" and blind.height_px == pytest.approx(16.0)
        assert v.to_details()["not_seeing"] == {"level": {"height_px": 16.0, "visible_share": 1.0}}
    else:
        assert v.not_seeing == ()


def test_shared_cache_runs_each_image_once() -> None:
    cache: dict = {}
    det, calls = fake_detector({f: (ON_CANDIDATE, 0.9) for f in (5, 6, 7)})
    vision = dataclasses.replace(load_config("default").vision, confidence=0.8)
    source = FakeSource({"cam": CAM}, np.arange(20))
    times = np.arange(20) * 0.1
    first = Verifier(det, source, vision, times, cache=cache)
    assert first.verify(CAND).confirmed
    n = len(calls)
    second = Verifier(det, source, vision, times, cache=cache)
    assert second.verify(CAND).confirmed and len(calls) == n  # no new detector calls
    assert second.images_run == first.images_run == n and second.images_computed == 0


def test_min_visible_share_above_one_is_refused() -> None:
    with pytest.raises(InputError, match="min_visible_share"):
        load_config("default").with_(vision={"min_visible_share": 1.5})
