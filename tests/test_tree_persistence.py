"""save / load of a SampleSpaceTree: round trip, signature, truncation, corruption."""

import json
import struct

import numpy as np
import pytest

from shrink_sampler import SampleSpaceTree
from shrink_sampler.carving.base_regions import DiscRegion
from shrink_sampler.errors import FileFormatError


@pytest.fixture
def tree():
    t = SampleSpaceTree([-5, -3, -np.pi], [5, 3, np.pi], 5, periodic=[False, False, True])
    rng = np.random.default_rng(0)
    for _ in range(5):
        t.carve_region(DiscRegion(rng.uniform([-5, -3], [5, 3]), 0.6))
    t.carve_voxels(rng.integers(0, 32, (200, 3)))
    t.restore_box([0, 0, 0], [2, 2, 1])
    t.check_invariants()
    return t


def test_round_trip_is_identical(tree, tmp_path):
    path = tmp_path / "tree.sst"
    tree.save(path, signature="world-1/robot-a")
    loaded = SampleSpaceTree.load(path, expected_signature="world-1/robot-a")
    loaded.check_invariants()
    assert loaded == tree
    assert loaded.signature == "world-1/robot-a"
    assert loaded.free_voxels == tree.free_voxels and loaded.node_count == tree.node_count
    assert np.array_equal(loaded.periodic, tree.periodic)
    assert np.array_equal(loaded.low, tree.low) and np.array_equal(loaded.high, tree.high)
    # Same structure => the same samples from the same seed.
    a = tree.sample(1000, np.random.default_rng(9))
    b = loaded.sample(1000, np.random.default_rng(9))
    assert np.array_equal(a, b)
    # Saving again gives the same bytes (canonical breadth-first layout).
    loaded.save(tmp_path / "again.sst", signature="world-1/robot-a")
    assert (tmp_path / "again.sst").read_bytes() == path.read_bytes()
    # A loaded tree keeps working.
    loaded.carve_box(loaded.low, loaded.high)
    loaded.check_invariants()
    assert loaded.free_voxels == 0


def test_default_signature_and_fresh_tree(tmp_path):
    empty = SampleSpaceTree([0], [1], 3)
    empty.signature = "s"
    empty.save(tmp_path / "e.sst")
    loaded = SampleSpaceTree.load(tmp_path / "e.sst")
    assert loaded == empty and loaded.signature == "s" and loaded.node_count == 1


def test_signature_mismatch_is_refused(tree, tmp_path):
    path = tmp_path / "tree.sst"
    tree.save(path, signature="world-1")
    with pytest.raises(ValueError, match="another world or robot"):
        SampleSpaceTree.load(path, expected_signature="world-2")
    assert SampleSpaceTree.load(path) == tree  # no expectation: accepted


