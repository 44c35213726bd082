"""harness.cosim.archive: untrusted zip archives, crafted here in tmp_path."""

import math
import stat
import struct
import zipfile
from pathlib import Path

import pytest
from crafted_archives import description_bomb

from harness.cosim.archive import ArchiveError, Limits, SafeArchive, extract_archive, normalised_name


def make_zip(path, members, compression=zipfile.ZIP_DEFLATED):
    """``members``: (name, bytes) or ZipInfo/bytes pairs, written as they are (no name sanitising)."""
    with zipfile.ZipFile(path, "w", compression) as archive:
        for name, data in members:
            info = name if isinstance(name, zipfile.ZipInfo) else zipfile.ZipInfo(name)
            info.compress_type = compression
            archive.writestr(info, data)
    return path


class EndlessMember:
    """An archive member whose reader never ends (as ``zipfile.ZipFile.open`` returns it): whatever size is
    asked, that many zero bytes."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def read(self, n):
        return bytes(n)


def test_a_plain_archive_is_extracted(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [("modelDescription.xml", b"<x/>"), ("binaries/", b""),
                                             ("resources/./deep//f.txt", b"hello")])
    dest = extract_archive(archive, tmp_path / "out")
    assert (dest / "modelDescription.xml").read_bytes() == b"<x/>"
    assert (dest / "resources" / "deep" / "f.txt").read_bytes() == b"hello"
    assert (dest / "binaries").is_dir()


@pytest.mark.parametrize("name", ["../evil.txt", "a/../../evil.txt", "/etc/evil.txt", "\\evil.txt",
                                  "C:evil.txt", "c:/evil.txt", "a\\..\\evil.txt", "..", "./", ""])
def test_unsafe_names_are_refused_before_anything_is_written(tmp_path, name):
    archive = make_zip(tmp_path / "a.zip", [("first.txt", b"1"), (name, b"evil")])
    with pytest.raises(ArchiveError) as caught:
        extract_archive(archive, tmp_path / "out" / "deeper")
    message = str(caught.value)
    assert "a.zip" in message and repr(name) in message and "\n" not in message
    assert not (tmp_path / "out").exists()  # refused while checking the list, before the first write
    assert not (tmp_path / "evil.txt").exists()


@pytest.mark.filterwarnings("ignore:Duplicate name")
@pytest.mark.parametrize("names", [("a.txt", "a.txt"), ("a.txt", "./a.txt"), ("A.txt", "a.txt"),
                                   ("d/", "d"), ("d", "d/x")])
def test_duplicate_and_colliding_names_are_refused(tmp_path, names):
    archive = make_zip(tmp_path / "a.zip", [(name, b"x") for name in names])
    with pytest.raises(ArchiveError, match="duplicate|which is a file"):
        SafeArchive(archive)


def test_symbolic_links_are_refused(tmp_path):
    link = zipfile.ZipInfo("resources/link")
    link.create_system = 3
    link.external_attr = (stat.S_IFLNK | 0o777) << 16
    archive = make_zip(tmp_path / "a.zip", [(link, b"/etc/passwd")])
    with pytest.raises(ArchiveError, match="symbolic link"):
        extract_archive(archive, tmp_path / "out")


def test_a_target_outside_the_folder_is_refused_even_through_an_existing_link(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / "resources").symlink_to(outside)  # planted before the extraction
    archive = make_zip(tmp_path / "a.zip", [("resources/f.txt", b"evil")])
    with pytest.raises(ArchiveError, match="outside"):
        extract_archive(archive, dest)
    assert list(outside.iterdir()) == []


def test_a_zip_bomb_is_refused_from_its_header(tmp_path):
    archive = make_zip(tmp_path / "bomb.zip", [("big.bin", bytes(64 << 20))])  # 64 MiB of zeros, ~64 kB
    assert archive.stat().st_size < 1 << 20
    with pytest.raises(ArchiveError, match=r"bomb.zip: member 'big.bin': expands \d+ times .* limit of 200"):
        extract_archive(archive, tmp_path / "out")
    limits = Limits(member_bytes=32 << 20, ratio=1e9)
    with pytest.raises(ArchiveError, match=r"67108864 bytes uncompressed, above the limit of 33554432 bytes "
                                           r"per member \(raise it with HARNESS_ARCHIVE_MAX_MEMBER_BYTES\)"):
        extract_archive(archive, tmp_path / "out", limits)
    assert extract_archive(archive, tmp_path / "out", Limits(ratio=1e9)).joinpath("big.bin").stat().st_size == 64 << 20


def test_the_total_and_the_member_count_are_limited(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [(f"f{i}.bin", bytes(1000)) for i in range(5)])
    with pytest.raises(ArchiveError, match="more than the limit of 4000 bytes in total"):
        SafeArchive(archive, Limits(total_bytes=4000))
    with pytest.raises(ArchiveError, match="5 members, above the limit of 4"):
        SafeArchive(archive, Limits(members=4))


def _lie_about_size(path, name: bytes, size: int):
    """Rewrite the uncompressed size of member ``name`` in the local and the central header."""
    data = bytearray(path.read_bytes())
    local = data.find(b"PK\x03\x04")
    while local >= 0:
        name_length = struct.unpack_from("<H", data, local + 26)[0]
        if data[local + 30:local + 30 + name_length] == name:
            struct.pack_into("<I", data, local + 22, size)
        local = data.find(b"PK\x03\x04", local + 4)
    central = data.find(b"PK\x01\x02")
    while central >= 0:
        name_length = struct.unpack_from("<H", data, central + 28)[0]
        if data[central + 46:central + 46 + name_length] == name:
            struct.pack_into("<I", data, central + 24, size)
        central = data.find(b"PK\x01\x02", central + 4)
    path.write_bytes(bytes(data))


def test_a_header_that_lies_about_the_size_does_not_get_past_the_limit(tmp_path, monkeypatch):
    import harness.cosim.archive

    archive = make_zip(tmp_path / "liar.zip", [("big.bin", bytes(8 << 20))])
    _lie_about_size(archive, b"big.bin", 100)
    assert zipfile.ZipFile(archive).getinfo("big.bin").file_size == 100
    with pytest.raises(ArchiveError, match="liar.zip: member 'big.bin': cannot be read"):
        extract_archive(archive, tmp_path / "out")
    assert not (tmp_path / "out" / "big.bin").exists()  # the partial file is removed

    # If the reader ever produced more than the header said, the chunked count stops it at the limit.
    monkeypatch.setattr(zipfile.ZipFile, "open", lambda self, info: EndlessMember())
    monkeypatch.setattr(harness.cosim.archive, "CHUNK", 1 << 16)
    with pytest.raises(ArchiveError, match="'big.bin': 1048576 bytes uncompressed, above the limit of "
                                           "1000000 bytes per member"):
        SafeArchive(archive, Limits(member_bytes=1_000_000)).read("big.bin")


def test_not_a_zip_and_a_missing_file_are_one_line_errors(tmp_path):
    (tmp_path / "x.fmu").write_bytes(b"not a zip")
    with pytest.raises(ArchiveError, match="'.*x.fmu' is not a readable FMU"):
        extract_archive(tmp_path / "x.fmu", tmp_path / "out", kind="FMU")
    with pytest.raises(ArchiveError, match="does not exist"):
        extract_archive(tmp_path / "none.fmu", tmp_path / "out")


def test_limits_from_the_environment():
    limits = Limits.from_environment({"HARNESS_ARCHIVE_MAX_MEMBER_BYTES": "5", "HARNESS_ARCHIVE_MAX_RATIO": "2.5"})
    assert limits.member_bytes == 5 and limits.ratio == 2.5 and limits.total_bytes == Limits().total_bytes
    for bad in ("-1", "abc", "0", "1.5"):
        with pytest.raises(ArchiveError, match="HARNESS_ARCHIVE_MAX_MEMBERS"):
            Limits.from_environment({"HARNESS_ARCHIVE_MAX_MEMBERS": bad})


def test_a_temporary_folder_is_made_and_removed_on_failure(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    good = make_zip(tmp_path / "good.zip", [("a.txt", b"a")])
    dest = extract_archive(good, None, kind="FMU")
    assert Path(dest).parent == tmp_path and Path(dest).name.startswith("fmu-")
    assert (Path(dest) / "a.txt").read_bytes() == b"a"
    bad = make_zip(tmp_path / "bad.zip", [("a.txt", b"a"), ("b.bin", bytes(2 << 20))])
    with pytest.raises(ArchiveError):
        extract_archive(bad, None, Limits(member_bytes=1 << 20))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["good.zip", "bad.zip", Path(dest).name])


def test_normalised_names():
    assert normalised_name("a/./b//c") == "a/b/c"
    assert normalised_name("dir/") == "dir/"
    assert normalised_name("a/../b") is None


def test_the_dist_fmus_extract(tmp_path):
    from harness.scenario import CONTROLLER_FMU, PLANT_FMU

    for fmu in (PLANT_FMU, CONTROLLER_FMU):
        dest = extract_archive(fmu, tmp_path / fmu.stem, kind="FMU")
        assert (dest / "modelDescription.xml").is_file()
        assert sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*") if p.is_file()) == sorted(
            n for n in zipfile.ZipFile(fmu).namelist() if not n.endswith("/"))


# --- issue 24, G and L1: model descriptions within the limits, small members, nesting ----------------------

ROOT = Path(__file__).resolve().parents[2]


def _peak_rss_bytes() -> int:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def test_a_model_description_is_read_within_the_limits_before_it_is_parsed(tmp_path):
    from harness.cosim.archive import read_model_description

    bomb = description_bomb(tmp_path / "bomb.fmu")
    assert bomb.stat().st_size < 300_000
    before = _peak_rss_bytes()
    with pytest.raises(ArchiveError, match=r"bomb.fmu: member 'modelDescription.xml': expands \d+ times"):
        read_model_description(bomb)
    assert _peak_rss_bytes() - before < 50 << 20  # FMPy parsing it took 670 MB
    plain = ROOT / "dist" / "ContactPlant.fmu"
    assert read_model_description(plain).modelName == "ContactPlant"
    with pytest.raises(ArchiveError, match=r"member 'modelDescription.xml': \d+ bytes uncompressed, above the limit "
                                           r"of 1000 bytes for a model description \(raise it with "
                                           r"HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES\)"):
        read_model_description(plain, Limits(description_bytes=1000))
    (tmp_path / "x.fmu").write_bytes(b"not a zip")
    with pytest.raises(ArchiveError, match="is not a readable FMU"):
        read_model_description(tmp_path / "x.fmu")


def test_small_members_that_expand_together_are_refused(tmp_path):
    """Each member below the size where its own ratio is checked, together 50 MB from an archive of 50 kB."""
    archive = make_zip(tmp_path / "many.zip", [(f"f{i}.bin", bytes(512 << 10)) for i in range(100)])
    assert archive.stat().st_size < 100_000
    with pytest.raises(ArchiveError, match=r"many.zip: member 'f\d+.bin': the members read so far expand to \d+ "
                                           r"bytes, \d+ times the archive's \d+ bytes, above the compression-ratio "
                                           r"limit of 200"):
        SafeArchive(archive)
    assert not (tmp_path / "out").exists()


def test_nested_archives_share_one_budget(tmp_path):
    """Within run_budget, what every archive gives counts together (an SSP and the FMUs inside it)."""
    import os

    from harness.cosim.archive import run_budget

    first = make_zip(tmp_path / "a.zip", [("a.bin", os.urandom(600_000))])
    second = make_zip(tmp_path / "b.zip", [("b.bin", os.urandom(600_000))])
    limits = Limits(total_bytes=1_000_000)
    for path in (first, second):  # each alone is within the limit
        extract_archive(path, tmp_path / f"alone-{path.stem}", limits)
    with run_budget(limits):
        extract_archive(first, tmp_path / "run-a")
        with pytest.raises(ArchiveError, match=r"b.zip: member 'b.bin': reading it takes the run's archives \(nested "
                                               r"ones included\) past the limit of 1000000 bytes in total"):
            extract_archive(second, tmp_path / "run-b")


def test_the_masters_loader_reads_an_extracted_description_only_within_the_limit(monkeypatch):
    """The pool's own reading of modelDescription.xml (after extraction) keeps to the same 64 MiB limit."""
    from harness.cosim import fmu_cache
    from harness.cosim.master import Instance, Master, MasterError, System

    root = Path(__file__).resolve().parents[2]
    size = len(zipfile.ZipFile(root / "dist" / "ContactPlant.fmu").read("modelDescription.xml"))
    fmu_cache.clear()
    monkeypatch.setenv("HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES", str(size - 1))
    monkeypatch.setattr(fmu_cache, "extract_fmu", lambda path, destination: __import__("fmpy").extract(
        str(path), str(destination)))  # what the archive's own checks would stop first
    try:
        with pytest.raises(MasterError, match=f"modelDescription.xml is {size} bytes; allowed: at most {size - 1}"):
            Master(System([Instance("plant", root / "dist" / "ContactPlant.fmu")]), step=0.1).simulate(0.0, 0.1)
    finally:
        fmu_cache.clear()


