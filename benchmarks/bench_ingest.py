"""Ingest benchmark: MAVLink decoded + applied to the state + recorded, against bare parsing.

1. ``ingest_rate``: the same pre-encoded stream (the simulator's message mix: pose, targets,
   actuator outputs, TILT/WRENCH arrays, 12 ESCs, battery, heartbeat; one message per UDP
   datagram as the endpoint sends them) through
     - baseline: pymavlink's bare ``parse_buffer`` (nothing else), and
     - the ground station's path: decode (the link's ``FrameDecoder``, which builds the same
     pymavlink message objects), ``VehicleStateTracker.apply``, ``FlightRecorder``
       writing raw + typed topics to a real MCAP file (zstd, 1 s chunk flushes).
   Target: pipeline rate >= 50 % of the bare parse rate.
2. ``ingest_loss``: a separate sender process streams 5,000 msg/s for a few seconds over
   loopback UDP to a ``MavlinkLink`` with the recorder attached and recording; every message
   sent must be received and recorded (target: 0 lost). Baseline: the send rate achieved.

Prints one JSON object per line.
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from voliro_core.mavlink.frames import enu_to_ned, quat_enu_flu_to_ned_frd
from voliro_core.model import VehicleModel
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.link import MavlinkLink
from voliro_gcs.link.decoder import FrameDecoder
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.state import VehicleStateTracker

mav: Any = DIALECT
RATE_MSGS_PER_S = 5000
LOSS_DURATION_S = 4.0


def sim_like_stream(seconds: float, rate_hz: float = 50.0) -> list[bytes]:
    """Encoded messages of the simulator's telemetry mix for ``seconds`` of flight."""
    enc = make_mav(None, 1, 1)
    out: list[bytes] = []
    n = int(seconds * rate_hz)
    for k in range(n):
        t_ms = int(k * 1000 / rate_hz)
        th = 0.2 * k / rate_hz  # a slow circle of 1 m radius, yawing with the path
        pos = enu_to_ned((math.cos(th), math.sin(th), 1.5))
        sp = enu_to_ned((math.cos(th + 0.02), math.sin(th + 0.02), 1.5 + 0.01 * math.sin(5 * th)))
        q = quat_enu_flu_to_ned_frd((math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)))
        tilt = [0.3 * math.sin(th + i) for i in range(6)]
        rpm = [int(5000 + 300 * math.sin(th + j)) for j in range(12)]
        msgs = [
            mav.MAVLink_attitude_quaternion_message(t_ms, *q, 0.01, 0.02, 0.2),
            mav.MAVLink_local_position_ned_message(t_ms, *pos, 0.1, 0.2, 0.0),
            mav.MAVLink_position_target_local_ned_message(
                t_ms, 1, 3072, *sp, 0, 0, 0, 0, 0, 0, 0, 0
            ),
            mav.MAVLink_attitude_target_message(t_ms, 64, list(q), 0, 0, 0.2, 0),
            mav.MAVLink_actuator_output_status_message(t_ms * 1000, 18, [0.3] * 12 + [0.0] * 20),
            mav.MAVLink_debug_float_array_message(
                t_ms * 1000, b"TILT", 1, tilt + tilt + [0.0] * 46
            ),
            mav.MAVLink_debug_float_array_message(
                t_ms * 1000, b"WRENCH", 2, [0.0, 0.0, -39.2, 0, 0, 0] * 2 + [0.0] * 46
            ),
        ]
        msgs += [
            mav.MAVLink_esc_status_message(b, t_ms * 1000, rpm[b : b + 4], [24.0] * 4, [1.5] * 4)
            for b in (0, 4, 8)
        ]
        if k % 10 == 0:
            msgs.append(
                mav.MAVLink_battery_status_message(
                    0, 0, 0, 2500, [24000] + [65535] * 9, 1800, -1, -1, 80
                )
            )
            msgs.append(mav.MAVLink_extended_sys_state_message(0, 2))
        if k % 50 == 0:
            msgs.append(mav.MAVLink_heartbeat_message(29, 12, 129, (4 << 16) | (3 << 24), 4, 3))
        out += [m.pack(enc) for m in msgs]
    return out


def _bare(stream: list[bytes]) -> tuple[int, float]:
    dec = make_mav(None, 255, 190)
    t0 = time.perf_counter()
    n = 0
    for data in stream:
        n += len(dec.parse_buffer(data) or ())
    return n, time.perf_counter() - t0


def _pipeline_decode(dec: Any) -> Any:
    # the link's UDP receive path decodes with FrameDecoder (pymavlink's fallback inside)
    return FrameDecoder(dec).decode