def test_write_is_atomic_and_leaves_no_temporary_files(tree, tmp_path):
    path = tmp_path / "tree.sst"
    path.write_bytes(b"old content")
    tree.save(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tree.sst"]
    assert SampleSpaceTree.load(path) == tree
    with pytest.raises(OSError):
        tree.save(tmp_path / "missing-dir" / "tree.sst")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tree.sst"]


def test_truncated_files_are_refused(tree, tmp_path):
    path = tmp_path / "tree.sst"
    tree.save(path)
    data = path.read_bytes()
    for cut in sorted({0, 5, 16, 40, len(data) // 2, len(data) - 33, len(data) - 1}):
        bad = tmp_path / f"cut{cut}.sst"
        bad.write_bytes(data[:cut])
        with pytest.raises(ValueError, match="truncated|corrupted"):
            SampleSpaceTree.load(bad)


def test_corrupted_files_are_refused(tree, tmp_path):
    path = tmp_path / "tree.sst"
    tree.save(path)
    data = path.read_bytes()
    rng = np.random.default_rng(1)
    positions = [0, 9, 13, 20, len(data) - 1] + list(rng.integers(16, len(data), 25))
    for pos in positions:
        corrupted = bytearray(data)
        corrupted[pos] ^= 0x41
        bad = tmp_path / "bad.sst"
        bad.write_bytes(bytes(corrupted))
        with pytest.raises(ValueError):
            SampleSpaceTree.load(bad)
    (tmp_path / "extra.sst").write_bytes(data + b"\0")
    with pytest.raises(ValueError, match="trailing"):
        SampleSpaceTree.load(tmp_path / "extra.sst")


def _rewrite(data: bytes, edit) -> bytes:
    """Re-encode a file with an edited header and valid checksums (a well-formed lie)."""
    import hashlib

    magic, version, length = struct.unpack_from("<8sII", data)
    header = json.loads(data[16 : 16 + length])
    payload = data[16 + length : -32]
    header, payload = edit(header, payload)
    header["payload_length"] = len(payload)
    header["payload_sha256"] = hashlib.sha256(payload).hexdigest()
    hb = json.dumps(header).encode()
    body = struct.pack("<8sII", magic, version, len(hb)) + hb + payload
    return body + hashlib.sha256(body).digest()


@pytest.mark.parametrize("edit,match", [
    (lambda h, p: ({**h, "depth": 0}, p), "invalid header"),
    (lambda h, p: ({**h, "periodic": [True]}, p), "invalid header"),
    (lambda h, p: ({**h, "level_nodes": h["level_nodes"][:-1]}, p), "layout"),
    (lambda h, p: (h, p[:-4]), "payload"),
    (lambda h, p: (h, b"\xff" * 4 + p[4:]), "sentinel|references"),
    (lambda h, p: ({k: v for k, v in h.items() if k != "signature"}, p), "invalid header"),
])
def test_well_formed_but_inconsistent_content_is_refused(tree, tmp_path, edit, match):
    path = tmp_path / "tree.sst"
    tree.save(path)
    bad = tmp_path / "bad.sst"
    bad.write_bytes(_rewrite(path.read_bytes(), edit))
    with pytest.raises(ValueError, match=match):
        SampleSpaceTree.load(bad)


def test_wrong_magic_and_version(tree, tmp_path):
    path = tmp_path / "tree.sst"
    tree.save(path)
    data = path.read_bytes()
    (tmp_path / "m.sst").write_bytes(b"NOTATREE" + data[8:])
    with pytest.raises(ValueError, match="magic"):
        SampleSpaceTree.load(tmp_path / "m.sst")
    (tmp_path / "v.sst").write_bytes(data[:8] + struct.pack("<I", 99) + data[12:])
    with pytest.raises(ValueError, match="version 99"):
        SampleSpaceTree.load(tmp_path / "v.sst")


class _CountingOpen:
    """``open`` that counts the bytes read through it."""

    def __init__(self) -> None:
        self.read = 0

    def __call__(self, path, mode="r"):
        stream = open(path, mode)
        counter = self

        class Reader:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                stream.close()

            def fileno(self):
                return stream.fileno()

            def read(self, n=-1):
                data = stream.read(n)
                counter.read += len(data)
                return data

        return Reader()


@pytest.mark.parametrize("kind", ["tree", "knowledge"])
def test_a_huge_file_is_refused_by_its_header_without_reading_the_payload(tree, tmp_path, monkeypatch, kind):
    from shrink_sampler.carving.knowledge_files import NamedTree, load_trees, save_trees
    from shrink_sampler.tree import file_container

    path = tmp_path / "huge.sst"
    if kind == "tree":
        tree.save(path, signature="s")
    else:
        save_trees(path, "s", [NamedTree("base", ("a", "b", "c"), tree)], {"boxes": []})
    size = path.stat().st_size
    with open(path, "r+b") as stream:
        stream.truncate(1_500_000_000)  # sparse: 1.5 GB of trailing bytes after a valid file
    counting = _CountingOpen()
    monkeypatch.setattr(file_container, "open", counting, raising=False)
    load = SampleSpaceTree.load if kind == "tree" else load_trees
    with pytest.raises(FileFormatError, match=f"{1_500_000_000 - size} trailing bytes"):
        load(path)
    assert counting.read < 2 * size  # the prefix and the header, never the payload
    # A header that declares more payload than the file holds: truncated, said before reading it.
    data = path.read_bytes()[:size] if kind == "tree" else None
    if data is not None:
        prefix = struct.unpack_from("<8sII", data)
        header = json.loads(data[16:16 + prefix[2]])
        header["payload_length"] = 1_500_000_000
        hb = json.dumps(header).encode()
        path.write_bytes(struct.pack("<8sII", prefix[0], prefix[1], len(hb)) + hb + data[16 + prefix[2]:])
        counting.read = 0
        with pytest.raises(FileFormatError, match="invalid header|truncated"):
            SampleSpaceTree.load(path)
        assert counting.read < 2 * size


def test_the_files_of_the_previous_version_still_load():
    from pathlib import Path

    from shrink_sampler.carving.knowledge import load_knowledge

    data = Path(__file__).parent / "data"
    tree = SampleSpaceTree.load(data / "obstacle_depth6_world41.sst")
    assert tree.depth == 6 and tree.removed_voxels > 0
    saved = load_knowledge(data / "arm_depth6_world41.sst")
    assert saved.carve == "arm" and len(saved.arm_obstacles) == 0
    q = np.array([[4.9, 2.9, 0, 0, 0, 0, 0], [-4.9, -2.9, 0, 0, 0, 0, 0]])
    assert saved.is_carved(q).tolist() == [True, False]