# --- issue 25: the survivors of the mutation round (each limit at its boundary, each refusal's message) ------

def _set_flag_bits(path, name: bytes, bits: int):
    """Set the general-purpose flag bits of member ``name`` in the local and the central header."""
    data = bytearray(path.read_bytes())
    for signature, flag_at, name_at, length_at in ((b"PK\x03\x04", 6, 30, 26), (b"PK\x01\x02", 8, 46, 28)):
        at = data.find(signature)
        while at >= 0:
            length = struct.unpack_from("<H", data, at + length_at)[0]
            if data[at + name_at:at + name_at + length] == name:
                struct.pack_into("<H", data, at + flag_at, bits)
            at = data.find(signature, at + 4)
    path.write_bytes(bytes(data))


def test_an_encrypted_member_is_refused(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [("plain.txt", b"a"), ("secret.txt", b"b")])
    _set_flag_bits(archive, b"secret.txt", 0x1)
    with pytest.raises(ArchiveError, match=r"a.zip: member 'secret.txt': is encrypted$"):
        SafeArchive(archive)


def test_the_member_count_and_the_sizes_are_allowed_up_to_their_limits(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [(f"f{i}.bin", bytes(1000)) for i in range(5)], zipfile.ZIP_STORED)
    with SafeArchive(archive, Limits(members=5, total_bytes=5000, member_bytes=1000)) as opened:
        assert sum(len(opened.read(name)) for name in opened.names) == 5000
    with pytest.raises(ArchiveError, match=r"member 'f0.bin': 1000 bytes uncompressed, above the limit of 999 "
                                           r"bytes per member"):
        SafeArchive(archive, Limits(member_bytes=999))
    with pytest.raises(ArchiveError, match=r"member 'f4.bin': the members add up to more than the limit of 4999 "
                                           r"bytes in total \(raise it with HARNESS_ARCHIVE_MAX_TOTAL_BYTES\)$"):
        SafeArchive(archive, Limits(total_bytes=4999))
    with pytest.raises(ArchiveError, match=r"a.zip: 5 members, above the limit of 4 \(raise it with "
                                           r"HARNESS_ARCHIVE_MAX_MEMBERS\)$"):
        SafeArchive(archive, Limits(members=4))


