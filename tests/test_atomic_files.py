"""Writing file sets together and checking outputs up front (latent_gym/atomic_files.py)."""

import pytest

from latent_gym.atomic_files import check_writable, write_files_together


def test_files_appear_together_and_a_failing_writer_leaves_the_old_ones(tmp_path):
    first, second = tmp_path / "weights.bin", tmp_path / "config.json"
    write_files_together({first: lambda p: p.write_bytes(b"w1"), second: lambda p: p.write_text("c1")})
    assert first.read_bytes() == b"w1" and second.read_text() == "c1"

    def fail(path):
        path.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_files_together({first: lambda p: p.write_bytes(b"w2"), second: fail})
    assert first.read_bytes() == b"w1" and second.read_text() == "c1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json", "weights.bin"]


def test_check_writable_names_the_flag(tmp_path):
    check_writable(tmp_path / "new" / "deeper" / "file.bin", "--out")  # creatable
    existing = tmp_path / "file.bin"
    existing.write_text("")
    check_writable(existing, "--out")  # overwritable
    with pytest.raises(NotADirectoryError, match="--out .* is a file, not a folder"):
        check_writable(existing / "inside.bin", "--out")
    with pytest.raises(IsADirectoryError, match="--out .* is a folder"):
        check_writable(tmp_path, "--out")
