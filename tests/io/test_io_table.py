from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from roadwatch.errors import InputError
from roadwatch.io.table import read_table, write_table
from roadwatch.recording import FLOAT_COLUMNS, Recording


@pytest.fixture
def rec() -> Recording:
    rng = np.random.default_rng(0)
    n = 40
    return Recording.from_columns(
        np.repeat(np.arange(10) * 0.1 + 1700000000.123456789, 4),
        np.tile(["a", "b", "c", "10"], 10),
        rng.normal(size=n) * 100,
        rng.normal(size=n),
        classes=np.tile(["CAR", "TRUCK", "VAN", "BUS"], 10),
        yaw=rng.uniform(-np.pi, np.pi, n),
        vx=rng.normal(size=n),
        vy=rng.normal(size=n),
        score=rng.uniform(size=n),
        extras={"lane_hint": np.arange(n)},
    )


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trip_is_exact(rec, tmp_path, suffix):
    path = write_table(rec, tmp_path / f"t{suffix}")
    back = read_table(path)
    for name in ("timestamp", "frame", "track", "cls", *FLOAT_COLUMNS):
        np.testing.assert_array_equal(getattr(back, name), getattr(rec, name), err_msg=name)
    assert back.track_names.tolist() == rec.track_names.tolist()
    assert back.extras["lane_hint"].tolist() == rec.extras["lane_hint"].tolist()


def test_parquet_chosen_by_content_not_suffix(rec, tmp_path):
    path = tmp_path / "t.parquet"
    write_table(rec, path)
    renamed = path.rename(tmp_path / "data.bin")
    assert read_table(renamed).n_rows == rec.n_rows


def test_real_ngsim_tables_read(shared_data):
    for folder in sorted((shared_data / "ngsim").iterdir()):
        if not folder.is_dir():
            continue
        rec = read_table(folder / "tracks.csv")
        raw = pa.csv.read_csv(folder / "tracks.csv")
        assert rec.n_rows == raw.num_rows
        assert rec.n_tracks == len(set(raw.column("track_id").to_pylist()))
        assert rec.frame_rate().rate_hz == pytest.approx(10.0, rel=1e-6)
        assert rec.has("vx")
        assert not rec.has("z")


def _csv(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("", ["empty file"]),
        ("timestamp,track_id,x,y\n", ["empty"]),
        ("timestamp,track_id,x\n0,a,1\n", ["field 'y'", "missing required column"]),
        ("timestamp,track_id,x,y\n0,a,1,2\n0.1,a,oops,2\n", ["field 'x'", "row 2", "not a number"]),
        ("timestamp,track_id,x,y\n0,a,1,2\n0.1,a,,2\n", ["field 'x'", "row 2", "missing value"]),
        ("timestamp,track_id,x,y\n0,a,1,2\n0.1,a,inf,2\n", ["field 'x'", "row 2", "infinite"]),
        ("timestamp,track_id,x,y\n0,a,1,2\n0,a,3,4\n", ["field 'timestamp'", "row 2", "duplicate"]),
        (
            "timestamp,track_id,x,y,class\n0,a,1,2,ufo\n",
            ["field 'class'", "row 1", "unknown class"],
        ),
    ],
)
def test_bad_csv_is_one_line_error(tmp_path, text, fragments):
    path = _csv(tmp_path, text)
    with pytest.raises(InputError) as info:
        read_table(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert "\n" not in msg
    for frag in fragments:
        assert frag in msg


def test_corrupt_parquet(tmp_path):
    path = tmp_path / "t.parquet"
    path.write_bytes(b"PAR1" + b"\x00" * 20)
    with pytest.raises(InputError, match="not a readable Parquet"):
        read_table(path)


def test_parquet_missing_column(tmp_path):
    path = tmp_path / "t.parquet"
    pq.write_table(pa.table({"timestamp": [0.0], "track_id": ["a"], "x": [1.0]}), path)
    with pytest.raises(InputError, match="field 'y'"):
        read_table(path)


def test_write_failure_keeps_previous_file(rec, tmp_path, monkeypatch):
    path = write_table(rec, tmp_path / "t.csv")
    before = path.read_bytes()

    def boom(*_a, **_k):
        raise OSError("disk full")

    monkeypatch.setattr("pyarrow.csv.write_csv", boom)
    with pytest.raises(OSError):
        write_table(rec, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]