def test_the_compression_ratio_is_allowed_up_to_its_limit(tmp_path):
    """A stored member expands exactly once; a member of exactly ``ratio_from_bytes`` is not checked."""
    stored = make_zip(tmp_path / "stored.zip", [("s.bin", bytes(1000))], zipfile.ZIP_STORED)
    SafeArchive(stored, Limits(ratio=1.0, ratio_from_bytes=100)).close()
    with pytest.raises(ArchiveError, match=r"stored.zip: member 's.bin': expands 1 times \(1000 -> 1000 bytes\), "
                                           r"above the compression-ratio limit of 0.5 \(raise it with "
                                           r"HARNESS_ARCHIVE_MAX_RATIO\)$"):
        SafeArchive(stored, Limits(ratio=0.5, ratio_from_bytes=100))
    zeros = make_zip(tmp_path / "zeros.zip", [("z.bin", bytes(1000))])
    compressed = zipfile.ZipFile(zeros).getinfo("z.bin").compress_size
    assert compressed < 50
    SafeArchive(zeros, Limits(ratio=2.0, ratio_from_bytes=1000)).close()
    with pytest.raises(ArchiveError, match=rf"member 'z.bin': expands {1000 / compressed:.0f} times "
                                           rf"\({compressed} -> 1000 bytes\)"):
        SafeArchive(zeros, Limits(ratio=2.0, ratio_from_bytes=999))


