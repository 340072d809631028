"""Reading ahead (io.prefetch): order, errors where they happened, and a reader that stops with its consumer."""

from __future__ import annotations

import threading
import time

import pytest

from rptrack.io.prefetch import prefetched


def test_items_come_in_order_and_all_of_them():
    assert list(prefetched(iter(range(1000)), depth=3)) == list(range(1000))
    assert list(prefetched([])) == []


def test_an_error_in_the_reader_comes_after_the_items_before_it():
    def items():
        yield from range(5)
        raise OSError("chunk 6 is corrupt")

    got = []
    with pytest.raises(OSError, match="chunk 6"):
        for item in prefetched(items()):
            got.append(item)
    assert got == [0, 1, 2, 3, 4]


def test_the_reader_stops_and_is_joined_when_the_consumer_stops():
    read = []

    def items():
        for k in range(10_000):
            read.append(k)
            yield k

    for item in prefetched(items(), depth=2):
        if item == 3:
            break
    before = threading.active_count()
    n = len(read)
    time.sleep(0.05)
    assert len(read) == n <= 3 + 2 + 2  # nothing read after the generator closed: at most a queue's worth ahead
    assert not any(t.name == "rptrack-reader" for t in threading.enumerate())
    assert threading.active_count() == before


def test_reading_in_line_gives_the_same_items_without_a_thread(monkeypatch):
    """RPTRACK_READ_AHEAD=0 (bench_recording's baseline) reads in the consumer's own thread."""

    readers = []

    def items():
        for i in range(50):
            readers.append(threading.current_thread())
            yield i

    monkeypatch.setenv("RPTRACK_READ_AHEAD", "0")
    assert list(prefetched(items())) == list(range(50))
    assert set(readers) == {threading.current_thread()}
    readers.clear()
    monkeypatch.setenv("RPTRACK_READ_AHEAD", "2")
    assert list(prefetched(items())) == list(range(50))
    assert threading.current_thread() not in readers
    monkeypatch.setenv("RPTRACK_READ_AHEAD", "many")
    with pytest.raises(ValueError, match="RPTRACK_READ_AHEAD"):
        list(prefetched(items()))
