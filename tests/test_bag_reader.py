"""The bag reader's own paths against independent oracles: the chunk walker on records built by
hand, bags in every layout MCAP allows (unchunked, zstd, lz4, none) against mcap's own reader,
a message that does not decode in the middle of a chunk, and the refusals of what is not a bag
of this project."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from xy_contour_control.tools.bag_reader import chunk_records, mcap_file, read_bag
from xy_contour_control.tools.recover import recover
from xy_contour_control.tools.scoring import score_bag
from xy_interfaces_py.errors import BagError
from xy_interfaces_py.kernels import compiled

from .tools.mcap_rewrite import rewrite

FIXTURE = Path(__file__).parent / "fixtures" / "bag_0_1_m2_case2_delay1"


def record(opcode: int, body: bytes) -> bytes:
    """An MCAP record: opcode, u64 length, body."""
    return struct.pack("<BQ", opcode, len(body)) + body


def message_body(channel: int, sequence: int, log_time: int, data: bytes) -> bytes:
    return struct.pack("<HIqQ", channel, sequence, log_time, 77) + data


def walk(data: bytes) -> tuple[int, np.ndarray]:
    out = np.full((len(data) // 9 + 1, 5), -7, dtype=np.int64)
    n = chunk_records(np.frombuffer(data, dtype=np.uint8), out)
    again = np.full_like(out, -7)
    assert compiled(chunk_records)(np.frombuffer(data, dtype=np.uint8), again) == n
    assert np.array_equal(out[:max(n, 0)], again[:max(n, 0)])
    return n, out


def test_the_chunk_walker_reads_records_built_by_hand() -> None:
    """Per record: opcode, where its body starts, its length, and for a Message its channel
    and its log time (a negative one too: the top byte is signed)."""
    first = record(0x04, b"abc")
    second = record(0x05, message_body(7, 9, -(3 << 56) - 5, b"xyz"))
    third = record(0x05, message_body(65535, 1, 123456789012345678, b""))
    n, out = walk(first + second + third)
    assert n == 3
    assert out[0, :3].tolist() == [0x04, 9, 3]
    assert out[1].tolist() == [0x05, len(first) + 9, 22 + 3, 7, -(3 << 56) - 5]
    assert out[2].tolist() == [0x05, len(first) + len(second) + 9, 22, 65535,
                               123456789012345678]
    assert walk(b"")[0] == 0


@pytest.mark.parametrize("data, why", [
    (record(0x04, b"abc")[:8], "a header cut short"),
    (struct.pack("<BQ", 0x04, 1 << 32) + b"x", "a length of 4 GiB"),
    (struct.pack("<BQ", 0x04, 1 << 56) + b"x", "a length's top byte"),
    (record(0x04, b"abcd")[:-1], "a body past the end"),
    (record(0x04, b"ab") + record(0x05, b"\x00" * 21), "a Message shorter than its header"),
    (record(0x05, message_body(1, 1, 1, b"")) + b"\x05\x00", "a second record's header cut"),
])
def test_the_chunk_walker_refuses_records_that_do_not_parse(data: bytes, why: str) -> None:
    assert walk(data)[0] == -1, why


def plain_read(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message of a bag as mcap's own reader gives it: topic, log time, data."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        return [(channel.topic, message.log_time, message.data)
                for _, channel, message in make_reader(stream).iter_messages(log_time_order=False)]


@pytest.mark.parametrize("compression, chunked", [
    ("zstd", True), ("lz4", True), ("none", True), ("none", False)])
def test_every_layout_reads_and_scores_as_the_recorders(tmp_path: Path, compression: str,
                                                        chunked: bool) -> None:
    """The same messages in chunks compressed with zstd, lz4 or nothing, or in no chunks at
    all: every message read (topic, log time, decoded fields) equals mcap's own reading, and
    the score equals that of the recorder's file."""
    bag = rewrite(FIXTURE, tmp_path / "b.mcap", chunk_size=16 * 1024, compression=compression,
                  chunked=chunked)
    recorded = read_bag(bag)
    assert recorded.ending == "complete"
    plain = plain_read(bag)
    assert sorted(recorded.messages) == sorted({t for t, _, _ in plain})
    for topic, messages in recorded.messages.items():
        assert recorded.log_times[topic] == [t for name, t, _ in plain if name == topic]
        assert len(messages) == sum(name == topic for name, _, _ in plain)
    expected = score_bag(FIXTURE).result
    got = score_bag(bag).result
    for key in ("status", "reason", "steps_scored", "contour_error_um", "axis_error_um"):
        assert got[key] == expected[key], key


