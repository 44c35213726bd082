"""Writing outputs (``harness.cosim.outputs``): the temporary file, kept permissions, refusals and their words."""

from __future__ import annotations

import os

import pytest

from harness.cosim.outputs import (
    OutputPathError,
    atomic_path,
    check_distinct,
    check_output_folder,
    check_output_path,
    write_text,
)


def test_the_temporary_file_keeps_a_suffix_of_up_to_ten_characters(tmp_path):
    for name, suffix in (("a.csv", ".csv"), ("b.abcdefghi", ".abcdefghi"), ("c.abcdefghij", ""), ("d", "")):
        with atomic_path(tmp_path / name) as temporary:
            assert temporary.parent == tmp_path and temporary.suffix == suffix, name
            temporary.write_text("x")
        assert (tmp_path / name).read_text() == "x"


def test_an_existing_outputs_permissions_are_kept(tmp_path):
    target = tmp_path / "run.csv"
    target.write_text("old")
    target.chmod(0o640)
    write_text(target, "new")
    assert target.read_text() == "new" and target.stat().st_mode & 0o7777 == 0o640


def test_a_failed_block_raises_its_own_error_even_if_it_removed_the_temporary_file(tmp_path):
    with pytest.raises(ValueError, match="the block's own"):
        with atomic_path(tmp_path / "out.txt") as temporary:
            temporary.unlink()
            raise ValueError("the block's own")
    assert list(tmp_path.iterdir()) == []


def test_a_wrong_or_missing_suffix_is_named(tmp_path):
    with pytest.raises(OutputPathError, match=r"--plot '.*plot' has no suffix; allowed: \.png, \.pdf$"):
        check_output_path(tmp_path / "plot", "--plot", suffixes=(".png", ".pdf"))
    with pytest.raises(OutputPathError, match=r"--plot '.*plot\.txt' has suffix '\.txt'; allowed: \.png, \.pdf$"):
        check_output_path(tmp_path / "plot.txt", "--plot", suffixes=(".png", ".pdf"))


def test_a_folder_to_make_with_mkdir_is_accepted_and_without_refused(tmp_path):
    wanted = tmp_path / "new" / "deeper"
    assert check_output_folder(wanted, "--out-dir", mkdir=True) == wanted
    with pytest.raises(OutputPathError, match="the folder does not exist; create it, or give --mkdir"):
        check_output_folder(wanted, "--out-dir")
    assert not (tmp_path / "new").exists()


def test_two_inputs_may_be_one_file_but_an_output_may_not_be_an_input(tmp_path):
    fmu, out = tmp_path / "a.fmu", tmp_path / "run.csv"
    fmu.write_text("zip")
    check_distinct([(out, "--output")], [(fmu, "first FMU"), (fmu, "second FMU")])
    with pytest.raises(OutputPathError, match=f"^--output and first FMU are the same file '{fmu}'; give each"):
        check_distinct([(fmu, "--output")], [(fmu, "first FMU")])
    os.link(fmu, tmp_path / "b.fmu")
    with pytest.raises(OutputPathError, match=f"^--output and first FMU are the same file \\('{fmu}' and "
                                              f"'{tmp_path / 'b.fmu'}'\\); give each output a file of its own$"):
        check_distinct([(tmp_path / "b.fmu", "--output")], [(fmu, "first FMU")])


def test_without_pathconf_a_name_may_have_255_bytes(tmp_path, monkeypatch):
    """Where os has no pathconf (Windows), names are held to 255 bytes."""
    monkeypatch.delattr(os, "pathconf")
    assert check_output_path(tmp_path / ("n" * 255), "--output") == tmp_path / ("n" * 255)
    with pytest.raises(OutputPathError, match="the name is 256 bytes long; allowed: at most 255 bytes"):
        check_output_path(tmp_path / ("n" * 256), "--output")
