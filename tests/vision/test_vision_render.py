"""Synthetic renderer: near-plane clipping by hand, labels that match the drawn pixels and the
camera model, lighting, and the random frames."""

from __future__ import annotations

import numpy as np
import pytest

from roadwatch.road.lanes import straight_road
from roadwatch.vision.render import Scene, Style, clip_near, look_at_view, render, to_camera
from roadwatch.vision.synth import random_frame

VIEW = look_at_view((0.0, 5.0, 7.0), 0.0, np.radians(10.0), focal_px=650.0, width=480, height=300)
ROAD = straight_road(n_lanes=3, length=300.0)


def _scene(x: float, yaw: float, wreck: int) -> Scene:
    one = np.array
    return Scene(
        x=one([x]),
        y=one([7.5]),
        z=one([0.0]),
        yaw=one([yaw]),
        length=one([4.5]),
        width=one([1.8]),
        height=one([1.5]),
        colour=one([2]),
        truck=one([False]),
        wreck=one([wreck]),
        tilt=one([0.0]),
    )


def _empty() -> Scene:
    z = np.zeros(0)
    return Scene(z, z, z, z, z, z, z, z.astype(int), z.astype(bool), z.astype(int), z)


def test_clip_near_by_hand() -> None:
    poly = np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 2], [0, 0, 2]])
    np.testing.assert_allclose(clip_near(poly, 1.0), [[1, 0, 1], [1, 0, 2], [0, 0, 2], [0, 0, 1]])
    assert clip_near(poly * [1, 1, 0] + [0, 0, 0.1], 1.0).shape == (0, 3)


def test_label_matches_drawn_pixels_and_camera_projection() -> None:
    style = Style(noise=0.0)
    with_wreck = render(_scene(40.0, 1.0, 0), ROAD, VIEW, style)
    without = render(_empty(), ROAD, VIEW, style)
    (box,) = with_wreck.boxes
    diff = (
        np.abs(np.asarray(with_wreck.image, int) - np.asarray(without.image, int)).sum(axis=2) > 0
    )
    rows, cols = np.nonzero(diff)
    # every changed pixel lies in the label box (1 px of rasterisation slack) ...
    assert cols.min() >= box[0] - 1 and cols.max() <= box[2] + 1
    assert rows.min() >= box[1] - 1 and rows.max() <= box[3] + 1
    # ... and the changed pixels span the label box (within 2 px)
    assert cols.min() <= box[0] + 2 and cols.max() >= box[2] - 2
    assert rows.min() <= box[1] + 2 and rows.max() >= box[3] - 2
    # the label lies within the camera model's rectangle of the vehicle's full 3D box (1 px)
    rect, front, _ = to_camera(VIEW).project_box(40.0, 7.5, 0.75, 1.0, 4.5, 1.8, 1.5)
    assert front[0]
    assert (box[:2] >= rect[0, :2] - 1).all() and (box[2:] <= rect[0, 2:] + 1).all()
    assert len(without.boxes) == 0


def test_hidden_accident_has_no_label() -> None:
    wreck = _scene(40.0, 1.0, 0)
    # a 3.8 m high truck standing across the road 26 m ahead hides the wreck at 40 m: the ray
    # from the camera (7 m high) to the wreck's farthest top corner (42.3 m, 1.5 m) passes the
    # truck's far side (27.25 m) at 7 - 5.5 * 27.25 / 42.3 = 3.46 m < 3.8 m
    both = Scene(
        *(
            np.concatenate([getattr(wreck, f), v])
            for f, v in (
                ("x", [26.0]),
                ("y", [7.5]),
                ("z", [0.0]),
                ("yaw", [np.pi / 2]),
                ("length", [12.0]),
                ("width", [2.5]),
                ("height", [3.8]),
                ("colour", [1]),
                ("truck", [True]),
                ("wreck", [-1]),
                ("tilt", [0.0]),
            )
        )
    )
    assert len(render(wreck, ROAD, VIEW, Style(noise=0.0)).boxes) == 1
    assert len(render(both, ROAD, VIEW, Style(noise=0.0)).boxes) == 0