def test_the_expansion_of_all_members_is_allowed_up_to_its_limit(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [(f"f{i}.bin", bytes(900)) for i in range(10)])
    size = archive.stat().st_size
    ratio = 9000 / size
    while ratio * size < 9000:
        ratio = math.nextafter(ratio, math.inf)
    SafeArchive(archive, Limits(ratio=ratio, ratio_from_bytes=1000)).close()
    below = math.nextafter(ratio, 0)
    with pytest.raises(ArchiveError, match=rf"a.zip: member 'f9.bin': the members read so far expand to 9000 bytes, "
                                           rf"{9000 / size:.0f} times the archive's {size} bytes"):
        SafeArchive(archive, Limits(ratio=below, ratio_from_bytes=1000))
    SafeArchive(archive, Limits(ratio=1.0, ratio_from_bytes=9000)).close()  # the first ratio_from_bytes are free


def test_the_runs_member_count_counts_every_archive(tmp_path):
    from harness.cosim.archive import run_budget

    first = make_zip(tmp_path / "a.zip", [(f"a{i}", b"a") for i in range(3)])
    second = make_zip(tmp_path / "b.zip", [(f"b{i}", b"b") for i in range(2)])
    with run_budget(Limits(members=5)) as budget:
        SafeArchive(first).close()
        SafeArchive(second).close()
        assert budget.members == 5
    with run_budget(Limits(members=4)):
        SafeArchive(first).close()
        with pytest.raises(ArchiveError, match=r"b.zip: 2 members bring the run's archives \(nested ones included\) "
                                               r"to 5, above the limit of 4 \(raise it with "
                                               r"HARNESS_ARCHIVE_MAX_MEMBERS\)$"):
            SafeArchive(second)
    SafeArchive(second, Limits(members=2)).close()  # outside a run, each archive has a budget of its own


