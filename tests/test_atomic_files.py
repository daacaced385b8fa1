"""Atomic writes: whole files only, the usual file mode, errors that name the caller's path."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from shrink_sampler.atomic_files import atomic_write_text, check_writable, check_writable_folder


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_new_files_get_0666_less_the_umask(tmp_path, umask):
    # A subprocess, so that changing the umask cannot leak into other tests.
    target = tmp_path / f"file_{umask:o}.txt"
    code = ("import os, sys; os.umask(int(sys.argv[2], 8)); "
            "from shrink_sampler.atomic_files import atomic_write_text; atomic_write_text(sys.argv[1], 'x')")
    subprocess.run([sys.executable, "-c", code, str(target), f"{umask:o}"], check=True)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


def test_existing_file_keeps_its_mode(tmp_path):
    target = tmp_path / "kept.txt"
    target.write_text("old")
    os.chmod(target, 0o640)
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_missing_folder_error_names_the_given_path(tmp_path):
    target = tmp_path / "nodir" / "w.png"
    with pytest.raises(FileNotFoundError) as caught:
        atomic_write_text(target, "x")
    assert str(target) in str(caught.value)
    assert ".tmp" not in str(caught.value)


def test_check_writable_creates_missing_folders(tmp_path):
    target = tmp_path / "a" / "b" / "t.sst"
    assert check_writable(target) == target
    assert target.parent.is_dir()
    assert not target.exists()


def test_check_writable_refuses_unwritable_places(tmp_path):
    with pytest.raises(ValueError, match="/proc/x"):
        check_writable_folder("/proc/x")
    with pytest.raises(ValueError, match="is a folder"):
        check_writable(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ValueError, match="cannot be created"):
        check_writable(blocker / "sub" / "x.json")
