"""``python -m sitl run``: the simulated drone (or a followed real one) plus the LoRa world."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time

log = logging.getLogger("sitl.run")

WIND_STREAM_KEY = 11
"""Spawn key of the gust process's random stream (apart from terrain, channel and link streams)."""
FENCE_MARGIN = 1.25
"""The vehicle's own geofence (GF_MAX_HOR_DIST) sits this far beyond the scenario's area radius."""
MAX_SPEED = 20.0
"""Hard limit of the speed factor K: MAVSDK's 50 ms wall-clock resends are then 1 s simulated apart, which
is COM_OF_LOSS_T (sitl/vehicle/README.md, "Speed factor K"); a larger K is refused."""
RELIABLE_SPEED = 16.0
"""The largest K that passed every measured run (sitl/vehicle/README.md); above it ``sitl run`` warns."""
LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="run the PX4-flavoured MAVLink vehicle and the LoRa gateway stream",
        description=("Simulate the drone: a MAVLink 2 vehicle that MAVSDK flies like PX4 SITL, the "
                     "person's beacon, the channel and the gateways' report frames on a pseudo-terminal. "
                     "Runs until SIGINT/SIGTERM, then exits 0 and flushes the record."),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scenario", required=True, help="built-in scenario name or a .toml path")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--link-seed", type=int, default=None,
                   help=("seed of the LoRa link's draws (fading, SNR estimate, losses) only; default the "
                         "scenario's seed. The terrain, the shadowing map and the person stay those of the "
                         "scenario, so flights with different link seeds are different searches of one world"))
    p.add_argument("--speed", type=float, default=1.0,
                   help=(f"simulated seconds per wall second, > 0 and at most {MAX_SPEED:g} (MAVSDK flies reliably "
                         f"up to {RELIABLE_SPEED:g}, a warning above; see sitl/vehicle/README.md)"))
    p.add_argument("--mavlink", default="udpout:127.0.0.1:14540",
                   help="companion link (MAVSDK connects with udpin://127.0.0.1:14540)")
    p.add_argument("--gcs", default="udpout:127.0.0.1:14550", help="ground-station link, or 'none'")
    p.add_argument("--allow-remote", action="store_true", help="allow MAVLink hosts other than loopback")
    p.add_argument("--lora-link", choices=["python", "simavr", "none"], default="python",
                   help="gateway implementation behind the pty: Python twins, firmware under simavr, or none")
    p.add_argument("--lora-mode", choices=["onboard", "ground"], default="onboard",
                   help="the stream of the FL gateway on the drone's UART, or of the GL gateway at the station")
    p.add_argument("--lora-pty-link", default=None, help=("create this symlink to the gateway pty (the companion's --lora default is "
                         "/tmp/lorasar-lora; without this option the pty's name is the system's, printed at start)"))
    p.add_argument("--lora-stream-record", default=None, help="also record the raw serial stream (for replay)")
    p.add_argument("--record", default=None, help="write one JSON line per slot (state and ground truth)")
    p.add_argument("--vehicle", choices=["sim", "external"], default="sim",
                   help="simulate the vehicle, or follow an external one (--follow)")
    p.add_argument("--follow", default=None, help="MAVLink URL of the external vehicle, e.g. udpin:127.0.0.1:14551")
    p.add_argument("--pilot-override-at-s", type=float, default=None,
                   help="simulated time (s) at which the pilot flips the RC switch to POSCTL")
    p.add_argument("--gps-failure-at-s", type=float, default=None, help="simulated time (s) at which GPS fails")
    p.add_argument("--wind-m-s", default="0,0", help="constant wind EAST,NORTH in m/s (costs battery)")
    p.add_argument("--gust-sigma-m-s", type=float, default=0.0,
                   help="gust strength in m/s, standard deviation per horizontal axis (pushes the vehicle)")
    p.add_argument("--log-level", default="WARNING", type=str.upper, choices=LOG_LEVELS,
                   help="logging level (%(choices)s; any case)")
    p.set_defaults(func=run)


class _Stopper:
    """SIGINT/SIGTERM: stop whatever runs now, or whatever starts later."""

    def __init__(self) -> None:
        self.requested = False
        self._stops = []

    def add(self, stop) -> None:
        self._stops.append(stop)
        if self.requested:
            stop()

    def on_signal(self, signum, _frame) -> None:
        log.info("signal %d: stopping", signum)
        self.requested = True
        for stop in self._stops:
            stop()


