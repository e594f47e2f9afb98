from __future__ import annotations

import pytest

from roadwatch.errors import InputError
from roadwatch.io.jsonfile import load_json


def test_reads_a_document(tmp_path):
    path = tmp_path / "a.json"
    path.write_text('{"a": [1, 2.5]}')
    assert load_json(path) == {"a": [1, 2.5]}


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        (None, "cannot read lane map"),
        (b"  \n", "empty lane map"),
        (b"{x", "lane map is not valid JSON"),
    ],
)
def test_bad_files_name_the_file(tmp_path, content, fragment):
    path = tmp_path / "lanes.geojson"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError) as info:
        load_json(path, "lane map")
    assert str(info.value).startswith(str(path))
    assert fragment in str(info.value)