def test_intact_vehicle_has_no_label_and_far_accident_is_dropped() -> None:
    assert len(render(_scene(40.0, 0.0, -1), ROAD, VIEW, Style(noise=0.0)).boxes) == 0
    assert len(render(_scene(290.0, 1.0, 0), ROAD, VIEW, Style(noise=0.0)).boxes) == 0  # < 12 px


def test_night_is_darker_than_day_and_yolo_lines() -> None:
    day = render(_scene(40.0, 1.0, 0), ROAD, VIEW, Style(lighting="day"))
    night = render(_scene(40.0, 1.0, 0), ROAD, VIEW, Style(lighting="night"))
    assert np.asarray(night.image).mean() < 0.5 * np.asarray(day.image).mean()
    (line,) = day.yolo_lines()
    c, cx, _cy, _w, h = line.split()
    x1, y1, x2, y2 = day.boxes[0]
    assert c == "0" and float(cx) == pytest.approx((x1 + x2) / 2 / 480, abs=1e-6)
    assert float(h) == pytest.approx((y2 - y1) / 300, abs=1e-6)


def test_random_frames_are_deterministic_and_labelled() -> None:
    a, spec = random_frame(3, accident=True)
    b, _ = random_frame(3, accident=True)
    assert np.array_equal(np.asarray(a.image), np.asarray(b.image))
    assert spec.accident and len(a.boxes) >= 1
    assert a.image.size == (960, 600)
    c, spec_c = random_frame(4, accident=False)
    assert not spec_c.accident and len(c.boxes) == 0


def test_accident_zone_height_in_closed_form() -> None:
    from roadwatch.vision.synth import _zone_height_px

    # level camera 8 m up, f = 1000 px: a ground point at x is f * 8 / x below the centre row and
    # the zone's top (1.5 m) f * 6.5 / x; the zone spans x = d -/+ 4 m
    view = look_at_view((0.0, 0.0, 8.0), 0.0, 0.0, focal_px=1000.0, width=1000, height=600)
    assert _zone_height_px(view, 50.0, 0.0, 0.0) == pytest.approx(8000 / 46 - 6500 / 54)
    assert _zone_height_px(view, 2.0, 0.0, 0.0) == 0.0  # partly behind the camera


def test_haze_depth_scale() -> None:
    from roadwatch.errors import InputError
    from roadwatch.vision.render import _fog_mix

    black, white = np.zeros(3), np.full(3, 255.0)
    # a black object at the haze depth keeps exp(-1) of its contrast: 255 * (1 - 1/e) = 161.2
    assert _fog_mix(black, 100.0, Style(weather="fog", haze_m=100.0), white) == (161, 161, 161)
    assert _fog_mix(black, 90.0, Style(weather="fog"), white) == (161, 161, 161)  # default 90 m
    assert _fog_mix(black, 400.0, Style(weather="rain"), white) == (161, 161, 161)  # rain 400 m
    with pytest.raises(InputError, match="haze"):
        Style(weather="fog", haze_m=0.0)


@pytest.mark.parametrize("seed", range(10, 22))
def test_random_accidents_are_tall_enough_to_see(seed: int) -> None:
    from roadwatch.vision.synth import MIN_ACCIDENT_HEIGHT_PX

    rendered, spec = random_frame(seed, accident=True)
    assert spec.accident == (len(rendered.boxes) > 0)
    assert np.isfinite(spec.distance_m) == spec.accident
    # 960 x 600 frames are half the 1920 x 1200 camera: at least 48 / 2 = 24 px tall
    assert (rendered.boxes[:, 3] - rendered.boxes[:, 1] >= MIN_ACCIDENT_HEIGHT_PX / 2).all()