def _announce(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def _make_lora(args, scenario, immediate: bool):
    """The LoRa gateway stream (LoraSink on a pty), or None with ``--lora-link none``.

    ``simavr`` puts the real firmware (node, FL, GL under simavr) behind the same sink: the
    sink is built for the Python twins, then its link is swapped for a ``SimavrLink`` with the
    same channel, generator and options.
    """
    if args.lora_link == "none":
        return None
    from sitl.link.sink import LoraSink

    sink = LoraSink(scenario, kind="python", pty_link=args.lora_pty_link,
                    seed=scenario.seed if args.link_seed is None else args.link_seed,
                    mode=args.lora_mode, stream_record=args.lora_stream_record, immediate=immediate)
    if args.lora_link == "simavr":
        from sitl.link.simavr_bridge import SimavrLink, build_firmware

        try:
            build_firmware()
            twin = sink.link
            sink.link = SimavrLink(twin.channel, twin.rng, mode=twin.mode, station_channel=twin.station_channel,
                                   slot_s=twin.slot_s, utc_time_of_day_at_t0_s=twin.utc_t0_s, faults=twin.faults)
        except BaseException:
            sink.close()
            raise
        close_port = sink.close

        def close() -> None:
            sink.link.close()
            close_port()

        sink.close = close
    return sink


def run(args) -> int:
    logging.basicConfig(level=getattr(logging, str(args.log_level).upper()),
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    # handlers first: building the channel map takes seconds, and a signal then must not be lost
    stopper = _Stopper()
    signal.signal(signal.SIGINT, stopper.on_signal)
    signal.signal(signal.SIGTERM, stopper.on_signal)
    log.info("starting: scenario %s, signals handled", args.scenario)
    from sitl.vehicle.server import LinkError, normalise_url
    from sitl.vehicle.slots import GroundTruth, Recorder, SlotPipeline
    from sitl.world.scenario import SEED_MAX, ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario)
    except (ScenarioError, OSError) as exc:
        print(f"sitl run: {exc}", file=sys.stderr)
        return 2
    if args.seed is not None:
        try:
            scenario = scenario.with_seed(args.seed)
        except ScenarioError as exc:
            print(f"sitl run: --seed: {exc}", file=sys.stderr)
            return 2
    if args.link_seed is not None and not 0 <= args.link_seed <= SEED_MAX:
        print(f"sitl run: --link-seed {args.link_seed} is out of range [0, {SEED_MAX}]", file=sys.stderr)
        return 2
    if not 0 < args.speed <= MAX_SPEED:
        print(f"sitl run: --speed must be > 0 and at most {MAX_SPEED:g} (the hard limit, sitl/vehicle/README.md), "
              f"got {args.speed}", file=sys.stderr)
        return 2
    if args.speed > RELIABLE_SPEED:
        log.warning("--speed %g is above %g, the largest factor MAVSDK flies reliably (sitl/vehicle/README.md): "
                    "expect offboard losses", args.speed, RELIABLE_SPEED)
    try:
        companion_url = normalise_url(args.mavlink, args.allow_remote)
        gcs_url = None if args.gcs in (None, "", "none") else normalise_url(args.gcs, args.allow_remote)
        follow_url = normalise_url(args.follow, args.allow_remote) if args.follow else None
    except LinkError as exc:
        print(f"sitl run: {exc}", file=sys.stderr)
        return 2
    if args.vehicle == "external" and not follow_url:
        print("sitl run: --vehicle external needs --follow URL", file=sys.stderr)
        return 2

    sinks = [GroundTruth(scenario)] if args.record else []
    # the record first: a harness that sees LORA_PTY starts the companion, so no option may fail after it
    try:
        recorder = Recorder(args.record) if args.record else None
    except OSError as exc:
        print(f"sitl run: {exc}", file=sys.stderr)
        return 2
    try:
        lora = _make_lora(args, scenario, immediate=args.vehicle == "external")
    except Exception as exc:  # LinkConfigError, PtyError, SimavrError: name the option, exit 2
        if recorder is not None:
            recorder.close()
        print(f"sitl run: --lora-link {args.lora_link}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    if lora is not None:
        sinks.append(lora)
        _announce(f"LORA_PTY {lora.pty_path}")
    pipeline = SlotPipeline(sinks, recorder)
    if sinks and args.record:
        _ = sinks[0].channel  # build the channel map before announcing readiness

    if stopper.requested:
        pipeline.close()
        return 0
    try:
        if args.vehicle == "external":
            return _run_external(args, scenario, follow_url, pipeline, stopper)
        return _run_sim(args, scenario, companion_url, gcs_url, pipeline, stopper, lora)
    finally:
        pipeline.close()


def _run_sim(args, scenario, companion_url, gcs_url, pipeline, stopper, lora) -> int:
    import numpy as np

    from sitl.vehicle.autopilot import Autopilot
    from sitl.vehicle.params import ParamStore, default_params
    from sitl.vehicle.server import Link, LinkError, VehicleServer
    from sitl.vehicle.slots import VehicleSnapshot
    from sitl.vehicle.telemetry import Home, TelemetryBuilder

    params = ParamStore(default_params(scenario.altitude_m, scenario.speed_m_s,
                                       FENCE_MARGIN * scenario.area_radius_m))
    try:
        wind = [float(v) for v in args.wind_m_s.split(",")]
        if len(wind) != 2 or args.gust_sigma_m_s < 0:
            raise ValueError
    except ValueError:
        print(f"sitl run: --wind-m-s {args.wind_m_s!r} / --gust-sigma-m-s {args.gust_sigma_m_s}: expected "
              "EAST,NORTH and a sigma >= 0", file=sys.stderr)
        return 2
    ap = Autopilot(params, wind_en_m_s=wind, gust_sigma_m_s=args.gust_sigma_m_s,
                   rng=np.random.default_rng(np.random.SeedSequence([scenario.seed, WIND_STREAM_KEY])))
    # one clock start for the vehicle and the gateway's GPS (SPEC §5), taken after every channel
    # map is built (LoraSink's, GroundTruth's), so the build time cannot offset one from the other
    unix_start_s = time.time()
    tm = TelemetryBuilder(ap, Home(scenario.home_lat_deg, scenario.home_lon_deg), unix_start_s)
    if lora is not None:
        lora.set_gps_clock(unix_start_s)
    links = [Link("companion", companion_url)] + ([Link("gcs", gcs_url)] if gcs_url else [])

    def on_slot(slot: int) -> None:
        lat, lon, alt = tm.geodetic()
        pipeline.on_slot(VehicleSnapshot(
            slot=slot, t_s=round(ap.t_s, 6), pos_enu_m=tuple(float(v) for v in ap.pos_enu_m),
            vel_enu_m_s=tuple(float(v) for v in ap.vel_enu_m_s), lat_deg=lat, lon_deg=lon, alt_amsl_m=alt,
            mode=ap.mode.px4_name, armed=ap.armed, battery_fraction=ap.battery_fraction, gps_valid=ap.gps_ok))

    def on_step(t_s: float) -> None:
        # the gateway's bytes appear on the pty at their simulated emission times
        if lora is not None and lora.scheduler.pending:
            lora.pump(t_s)

    scheduled = []
    if args.pilot_override_at_s is not None:
        scheduled.append((args.pilot_override_at_s, ap.do_pilot_override))
    if args.gps_failure_at_s is not None:
        def gps_off() -> None:
            ap.gps_ok = False
            ap.events.append((4, "GPS failure (scheduled fault)"))
        scheduled.append((args.gps_failure_at_s, gps_off))
    server = VehicleServer(ap, tm, links, speed=args.speed, slot_s=scenario.slot_s, on_slot=on_slot,
                           scheduled=scheduled, on_step=on_step)
    stopper.add(server.stop)
    try:
        for link in links:
            link.open()
    except LinkError as exc:
        print(f"sitl run: {exc}", file=sys.stderr)
        return 2
    _announce(f"MAVLINK companion={companion_url} gcs={gcs_url or 'none'} speed={args.speed:g} "
              f"scenario={scenario.name}")
    server.run()
    return 0


def _run_external(args, scenario, follow_url, pipeline, stopper) -> int:
    from sitl.vehicle.follow import ExternalFollower
    from sitl.vehicle.server import LinkError

    follower = ExternalFollower(follow_url, scenario, pipeline)
    stopper.add(follower.stop)
    try:
        follower.open()
    except LinkError as exc:
        print(f"sitl run: {exc}", file=sys.stderr)
        return 2
    _announce(f"FOLLOW {follow_url} scenario={scenario.name}")
    follower.run()
    return 0