def test_the_messages_of_duplicate_and_colliding_names(tmp_path):
    duplicate = make_zip(tmp_path / "d.zip", [("A.txt", b"x"), ("./a.txt", b"y")])
    with pytest.raises(ArchiveError, match=r"d.zip: member './a.txt': duplicate name \(same as 'A.txt'\)$"):
        SafeArchive(duplicate)
    nested = make_zip(tmp_path / "n.zip", [("a/b", b"x"), ("a/b/c/d", b"y")])
    with pytest.raises(ArchiveError, match=r"n.zip: member 'a/b/c/d': lies under 'a/b', which is a file$"):
        SafeArchive(nested)
    fine = make_zip(tmp_path / "f.zip", [("a/", b""), ("a/b/", b""), ("a/b/c", b"x"), ("ab", b"y")])
    with SafeArchive(fine) as opened:
        assert opened.names == ["a/", "a/b/", "a/b/c", "ab"]


def test_limits_must_be_positive_and_the_environment_is_checked():
    with pytest.raises(ValueError, match=r"Limits.members = 0; allowed: a number > 0"):
        SafeArchive(__file__, Limits(members=0))
    with pytest.raises(ValueError, match=r"Limits.ratio = -1.0; allowed: a number > 0"):
        SafeArchive(__file__, Limits(ratio=-1.0))
    assert Limits.from_environment({"HARNESS_ARCHIVE_MAX_MEMBERS": " "}) == Limits()
    assert Limits.from_environment({"HARNESS_ARCHIVE_MAX_RATIO": "1e3"}).ratio == 1000.0
    assert Limits.from_environment({"HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES": "7"}).description_bytes == 7
    for bad in ("nan", "-inf", "0", "x"):
        with pytest.raises(ArchiveError, match=rf"^HARNESS_ARCHIVE_MAX_RATIO='{bad}'; allowed: a positive number$"):
            Limits.from_environment({"HARNESS_ARCHIVE_MAX_RATIO": bad})
    with pytest.raises(ArchiveError, match=r"^HARNESS_ARCHIVE_MAX_TOTAL_BYTES='2.0'; allowed: a positive integer$"):
        Limits.from_environment({"HARNESS_ARCHIVE_MAX_TOTAL_BYTES": "2.0"})


