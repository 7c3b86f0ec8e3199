"""The repository works from a clone alone: no file in the code, tests, scenes, configs
or experiments refers to a path outside the repository root."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("jaxrt", "tests", "scenes", "configs", "experiments")
# Split so that this file does not match itself.
SHARED_FOLDER = "../" + "shared"
RELATIVE_PATH = re.compile(r"(?:\.\./)+[\w.-]*")
FILE_PARENT = re.compile(r"__file__\)?(?:\.resolve\(\))?\.parents\[(\d+)\]")


def _text_files():
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*")):
            if not path.is_file() or "__pycache__" in path.parts:
                continue
            try:
                yield path, path.read_text(encoding="utf-8")
            except UnicodeDecodeError:  # images, meshes, EXR files
                continue


def _outside_root(path: Path) -> bool:
    resolved = path.resolve()
    return resolved != ROOT and ROOT not in resolved.parents


def test_scan_sees_the_folders_it_claims_to_scan():
    scanned = {path.relative_to(ROOT).parts[0] for path, _ in _text_files()}
    assert scanned == set(FOLDERS)


def test_no_file_names_the_shared_folder_beside_the_repository():
    offenders = [str(p.relative_to(ROOT)) for p, text in _text_files() if SHARED_FOLDER in text]
    assert offenders == []


def test_every_relative_parent_path_stays_inside_the_repository():
    offenders = []
    for path, text in _text_files():
        for match in RELATIVE_PATH.finditer(text):
            if _outside_root(path.parent / match.group(0)):
                offenders.append(f"{path.relative_to(ROOT)}: {match.group(0)}")
    assert offenders == []


def test_every_file_parents_index_stays_inside_the_repository():
    offenders = []
    for path, text in _text_files():
        for match in FILE_PARENT.finditer(text):
            if _outside_root(path.parents[int(match.group(1))]):
                offenders.append(f"{path.relative_to(ROOT)}: parents[{match.group(1)}]")
    assert offenders == []


def test_the_scan_catches_a_path_above_the_root():
    # The checks above pass on an empty result, so show they can fail.
    # (The examples are built, not written, so that the scan of this file stays clean.)
    up2 = "../" * 2
    deep = ROOT / "tests"
    assert _outside_root(deep / (up2 + "elsewhere"))
    assert not _outside_root(deep / "../scenes")
    assert FILE_PARENT.search("Path(__file__).resolve().parents[" + "2]").group(1) == "2"
    assert RELATIVE_PATH.search(f'"{up2}x/y"').group(0) == up2 + "x"