def test_a_message_that_does_not_decode_ends_the_reading_after_what_came_before(
        tmp_path: Path) -> None:
    """A config message (decoded one by one, never in bulk) replaced by bytes no decoder
    takes, in the middle of a chunk: the reading is ``corrupt`` and holds exactly the
    messages before it in file order, by mcap's own reading, with the scorer's bulk columns
    and without."""
    plain = plain_read(mcap_file(FIXTURE))
    bad = next(i for i, (topic, _, _) in enumerate(plain) if topic == "/xy/config")
    assert 0 < bad < len(plain) - 1
    index = iter(range(len(plain)))  # (the messages in file order)
    bag = rewrite(FIXTURE, tmp_path / "b.mcap", lambda topic, t, data: b"\x00\x01\x00\x00\xff"
                  if next(index) == bad else data, chunk_size=16 * 1024, compression="lz4")
    recorded = read_bag(bag)
    assert recorded.ending == "corrupt" and recorded.problem.startswith("unreadable record")
    before = plain[:bad]
    for topic in {t for t, _, _ in plain}:
        assert len(recorded.messages.get(topic, [])) == sum(t == topic for t, _, _ in before)
    from xy_contour_control.tools.rebuild import read_for_trace

    bulk = read_for_trace(bag)
    assert bulk.ending == "corrupt"
    for topic in {t for t, _, _ in plain}:
        assert bulk.count(topic) == sum(t == topic for t, _, _ in before), topic
    with pytest.raises(BagError, match=r"no /xy/config message: .* ended early: unreadable"):
        score_bag(bag)


def tiny_bag(path: Path, topic: str, encoding: str = "cdr",
             schema_encoding: str = "ros2msg") -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="xyc-tests")
        schema = writer.register_schema("std_msgs/msg/String", schema_encoding, b"string data")
        channel = writer.register_channel(topic, encoding, schema)
        writer.add_message(channel, 1, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00", 1)
        writer.finish()
    return path


def test_what_is_not_a_bag_of_this_project_is_one_line(tmp_path: Path) -> None:
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(BagError, match=r"empty\.mcap is empty \(0 bytes\): not a bag"):
        read_bag(empty)
    with pytest.raises(BagError, match=r"records /chatter, which no xy-contour run records"):
        recover(tiny_bag(tmp_path / "chatter.mcap", "/chatter"), tmp_path / "out")
    with pytest.raises(BagError, match=r"json\.mcap: no decoder for /xy/config"):
        read_bag(tiny_bag(tmp_path / "json.mcap", "/xy/config", "json", "jsonschema"))


@pytest.mark.parametrize("text, words", [
    (b"rosbag2_bagfile_information: [", "is not a rosbag2 metadata file"),
    (b"something_else: {}\n", "is not a rosbag2 metadata file"),
    (b"\xff\xfe\x00", "UTF-8"),
])
def test_a_metadata_file_that_is_not_one_is_one_line(tmp_path: Path, text: bytes,
                                                     words: str) -> None:
    (tmp_path / "metadata.yaml").write_bytes(text)
    with pytest.raises(BagError, match=words):
        mcap_file(tmp_path)


def test_a_folder_without_metadata_is_read_by_its_first_mcap_file(tmp_path: Path) -> None:
    (tmp_path / "b.mcap").write_bytes(b"")
    (tmp_path / "a.mcap").write_bytes(mcap_file(FIXTURE).read_bytes())
    assert mcap_file(tmp_path) == tmp_path / "a.mcap"
    assert read_bag(tmp_path).ending == "complete"


def test_a_chunk_the_walker_refuses_is_read_as_mcap_reads_it(tmp_path: Path) -> None:
    """A chunk with no CRC (0) whose first record's length has its high bytes set: the walker
    refuses it (a length of 4 GiB), and the chunk is read the way mcap's own chunk reader
    reads it (which parses a record by its fields): here every message, as in the intact
    bag."""
    data = bytearray(rewrite(FIXTURE, tmp_path / "b.mcap", chunk_size=16 * 1024).read_bytes())
    at = 8
    while data[at] != 0x06:  # the first Chunk record
        at += 9 + struct.unpack_from("<Q", data, at + 1)[0]
    struct.pack_into("<I", data, at + 9 + 24, 0)  # no CRC
    compression = struct.unpack_from("<I", data, at + 9 + 28)[0]
    records = at + 9 + 28 + 4 + compression + 8
    data[records + 5] = 0xFF  # the first record's length beyond 4 GiB
    assert walk(bytes(data[records:records + 64]))[0] == -1
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    recorded, whole = read_bag(bad), read_bag(mcap_file(FIXTURE))
    assert recorded.ending == "complete"
    assert recorded.log_times == whole.log_times


def test_the_scoring_made_ready_ahead_finds_everything_made(tmp_path: Path) -> None:
    """``prepare`` (what ``xyc graph`` runs while its nodes run) leaves the scoring of the
    run's bag nothing to load or build: no kernel made or typed anew, no path table. In a
    fresh interpreter, where nothing is loaded yet; the config read as the other readers
    read a bag (no numba)."""
    import subprocess
    import sys

    script = f"""
from xy_contour_control.core import contour
from xy_contour_control.tools.bag_reader import read_bag
from xy_contour_control.tools.rebuild import config_from_bag
from xy_contour_control.tools.scoring import prepare, score_bag
from xy_interfaces_py import kernels
prepare(config_from_bag(read_bag({str(FIXTURE)!r})))
made = {{k: len(d.overloads) for k, d in kernels._COMPILED.items()}}
tables = contour.path_table.cache_info().misses
assert score_bag({str(FIXTURE)!r}).result["status"] == "complete"
assert {{k: len(d.overloads) for k, d in kernels._COMPILED.items()}} == made, "kernels"
assert contour.path_table.cache_info().misses == tables == 1, "tables"
print(len(made))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) >= 4  # (the walker, the friction, the searches)