def test_members_are_looked_up_by_their_normalised_name(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [("d/./f.txt", b"f")])
    with SafeArchive(archive) as opened:
        assert "d/f.txt" in opened and "./d//f.txt" in opened and "d/g.txt" not in opened
        assert "../d/f.txt" not in opened
        assert opened.info("./d/f.txt").filename == "d/./f.txt"
        for missing in ("d/g.txt", "../d/f.txt"):
            with pytest.raises(KeyError):
                opened.info(missing)
        assert opened.read("d//f.txt") == b"f"


def test_a_directory_entry_that_resolves_to_the_folder_itself_is_refused(tmp_path):
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / "d").symlink_to(dest)
    archive = make_zip(tmp_path / "a.zip", [("d/", b"")])
    with pytest.raises(ArchiveError, match=r"member 'd/': would be written to '.*out/d', outside '.*out'$"):
        extract_archive(archive, dest)


def test_reading_more_than_the_total_is_stopped_while_reading(tmp_path, monkeypatch):
    """A header that lies: the bytes read are counted against the archive's total, not only per member."""
    import harness.cosim.archive

    archive = make_zip(tmp_path / "liar.zip", [("big.bin", bytes(100))])

    monkeypatch.setattr(zipfile.ZipFile, "open", lambda self, info: EndlessMember())
    monkeypatch.setattr(harness.cosim.archive, "CHUNK", 1000)
    limits = Limits(total_bytes=5000, ratio=1e9)
    with pytest.raises(ArchiveError, match=r"liar.zip: member 'big.bin': reading it passes the limit of 5000 bytes "
                                           r"in total \(raise it with HARNESS_ARCHIVE_MAX_TOTAL_BYTES\)$"):
        SafeArchive(archive, limits).read("big.bin")
    opened = SafeArchive(archive, limits)
    with pytest.raises(ArchiveError, match="passes the limit of 5000"):
        opened.copy_to("big.bin", tmp_path / "out" / "big.bin", tmp_path / "out")
    assert opened.read_bytes == 5000 + 1000 and not (tmp_path / "out" / "big.bin").exists()


