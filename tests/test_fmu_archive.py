"""Archive checks before extraction: traversal, absolute paths, escaping links, zip bombs."""

from __future__ import annotations

import os
import zipfile

import pytest
from broken_fmus import add_link, model_description

from analysis.errors import FMUError
from analysis.fmu.archive import ArchiveLimits, extracted, inspect_archive

XML = model_description("uav_good")


def _zip(path, entries: dict[str, bytes | str], links: dict[str, str] | None = None):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", XML)
        for name, data in entries.items():
            zf.writestr(zipfile.ZipInfo(name), data, zipfile.ZIP_DEFLATED)
        for name, target in (links or {}).items():
            add_link(zf, name, target)
    return path


def _snapshot(folder):
    return sorted(p.name for p in folder.iterdir())


def test_clean_archive_extracts_and_folder_is_removed(tmp_path):
    path = _zip(tmp_path / "ok.fmu", {"resources/data.txt": "abc", "binaries/linux64/": ""})
    assert inspect_archive(path) == []
    with extracted(path) as folder:
        assert (folder / "resources" / "data.txt").read_text() == "abc"
        assert (folder / "modelDescription.xml").is_file()
    assert not folder.exists()


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("../evil", "'..' component"),
        ("resources/../../evil", "'..' component"),
        ("/tmp/evil", "absolute path"),
        ("C:/evil", "drive letter"),
        ("..\\evil", "backslash"),
    ],
)
def test_path_traversal_entries_are_refused_before_anything_is_written(tmp_path, name, why):
    box = tmp_path / "box"
    box.mkdir()
    path = _zip(box / "bad.fmu", {name: "pwned"})
    problems = inspect_archive(path)
    assert any(why in p and repr(name) in p for p in problems), problems
    before = _snapshot(tmp_path), _snapshot(box)
    with pytest.raises(FMUError, match="unsafe FMU archive"):
        with extracted(path):
            pass
    assert (_snapshot(tmp_path), _snapshot(box)) == before
    assert not os.path.exists("/tmp/evil")


@pytest.mark.parametrize("target", ["../../outside", "/etc/passwd", "a/../../../x"])
def test_links_escaping_the_folder_are_refused(tmp_path, target):
    path = _zip(tmp_path / "link.fmu", {}, links={"resources/link": target})
    problems = inspect_archive(path)
    assert any("'resources/link'" in p and "link" in p for p in problems), problems


def test_link_inside_the_folder_becomes_a_copy_never_a_link(tmp_path):
    path = _zip(
        tmp_path / "inner.fmu", {"resources/a.txt": "data"}, links={"resources/b.txt": "a.txt"}
    )
    assert inspect_archive(path) == []
    with extracted(path) as folder:
        b = folder / "resources" / "b.txt"
        assert not b.is_symlink() and b.read_text() == "data"


def test_zip_bomb_refused_by_compression_ratio(tmp_path):
    path = _zip(tmp_path / "bomb.fmu", {"resources/zeros.bin": b"\0" * (8 << 20)})
    info = zipfile.ZipFile(path).getinfo("resources/zeros.bin")
    assert info.file_size / info.compress_size > 500  # a real high-ratio entry
    problems = inspect_archive(path)
    assert any("zeros.bin" in p and "ratio" in p for p in problems), problems
    with pytest.raises(FMUError, match="ratio"):
        with extracted(path):
            pass


def test_total_size_and_entry_count_limits_are_configurable(tmp_path):
    entries = {f"resources/f{i}.txt": os.urandom(1000) for i in range(20)}
    path = _zip(tmp_path / "many.fmu", entries)
    assert inspect_archive(path) == []
    small = ArchiveLimits(max_total_size=10_000, max_entries=10)
    problems = inspect_archive(path, small)
    assert any("21 entries, more than the limit of 10" in p for p in problems)
    assert any("more than the limit of 10000 bytes" in p for p in problems)


def test_missing_model_description_and_non_zip_are_problems(tmp_path):
    path = tmp_path / "empty.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("x.txt", "x")
    assert any("no modelDescription.xml" in p for p in inspect_archive(path))
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip")
    assert any("not a zip archive" in p for p in inspect_archive(junk))


def test_folder_removed_when_the_body_fails(tmp_path):
    path = _zip(tmp_path / "ok.fmu", {"resources/data.txt": "abc"})
    with pytest.raises(RuntimeError):
        with extracted(path) as folder:
            raise RuntimeError("boom")
    assert not folder.exists()


def test_limits_reject_nonsense():
    with pytest.raises(ValueError, match="max_ratio"):
        ArchiveLimits(max_ratio=0)
    with pytest.raises(ValueError, match="max_entries"):
        ArchiveLimits(max_entries=-1)
