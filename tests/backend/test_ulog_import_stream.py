"""Streaming ULog import (voliro_gcs.imports.ulog_stream): the data section read in a bounded
window, its samples equal to pyulog's full parse, the window's size independent of the log's.

Memory is checked through the importer's own counter (``stats["peak_buffered"]``: the most
samples its reorder buffer held), not RSS. The MCAP content equal to the former whole-log
conversion was checked once by hand (docs/ground-station.md); here the decoded samples are
compared with pyulog's, which that conversion read.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from pyulog import ULog
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.imports import import_ulog, load_mapping
from voliro_gcs.imports.convert import plan
from voliro_gcs.imports.ulog import parse
from voliro_gcs.imports.ulog_stream import ReorderBuffer, read_samples

PX4_DIR = Path(__file__).resolve().parents[1] / "data" / "px4"
PX4_LOGS = [PX4_DIR / "sample_log_small.ulg", PX4_DIR / "sample_px4_events.ulg"]
MODEL = VehicleModel.default()


def _import(path: Path, data_dir: Path, **kwargs: Any) -> tuple[Any, dict[str, int]]:
    stats: dict[str, int] = {}
    catalog = FlightCatalog(f"sqlite:///{data_dir / 'catalog.sqlite'}", root=data_dir)
    try:
        summary = import_ulog(path, data_dir / "flights", catalog, MODEL,
                              report=compute_report, stats=stats, **kwargs)  # fmt: skip
    finally:
        catalog.close()
    return summary, stats


def _messages(mcap_path: Path) -> list[tuple[int, str, bytes]]:
    with open(mcap_path, "rb") as f:
        return [(m.log_time, c.topic, m.data) for _s, c, m in make_reader(f).iter_messages()]


@pytest.mark.parametrize("log", PX4_LOGS, ids=lambda p: p.stem)
def test_ulog_stream_samples_equal_pyulogs_full_parse(log: Path) -> None:
    """Every mapped field of every picked topic, sample for sample, in pyulog's values."""
    mapping = load_mapping()
    parsed = parse(log, mapping)
    p = plan(parsed.scan.datasets(), mapping)
    got: dict[int, list[tuple[Any, ...]]] = {}
    for _t, _seq, kind, values in read_samples(log, parsed.scan.data_offset, p.readers):
        got.setdefault(kind, []).append(values)
    full = ULog(str(log), mapping.topics(), disable_str_exceptions=True)
    sets = {(d.name, int(d.multi_id)): d for d in full.data_list}
    assert p.picked
    for quantity, picked in p.picked.items():
        data = sets[(picked.sub.name, picked.sub.multi_id)].data
        rows = got[picked.sub.msg_id]
        for field, i in zip(picked.source.fields, picked.index, strict=True):
            ours = np.array([r[i] for r in rows], dtype=np.float64)
            assert np.array_equal(ours, data[field].astype(np.float64), equal_nan=True), (
                quantity, field,
            )  # fmt: skip


def test_ulog_stream_window_never_exceeds_its_capacity(tmp_path: Path) -> None:
    """A window far smaller than the log: the buffer holds at most that many samples; the
    default window holds the log's lateness without dropping anything."""
    log = PX4_LOGS[1]  # PX4 SITL: samples up to 0.23 s behind the newest one in the file
    _, small = _import(log, tmp_path / "small", window_samples=16)
    assert 0 < small["peak_buffered"] <= 16
    _, default = _import(log, tmp_path / "default")
    assert default["late_dropped"] == 0 and default["lateness_us"] > 0
    assert default["peak_buffered"] < default["messages"] / 20  # a window, not the log


@pytest.mark.slow  # writes and imports a 1.5 MB and a 4.5 MB log
def test_ulog_stream_window_does_not_grow_with_the_log(tmp_path: Path) -> None:
    """The same log three times over (pyulog's writer, timestamps shifted): its window holds
    as many samples at most as the original's; the MCAP three times the messages."""
    src = ULog(str(PX4_LOGS[1]))
    once = tmp_path / "once.ulg"
    src.write_ulog(str(once))
    span = np.uint64(src.last_timestamp - src.start_timestamp + 1)
    for d in src.data_list:
        t = d.data["timestamp"]
        for name, values in list(d.data.items()):
            d.data[name] = np.tile(values, 3)
        shift = np.repeat(np.arange(3, dtype=np.uint64) * span, len(t))
        d.data["timestamp"] = np.tile(t, 3) + shift
    thrice = tmp_path / "thrice.ulg"
    src.write_ulog(str(thrice))
    s1, st1 = _import(once, tmp_path / "1")
    s3, st3 = _import(thrice, tmp_path / "3")
    assert st3["messages"] > 2.9 * st1["messages"]
    assert st3["peak_buffered"] <= st1["peak_buffered"]
    n1 = len(_messages(tmp_path / "1" / "flights" / f"{s1.id}.mcap"))
    n3 = len(_messages(tmp_path / "3" / "flights" / f"{s3.id}.mcap"))
    assert n3 == pytest.approx(3 * n1, rel=0.01)


def test_ulog_stream_reorder_buffer_sorts_within_its_window() -> None:
    rng = random.Random(3)
    times = [t * 1000 + rng.randrange(0, 5000) for t in range(2000)]  # up to 5 ms late
    buffer = ReorderBuffer(window_us=5000, capacity=1000)
    out = [item for seq, t in enumerate(times) for item in buffer.push((t, seq, 0, ()))]
    out += list(buffer.drain())
    assert [i[0] for i in out] == sorted(times) and buffer.late == 0
    assert buffer.peak <= 12  # samples within 5 ms of the newest, one per ms


def test_ulog_stream_reorder_buffer_counts_what_its_capacity_cannot_order() -> None:
    buffer = ReorderBuffer(window_us=10**9, capacity=3)
    pushed = [(t, seq, 0, ()) for seq, t in enumerate([10, 20, 30, 40, 5, 50])]
    out = [item for it in pushed for item in buffer.push(it)] + list(buffer.drain())
    assert buffer.peak <= 3 and buffer.late == 1  # t = 5 came after t = 10 was released
    assert [i[0] for i in out] == [10, 20, 30, 40, 50]
