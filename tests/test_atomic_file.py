"""jaxrt/atomic_file.py: a file is replaced whole or not at all."""

from __future__ import annotations

import os

import pytest

from jaxrt import atomic_file
from jaxrt.atomic_file import replace_file


def test_text_and_bytes_replace_the_file_and_leave_no_temporary(tmp_path):
    path = tmp_path / "measurements.csv"
    replace_file(path, "a,b\r\n1,2\r\n")
    assert path.read_bytes() == b"a,b\r\n1,2\r\n"  # newlines as given, not translated
    replace_file(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["measurements.csv"]


def test_a_failed_rename_keeps_the_old_content_and_removes_the_temporary(tmp_path, monkeypatch):
    path = tmp_path / "fit.json"
    path.write_text("old")

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(atomic_file.os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        replace_file(path, "new")
    monkeypatch.setattr(atomic_file.os, "replace", os.replace)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit.json"]
