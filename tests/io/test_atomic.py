"""Atomic output: same-folder temp file + fsync + os.replace; refuses inputs and bad folders."""

from __future__ import annotations

import os
import tempfile

import pytest

from poecal.errors import OutputError
from poecal.io import atomic_write_bytes, atomic_write_text


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_writes_content_and_leaves_no_temp_file(tmp_path):
    out = atomic_write_text(tmp_path / "a.yaml", "hello\n")
    assert out == (tmp_path / "a.yaml").resolve()
    assert (tmp_path / "a.yaml").read_text() == "hello\n"
    atomic_write_bytes(tmp_path / "a.yaml", b"second")
    assert (tmp_path / "a.yaml").read_bytes() == b"second"
    assert _listing(tmp_path) == ["a.yaml"]


def test_new_file_gets_umask_mode_not_0600(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "x")
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~umask


def test_output_equal_to_input_is_refused(tmp_path):
    inp = tmp_path / "model.yaml"
    inp.write_text("original")
    with pytest.raises(OutputError, match="refusing to overwrite the input") as e:
        atomic_write_text(inp, "new", inputs=[inp])
    assert str(inp) in str(e.value) and "\n" not in str(e.value)
    # through a different spelling of the same path and through a symlink
    os.symlink(inp, tmp_path / "link.yaml")
    for alias in (tmp_path / "." / "model.yaml", tmp_path / "link.yaml"):
        with pytest.raises(OutputError):
            atomic_write_text(alias, "new", inputs=[str(inp)])
    assert inp.read_text() == "original"
    assert _listing(tmp_path) == ["link.yaml", "model.yaml"]


def test_missing_folder_is_one_line_output_error(tmp_path):
    target = tmp_path / "no" / "such" / "out.yaml"
    with pytest.raises(OutputError, match="does not exist") as e:
        atomic_write_text(target, "x")
    assert str(target) in str(e.value) and "\n" not in str(e.value)


def test_folder_as_output_is_refused(tmp_path):
    with pytest.raises(OutputError, match="folder"):
        atomic_write_text(tmp_path, "x")


def test_unwritable_folder_is_output_error(tmp_path, monkeypatch):
    def deny(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", deny)
    with pytest.raises(OutputError, match="cannot write in folder.*Permission denied") as e:
        atomic_write_text(tmp_path / "out.yaml", "x")
    assert "\n" not in str(e.value)
    assert _listing(tmp_path) == []


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root ignores folder permissions")
def test_read_only_folder_for_real(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="cannot write"):
            atomic_write_text(ro / "out.yaml", "x")
    finally:
        ro.chmod(0o700)
    assert _listing(ro) == []


def test_failure_mid_write_keeps_old_file_and_removes_temp(tmp_path, monkeypatch):
    target = tmp_path / "out.yaml"
    target.write_text("old")

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OutputError, match="No space left"):
        atomic_write_text(target, "new content")
    assert target.read_text() == "old"
    assert _listing(tmp_path) == ["out.yaml"]


def test_journal_hears_of_the_file_before_its_rename(tmp_path, monkeypatch):
    """An interrupt right after the rename still finds the file in the journal."""
    from poecal.io import atomic

    heard, renamed = [], []
    real = os.replace

    def replace(src, dst):
        renamed.append(list(heard))  # what the journal knew when the rename began
        real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    with atomic.recording(lambda path, ident: heard.append((path, ident))):
        out = atomic_write_text(tmp_path / "m.yaml", "x")
    assert renamed == [[(out, atomic.file_id(out))]]
    atomic_write_text(tmp_path / "n.yaml", "y")  # outside the block: no journal
    assert len(heard) == 1