def _pipeline(
    stream: list[bytes], tracker: VehicleStateTracker, recorder: FlightRecorder
) -> tuple[int, float]:
    decode = _pipeline_decode(make_mav(None, 255, 190))
    monotonic_ns = time.monotonic_ns
    apply, record = tracker.apply, recorder.on_message
    t0 = time.perf_counter()
    n = 0
    for data in stream:
        for msg in decode(data):
            apply(msg)
            record(msg, monotonic_ns())
            n += 1
    return n, time.perf_counter() - t0


def bench_rate(model: VehicleModel, tmp: Path, rounds: int = 9) -> dict[str, Any]:
    """Bare parse and the full path alternate on 6 s slices of telemetry. The figure uses
    the best (fastest) round of each, as ``timeit`` does: on a shared machine the slowest
    rounds measure the neighbours, not the code. The median per-round ratio is printed too."""
    stream = sim_like_stream(6.0)
    catalog = FlightCatalog(f"sqlite:///{tmp / 'rate.sqlite'}")
    recorder = FlightRecorder(tmp / "rate", catalog, model, compute_summary=False)
    tracker = VehicleStateTracker(model)
    recorder.tracker = tracker
    recorder.start("bench")
    ratios, bare_rates, pipe_rates = [], [], []
    handled = 0
    for _ in range(rounds):
        n_bare, t_bare = _bare(stream)
        n_pipe, t_pipe = _pipeline(stream, tracker, recorder)
        handled += n_pipe
        bare_rates.append(n_bare / t_bare)
        pipe_rates.append(n_pipe / t_pipe)
        ratios.append(pipe_rates[-1] / bare_rates[-1])
    recorder.stop()
    catalog.close()
    ratio = max(pipe_rates) / max(bare_rates)
    return {
        "benchmark": "ingest_rate",
        "messages": handled,
        "pipeline_msgs_per_s": round(max(pipe_rates)),
        "baseline_bare_parse_msgs_per_s": round(max(bare_rates)),
        "ratio": round(ratio, 3),
        "ratio_median_of_rounds": round(statistics.median(ratios), 3),
        "target_ratio_min": 0.5,
        "pass": ratio >= 0.5,
    }


SENDER = textwrap.dedent(
    """
    import socket, sys, time
    port, rate, duration = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    sys.path.insert(0, {bench_dir!r})
    from bench_ingest import sim_like_stream
    stream = sim_like_stream(duration * rate / 540.0 + 1.0)
    n = int(rate * duration)
    stream = (stream * (n // len(stream) + 1))[:n]
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    batch = 25  # 25 messages every 5 ms = 5,000 msg/s
    period = batch / rate
    t0 = time.perf_counter()
    for i in range(0, n, batch):
        target = t0 + (i // batch) * period
        while time.perf_counter() < target:
            time.sleep(0.0005)
        for data in stream[i:i + batch]:
            s.sendto(data, ("127.0.0.1", port))
    elapsed = time.perf_counter() - t0
    print(n, elapsed, flush=True)
    """
)


async def bench_loss(model: VehicleModel, tmp: Path) -> dict[str, Any]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    catalog = FlightCatalog(f"sqlite:///{tmp / 'loss.sqlite'}")
    link = MavlinkLink(f"udpin://127.0.0.1:{port}", model, stream_rates_hz={})
    recorder = FlightRecorder(
        tmp / "loss", catalog, model, auto_record=False, compute_summary=False
    )
    recorder.attach(link)
    await link.start()
    flight_id = recorder.start("bench")
    before = link.messages_received
    code = SENDER.format(bench_dir=str(Path(__file__).resolve().parent))
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-c", code, str(port), str(RATE_MSGS_PER_S), str(LOSS_DURATION_S),
        stdout=subprocess.PIPE,
    )  # fmt: skip
    out, _ = await proc.communicate()
    sent, elapsed = out.split()
    sent_n, elapsed_s = int(sent), float(elapsed)
    deadline = time.monotonic() + 3.0
    while link.messages_received - before < sent_n and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
    received = link.messages_received - before
    recorder.stop()
    await link.stop()
    with open(recorder.path_of(flight_id), "rb") as f:
        summary = make_reader(f).get_summary()
    raw_id = next(c.id for c in summary.channels.values() if c.topic == "/mavlink/raw")
    recorded = summary.statistics.channel_message_counts.get(raw_id, 0)
    catalog.close()
    return {
        "benchmark": "ingest_loss",
        "target_rate_msgs_per_s": RATE_MSGS_PER_S,
        "baseline_send_rate_msgs_per_s": round(sent_n / elapsed_s),
        "duration_s": round(elapsed_s, 2),
        "sent": sent_n,
        "received": received,
        "recorded_raw": recorded,
        "lost": sent_n - received,
        "pass": received == sent_n and recorded >= sent_n,
    }


def main() -> int:
    model = VehicleModel.default()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        print(json.dumps(bench_rate(model, tmp)), flush=True)
        print(json.dumps(asyncio.run(bench_loss(model, tmp))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
