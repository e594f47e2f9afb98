from __future__ import annotations

import numpy as np
import pytest
from report_helpers import QUEUE_X, pixel, rgb

from roadwatch.events import Event
from roadwatch.report.camera import DETECTION_COLOUR, camera_view
from roadwatch.vision.decode import Detections
from roadwatch.vision.render import look_at_view, to_camera

W, H = 640, 400


@pytest.fixture
def view():
    return look_at_view((470.0, -15.0, 8.0), 0.5, 0.25, focal_px=700.0, width=W, height=H)


def test_participant_box_and_detections_drawn_where_projected(queue_rec, view):
    cam = to_camera(view, "cam0")
    ev = Event(
        type="standing_vehicle",
        track_ids=("q2",),
        start_time=0.0,
        end_time=59.9,
        x=QUEUE_X[2],
        y=0.0,
        detected_time=30.0,
    )
    k = int(np.argmin(np.abs(queue_rec.frame_times - 30.0)))
    dets = Detections(np.array([[100.0, 50.0, 200.0, 150.0]]), np.array([0.9]), np.array([0]))
    fig = camera_view(np.zeros((H, W, 3), np.uint8), cam, queue_rec, ev, k, detections=dets)
    ax = fig.axes[0]
    # independently: the 8 corners of q2's box (4.5 x 1.8 x 1.5 m car, centre z = 0.75) through
    # K [R | t] of the view
    row = queue_rec.frame_rows(k)[queue_rec.track_id[queue_rec.frame_rows(k)] == "q2"][0]
    L, Wd, Ht = queue_rec.length[row], queue_rec.width[row], queue_rec.height[row]
    corners = np.array(
        [
            [QUEUE_X[2] + sx * L / 2, sy * Wd / 2, Ht / 2 + sz * Ht / 2]
            for sx in (-1, 1)
            for sy in (-1, 1)
            for sz in (-1, 1)
        ]
    )
    cam_pts = corners @ view.world_to_camera[:3, :3].T + view.world_to_camera[:3, 3]
    uvw = cam_pts @ view.K.T
    want = {tuple(np.round(p, 6)) for p in uvw[:, :2] / uvw[:, 2:]}
    edges = [ln for ln in ax.lines if len(ln.get_xdata()) == 2]
    assert len(edges) == 12
    ends = {tuple(np.round(p, 6)) for ln in edges for p in np.column_stack(ln.get_data())}
    assert ends == want
    rect = next(p for p in ax.patches if p.get_x() == 100.0)
    assert (rect.get_width(), rect.get_height()) == (100.0, 100.0)
    assert np.abs(pixel(fig, ax, 150.0, 50.0) - rgb(DETECTION_COLOUR)).max() <= 40
    assert ax.get_xlim() == (0.0, W) and ax.get_ylim() == (H, 0.0)


def test_report_with_images_has_camera_views(cli, queue_rec, site, view, tmp_path):
    pytest.importorskip("PIL")
    from PIL import Image

    from roadwatch.io.events import write_events
    from roadwatch.io.images import write_cameras_json
    from roadwatch.io.lanes import write_lanes
    from roadwatch.io.table import write_table

    write_table(queue_rec, tmp_path / "rec" / "tracks.parquet")
    write_lanes(site, tmp_path / "rec" / "lanes.geojson")
    img_dir = tmp_path / "images"
    write_cameras_json({"cam0": to_camera(view, "cam0")}, img_dir / "cameras.json")
    (img_dir / "cam0").mkdir()
    Image.fromarray(np.full((H, W, 3), 90, np.uint8)).save(img_dir / "cam0" / "000300.png")
    ev = Event(
        type="standing_vehicle",
        track_ids=("q2",),
        start_time=0.0,
        end_time=59.9,
        x=QUEUE_X[2],
        y=0.0,
        detected_time=30.0,
    )
    write_events(tmp_path / "ev.jsonl", [ev])
    out = tmp_path / "r.html"
    res = cli(
        "report",
        tmp_path / "ev.jsonl",
        "--recording",
        tmp_path / "rec" / "tracks.parquet",
        "--images",
        img_dir,
        "--out",
        out,
    )
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r_files" / "event001-standing_vehicle-camera-cam0.png").is_file()
    assert out.read_text().count("data:image/png;base64,") == 1 + 3 + 4  # + traffic and safety
