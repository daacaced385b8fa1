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


def test_a_character_device_stays_a_device(tmp_path):
    # /dev/null's numbers (1, 3): written to, it swallows the data and stays a device node.
    node = tmp_path / "null"
    os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    check_writable(node)
    atomic_write_text(node, "swallowed")
    assert stat.S_ISCHR(node.stat().st_mode)
    assert os.major(node.stat().st_rdev) == 1 and os.minor(node.stat().st_rdev) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]  # no temporary file left


def test_a_full_device_raises_naming_the_path(tmp_path):
    # /dev/full (1, 7): every write fails with ENOSPC, which must reach the caller.
    node = tmp_path / "full"
    os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    with pytest.raises(OSError) as caught:
        atomic_write_text(node, "x" * 100_000)
    assert caught.value.errno == 28 and stat.S_ISCHR(node.stat().st_mode)


def test_a_fifo_is_written_through_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = subprocess.Popen([sys.executable, "-c", "import sys; print(open(sys.argv[1]).read(), end='')",
                               str(fifo)], stdout=subprocess.PIPE, text=True)
    atomic_write_text(fifo, "through the pipe")
    out, _ = reader.communicate(timeout=60)
    assert out == "through the pipe"
    assert stat.S_ISFIFO(fifo.stat().st_mode)


def test_a_symlink_is_followed_and_kept(tmp_path):
    target = tmp_path / "real" / "data.txt"
    target.parent.mkdir()
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    check_writable(link)
    assert atomic_write_text(link, "new") == link
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in target.parent.iterdir()) == ["data.txt"]


def test_a_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "link.txt"
    target = tmp_path / "made.txt"
    link.symlink_to(target)
    atomic_write_text(link, "made")
    assert link.is_symlink() and target.read_text() == "made"


def test_a_regular_file_is_still_replaced_whole(tmp_path):
    target = tmp_path / "plain.txt"
    target.write_text("old")
    before = target.stat().st_ino
    atomic_write_text(target, "new")
    assert target.read_text() == "new" and target.stat().st_ino != before  # a rename, not a rewrite


def test_an_unwritable_folder_message_reads_as_one_sentence():
    with pytest.raises(ValueError) as caught:
        check_writable("/proc/w.png", "--out file")
    assert str(caught.value) == ("--out file /proc/w.png cannot be written: its folder /proc does not take new "
                                 "files (no such file or directory)")