def test_a_temporary_folder_of_an_archive_is_named_so(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dest = extract_archive(make_zip(tmp_path / "a.zip", [("a.txt", b"a")]), None)
    assert Path(dest).name.startswith("archive-")


def test_fmu_file_names_are_allowed_up_to_200_bytes():
    from harness.cosim.archive import check_fmu_file_name

    check_fmu_file_name("a" * 196 + ".fmu", "here")
    check_fmu_file_name("x" * 40, "here")
    with pytest.raises(ArchiveError, match=r"^here: the FMU file name 'a{20}\.\.\.a{12}\.fmu' is 201 bytes long; "
                                           r"allowed: at most 200 bytes$"):
        check_fmu_file_name("a" * 197 + ".fmu", "here")
    with pytest.raises(ArchiveError, match="is 202 bytes long"):  # bytes, not characters
        check_fmu_file_name("é" * 99 + ".fmu", "here")


def test_a_model_description_in_a_folder_is_read_within_the_limit(tmp_path):
    from harness.cosim.archive import read_description_xml, read_model_description

    with pytest.raises(ArchiveError, match=r"'.*' has no modelDescription.xml: not an FMU$"):
        read_description_xml(tmp_path)
    (tmp_path / "modelDescription.xml").write_bytes(b"<fmiModelDescription/>")
    assert read_description_xml(tmp_path, Limits(description_bytes=22)) == b"<fmiModelDescription/>"
    with pytest.raises(ArchiveError, match=r"modelDescription.xml is 22 bytes, above the limit of 21 bytes \(raise "
                                           r"it with HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES\)$"):
        read_description_xml(tmp_path, Limits(description_bytes=21))
    with pytest.raises(ArchiveError, match=r"modelDescription.xml is not a readable model description: .+"):
        read_model_description(tmp_path)
    empty = make_zip(tmp_path / "empty.fmu", [("other.txt", b"x")])
    with pytest.raises(ArchiveError, match=r"'.*empty.fmu' has no modelDescription.xml: not an FMU$"):
        read_description_xml(empty)
    exact = make_zip(tmp_path / "exact.fmu", [("modelDescription.xml", b"<fmiModelDescription/>")])
    assert read_description_xml(exact, Limits(description_bytes=22)) == b"<fmiModelDescription/>"


def test_the_default_limits_are_the_documented_ones():
    limits = Limits()
    assert (limits.member_bytes, limits.total_bytes, limits.members) == (200 * 2**20, 2**30, 10_000)
    assert (limits.ratio, limits.ratio_from_bytes, limits.description_bytes) == (200.0, 2**20, 64 * 2**20)


def test_members_are_read_in_chunks_of_one_mebibyte(tmp_path, monkeypatch):
    """However long a lying member goes on, the reader asks for 1 MiB at a time and stops at the first above."""
    archive = make_zip(tmp_path / "liar.zip", [("big.bin", bytes(100))])
    asked = []

    class Endless:
        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def read(self, n):
            asked.append(n)
            return bytes(n)

    monkeypatch.setattr(zipfile.ZipFile, "open", lambda self, info: Endless())
    with pytest.raises(ArchiveError, match=r"'big.bin': 1048576 bytes uncompressed, above the limit of 1000 bytes"):
        SafeArchive(archive, Limits(member_bytes=1000)).read("big.bin")
    assert asked == [1 << 20]


def test_a_header_with_no_compressed_bytes_is_refused_with_its_ratio(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [("big.bin", bytes(2 << 20))])
    data = bytearray(archive.read_bytes())
    central = data.find(b"PK\x01\x02")
    struct.pack_into("<I", data, central + 20, 0)  # the central header's compressed size
    archive.write_bytes(bytes(data))
    assert zipfile.ZipFile(archive).getinfo("big.bin").compress_size == 0
    with pytest.raises(ArchiveError, match=r"member 'big.bin': expands 2097152 times \(0 -> 2097152 bytes\)"):
        SafeArchive(archive)


def test_a_directory_entry_after_its_files_and_an_existing_folder_are_extracted(tmp_path):
    archive = make_zip(tmp_path / "a.zip", [("d/f.txt", b"f"), ("d/", b""), ("e/", b"")])
    (tmp_path / "out" / "e").mkdir(parents=True)
    dest = extract_archive(archive, tmp_path / "out")
    assert (dest / "d" / "f.txt").read_bytes() == b"f" and (dest / "e").is_dir()
