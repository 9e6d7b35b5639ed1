"""`voliro-sim run`: the simulated VoliroX with its PX4-like MAVLink endpoint.

Like PX4 SITL with several MAVLink instances: telemetry goes to QGroundControl on UDP 14550,
to the API link on 14540 (MAVSDK listens there with ``udpin://0.0.0.0:14540``) and to a second
ground-station link on 14560, where ``voliro-gcs serve`` listens by default, so both ground
stations watch one vehicle; every link replies to whoever talks to it. Ports: docs/simulator.md.
Every numba kernel the loop runs is compiled (or loaded from numba's cache) before the links
open (``flight.warmup``), so no compilation stalls the telemetry later.
Runs until SIGINT/SIGTERM (or ``--duration`` of simulated time) and exits cleanly, closing the
onboard log of a flight still in progress.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path
from types import FrameType

SIGNING_KEY_ENV = "VOLIRO_SIM_SIGNING_KEY"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    net = parser.add_argument_group("MAVLink links")
    net.add_argument(
        "--host",
        default="127.0.0.1",
        help="host the vehicle sends telemetry to (default 127.0.0.1)",
    )
    net.add_argument(
        "--gcs-port",
        type=int,
        default=14550,
        help="ground-station (QGroundControl) port the vehicle sends to (default 14550)",
    )
    net.add_argument(
        "--api-port",
        type=int,
        default=14540,
        help="API/MAVSDK port the vehicle sends to (default 14540; 0 = no fixed remote: "
        "telemetry only to whoever talks to the link's bind port)",
    )
    net.add_argument(
        "--gcs2-port",
        type=int,
        default=14560,
        help="second ground-station (voliro-gcs) port the vehicle sends to (default 14560; "
        "0 = no second ground-station link)",
    )
    net.add_argument(
        "--bind-host",
        default="127.0.0.1",
        help="local address the links bind (default 127.0.0.1; 0.0.0.0 serves a LAN)",
    )
    net.add_argument(
        "--gcs-bind-port",
        type=int,
        default=18570,
        help="local port of the GCS link (PX4 SITL: 18570; 0 = any free port)",
    )
    net.add_argument(
        "--api-bind-port",
        type=int,
        default=14580,
        help="local port of the API link (PX4 SITL: 14580; 0 = any free port)",
    )
    net.add_argument(
        "--gcs2-bind-port",
        type=int,
        default=18560,
        help="local port of the second GCS link (default 18560; 0 = any free port)",
    )
    net.add_argument(
        "--signing-key",
        default=os.environ.get(SIGNING_KEY_ENV),
        help="MAVLink 2 signing: 64 hex chars (the secret) or a passphrase (its SHA-256); "
        f"default ${SIGNING_KEY_ENV}, which keeps it out of the process list; unset = unsigned",
    )
    net.add_argument(
        "--home",
        type=float,
        nargs=3,
        metavar=("LAT_DEG", "LON_DEG", "ALT_M"),
        help="home and GNSS origin (GLOBAL_POSITION_INT, HOME_POSITION, GPS_RAW_INT); "
        "default PX4 SITL's 47.397742 8.545594 488.0",
    )
    sim = parser.add_argument_group("simulation")
    sim.add_argument("--config", type=Path, help="vehicle TOML (default: the VoliroX config)")
    sim.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per wall second (1 = real time; 0 = lockstep, as fast as possible)",
    )
    sim.add_argument("--seed", type=int, default=0, help="seed of the estimator noise and gusts")
    sim.add_argument(
        "--duration",
        type=float,
        help="stop after this much simulated time, s (default: until SIGINT/SIGTERM)",
    )
    sim.add_argument(
        "--wind", type=float, nargs=3, metavar=("E", "N", "U"), help="mean wind in world ENU, m/s"
    )
    sim.add_argument(
        "--external-force",
        type=float,
        nargs=3,
        metavar=("E", "N", "U"),
        help="constant external force on the vehicle, world ENU, N (a disturbance)",
    )
    sim.add_argument(
        "--external-torque",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="constant external torque, body FLU, N m (with or without --external-force)",
    )
    sim.add_argument("--gust-std", type=float, help="gust standard deviation per axis, m/s")
    sim.add_argument("--gust-tau", type=float, help="gust correlation time, s")
    sim.add_argument(
        "--coaxial-interference",
        action="store_true",
        help="lower rotors lose thrust in the upper rotors' wake",
    )
    sim.add_argument(
        "--airflow-interference",
        action="store_true",
        help="thrust loss between arms (the paper's cartwheel remark)",
    )
    sim.add_argument(
        "--fs-root",
        type=Path,
        help="the vehicle's file system, served over MAVLink FTP (PX4 paths under it: "
        "/fs/microsd/log, /etc/extras); default: a new voliro-sim-fs-* directory in the "
        "system temp dir for each run, kept after exit",
    )
    sim.add_argument(
        "--log-dir",
        type=Path,
        help="onboard ULog root (PX4 layout <YYYY-MM-DD>/<HH_MM_SS>.ulg), mounted at "
        "/fs/microsd/log (default: <fs-root>/fs/microsd/log)",
    )
    sim.add_argument("--no-logs", action="store_true", help="write no onboard logs")
    sim.add_argument(
        "--params",
        type=Path,
        metavar="FILE.params",
        help="start with the parameters of a QGroundControl .params file (e.g. a campaign "
        "tuning's best.params); a name or value the flight software refuses stops the start",
    )
    sim.add_argument("--allocator", default="paper", choices=("paper", "lookahead", "qp"),
                     help="control allocator at start (VX_ALLOC; changeable while disarmed "
                     "over PARAM_SET): the paper's (default), look-ahead or the constrained QP")


def _port(value: int, name: str, allow_zero: bool) -> str | None:
    lo = 0 if allow_zero else 1
    if not lo <= value <= 65535:
        return f"{name} must be in [{lo}, 65535], got {value}"
    return None


def run(args: argparse.Namespace) -> int:
    errors = [
        e
        for e in (
            _port(args.gcs_port, "--gcs-port", False),
            _port(args.api_port, "--api-port", True),
            _port(args.gcs2_port, "--gcs2-port", True),
            _port(args.gcs_bind_port, "--gcs-bind-port", True),
            _port(args.api_bind_port, "--api-bind-port", True),
            _port(args.gcs2_bind_port, "--gcs2-bind-port", True),
        )
        if e
    ]
    if not (math.isfinite(args.speed) and args.speed >= 0.0):
        errors.append(f"--speed must be >= 0, got {args.speed}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        errors.append(f"--duration must be > 0 s, got {args.duration}")
    if args.home is not None:
        lat, lon, alt = args.home
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and math.isfinite(alt)):
            errors.append(f"--home must be a latitude, longitude and altitude, got {args.home}")
    signing_key: bytes | None = None
    if args.signing_key is not None:
        from voliro_core.mavlink.signing import SigningKeyError, parse_signing_key

        try:
            signing_key = parse_signing_key(args.signing_key)
        except SigningKeyError as exc:
            errors.append(f"--signing-key: {exc}")
    if errors:
        for e in errors:
            print(f"voliro-sim run: {e}", file=sys.stderr)
        return 2

    from dataclasses import replace

    from voliro_core.model import ConfigError, VehicleModel

    from voliro_sim.flight import Simulator
    from voliro_sim.flight.allocator_choice import allocator_kind
    from voliro_sim.flight.params_file import ParamsFileError, apply_params_file
    from voliro_sim.flight.warmup import warm_up
    from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint, endpoint_runner
    from voliro_sim.mavlink.telemetry import Home
    from voliro_sim.physics import SimConfig
    from voliro_sim.physics.config import SimConfigError

    try:
        model = VehicleModel.from_file(args.config) if args.config else VehicleModel.default()
        sim_config = SimConfig(
            coaxial_interference=args.coaxial_interference,
            airflow_interference=args.airflow_interference,
        )
        if args.wind is not None:
            sim_config = replace(sim_config, wind_mean_m_s=tuple(args.wind))
        if args.gust_std is not None:
            sim_config = replace(sim_config, wind_gust_std_m_s=args.gust_std)
        if args.gust_tau is not None:
            sim_config = replace(sim_config, wind_gust_tau_s=args.gust_tau)
        sim_config = sim_config.validated()

        alloc_kind = allocator_kind(args.allocator)

        def make_sim() -> Simulator:
            made = Simulator(model, sim_config, seed=args.seed)
            refused = made.params.set("VX_ALLOC", alloc_kind)
            if refused is not None:
                raise ValueError(refused)
            if args.params is not None:
                apply_params_file(args.params, model, made.params)
            if args.external_force is not None or args.external_torque is not None:
                made.add_external_wrench(
                    args.external_force or (0.0, 0.0, 0.0),
                    args.external_torque or (0.0, 0.0, 0.0),
                )
            return made

        # Before the links open: a kernel compiled in the loop would stop the telemetry.
        warm = warm_up(make_sim)
        sim = make_sim()
    except (ConfigError, SimConfigError, ParamsFileError, OSError, ValueError) as exc:
        print(f"voliro-sim run: {exc}", file=sys.stderr)
        return 2

    fs_root = args.fs_root
    if fs_root is None:
        import tempfile

        fs_root = Path(tempfile.mkdtemp(prefix="voliro-sim-fs-"))
    config = EndpointConfig(
        host=args.host,
        gcs_port=args.gcs_port,
        api_port=args.api_port or None,
        bind_host=args.bind_host,
        gcs_bind_port=args.gcs_bind_port,
        api_bind_port=args.api_bind_port,
        gcs2_port=args.gcs2_port or None,
        gcs2_bind_port=args.gcs2_bind_port,
        fs_root=fs_root,
        log_dir=args.log_dir,
        onboard_logs=not args.no_logs,
        home=Home(*args.home) if args.home is not None else Home(),
        signing_key=signing_key,
    )
    endpoint = MavlinkEndpoint(sim, config)
    try:
        endpoint.start()
    except OSError as exc:
        print(f"voliro-sim run: cannot bind the MAVLink links: {exc}", file=sys.stderr)
        return 1
    runner = endpoint_runner(endpoint, args.speed if args.speed > 0 else None)

    def _stop(signum: int, _frame: FrameType | None) -> None:
        runner.stop()

    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    gh, gp = endpoint.gcs_address
    ah, ap = endpoint.api_address
    speed = "lockstep (as fast as possible)" if args.speed == 0 else f"{args.speed:g}x real time"
    print(f"voliro-sim: VoliroX (MAVLink system 1, component 1) at {speed}, seed {args.seed}")
    print(f"  {warm.describe()}, before the links opened")
    print(f"  GCS link: udp {gh}:{gp} -> {args.host}:{args.gcs_port}  (QGroundControl)")
    if args.api_port:
        print(
            f"  API link: udp {ah}:{ap} -> {args.host}:{args.api_port}  "
            f"(MAVSDK: udpin://0.0.0.0:{args.api_port})"
        )
    else:
        print(f"  API link: udp {ah}:{ap}, no fixed remote  (MAVSDK: udpout://{ah}:{ap})")
    if endpoint.gcs2_address is not None:
        g2h, g2p = endpoint.gcs2_address
        print(
            f"  GCS2 link: udp {g2h}:{g2p} -> {args.host}:{args.gcs2_port}  "
            f"(voliro-gcs --link udpin://127.0.0.1:{args.gcs2_port})"
        )
    print(f"  file system (MAVLink FTP): {fs_root.resolve()}")
    logs = endpoint.store.directory
    print(f"  onboard logs: {'off' if logs is None else logs.resolve()}")
    print("  Ctrl-C to stop", flush=True)
    try:
        runner.run(args.duration)
    finally:
        endpoint.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(f"voliro-sim: stopped at t = {sim.time_s:.3f} s", flush=True)
    return 0
