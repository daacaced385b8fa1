"""Outputs that are not plain files keep their type: device nodes and FIFOs are written through,
symbolic links are followed; PNG data goes only under a .png name (all in a temporary folder)."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys


def _cli(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shrink_sampler.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def test_world_writes_through_a_device_node_and_a_symlink(tmp_path):
    null = tmp_path / "x"
    os.mknod(null, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # /dev/null's numbers
    target = tmp_path / "pictures" / "real.png"
    target.parent.mkdir()
    link = tmp_path / "link.png"
    link.symlink_to(target)
    result = _cli("world", "--seed", "41", "--out", str(link), "--json", str(null), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert stat.S_ISCHR(null.stat().st_mode) and os.minor(null.stat().st_rdev) == 3
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.png", "pictures", "x"]


def test_world_json_through_a_fifo_reaches_its_reader(tmp_path):
    fifo = tmp_path / "world.json"
    os.mkfifo(fifo)
    reader = subprocess.Popen([sys.executable, "-c", "import sys; print(open(sys.argv[1]).read(), end='')", str(fifo)],
                              stdout=subprocess.PIPE, text=True)
    result = _cli("world", "--seed", "41", "--out", str(tmp_path / "w.png"), "--json", str(fifo), cwd=tmp_path)
    text, _ = reader.communicate(timeout=120)
    assert result.returncode == 0, result.stderr
    assert json.loads(text)["seed"] == 41 and stat.S_ISFIFO(fifo.stat().st_mode)


def test_png_data_under_another_extension_is_refused_before_work(tmp_path):
    result = _cli("world", "--seed", "41", "--out", str(tmp_path / "w.jpg"), cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == (f"shrink-sampler world: error: --out {tmp_path / 'w.jpg'}: the picture is PNG "
                                     "data, so the file name must end in .png")
    assert list(tmp_path.iterdir()) == []


def test_a_path_under_proc_reads_as_one_sentence(tmp_path):
    result = _cli("world", "--seed", "41", "--out", "/proc/w.png", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == ("shrink-sampler world: error: --out file /proc/w.png cannot be written: its "
                                     "folder /proc does not take new files (no such file or directory)")
