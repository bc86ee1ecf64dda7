"""``rts sim WORLD.yaml``: serve the simulated GEMINI cards over Zenoh.

The daemon loads the world (ground motion, platforms, sensors, actuators,
analog chain), and serves each platform's ADC and DAC cards on
``rts/<ifo>/cards/<platform>/...`` (``docs/protocol.md``) until SIGINT or
SIGTERM, then prints what it counted. It is the one place where the command
line reaches ``sim_hw``: the front-end daemons see only the cards.
"""

from __future__ import annotations

import json
import signal
import sys
import threading

HELP = "serve the simulated cards of a world file over Zenoh (realtime or lockstep)"


def add_arguments(parser) -> None:
    """Options of ``rts sim``."""
    from drivers.zsession import add_arguments as zenoh_arguments
    from rts import sched

    parser.add_argument("world", metavar="WORLD.yaml", help="world description")
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                        help="realtime: paced by the wall clock; lockstep: wait for each DAC "
                             "answer (deterministic)")
    parser.add_argument("--block", type=int, required=True, metavar="N",
                        help="samples per block (2 at 2048 Hz, 16 at 16384 Hz, 64 at 65536 Hz "
                             "are realistic in realtime)")
    parser.add_argument("--rate", type=int, help="card rate, Hz (default: the world file's)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed of the world")
    parser.add_argument("--ifo", default="X1", help="site prefix in the key expressions")
    parser.add_argument("--platforms", help="comma-separated platforms to serve (default: all)")
    parser.add_argument("--blocks", type=int, help="stop after this many blocks")
    parser.add_argument("--start-gps", type=int, metavar="SECONDS",
                        help="GPS second of the first sample (default: now)")
    parser.add_argument("--timing", metavar="FILE.npz",
                        help="realtime: write each block's cycle, publication lateness and the "
                             "time each DAC answer took to this file at exit")
    sched.add_argument(parser)
    zenoh_arguments(parser)


def main(args) -> int:
    """Run the card host until interrupted; print its counters as one JSON line."""
    import zenoh

    from drivers.zsession import config_from_args
    from rts import sched
    from sim_hw.card_server import CardServer
    from sim_hw.world import World

    try:
        world = World.from_yaml(args.world, rate=args.rate, seed=args.seed)
    except (OSError, ValueError) as exc:
        print(f"rts sim: {exc}", file=sys.stderr)
        return 2
    platforms = args.platforms.split(",") if args.platforms else None
    start = None if args.start_gps is None else args.start_gps * int(world.rate)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if args.clock == "realtime":
        # the DAC answers are taken on Zenoh's callback thread while this one paces the
        # blocks: hand the GIL over within 0.2 ms rather than Python's default 5 ms
        sys.setswitchinterval(2e-4)
    with zenoh.open(config_from_args(args)) as session:
        try:
            server = CardServer(world, session, args.ifo, block=args.block, clock=args.clock,
                                platforms=platforms, start_cycle=start)
        except ValueError as exc:
            print(f"rts sim: {exc}", file=sys.stderr)
            return 2
        with server:
            world.warm_up(args.block)    # before the clock starts, and before SCHED_FIFO
            if args.rt_priority is not None:
                try:
                    sched.realtime(args.rt_priority)
                except (PermissionError, ValueError) as exc:
                    print(f"rts sim: {exc}", file=sys.stderr)
                    return 2
            print(f"rts sim: serving {', '.join(server.served)} at {server.rate} Hz, "
                  f"{args.block} samples a block, {args.clock} clock, on rts/{args.ifo}/cards/*",
                  file=sys.stderr, flush=True)
            stats = server.serve(blocks=args.blocks, stop=stop)
    summary = {
        "blocks": stats.blocks, "dac_applied": stats.dac_applied, "dac_missed": stats.dac_missed,
        "dac_bad_stamp": stats.dac_bad_stamp, "dac_malformed": stats.dac_malformed,
        "dac_version": stats.dac_version, "last_error": stats.last_error,
        **{f"lateness_{k}": _null_nan(v) for k, v in stats.lateness_percentiles().items()},
        "answer": {card: {k: _null_nan(v) for k, v in pc.items()}
                   for card, pc in stats.answer_percentiles().items()},
    }
    if args.timing and stats.cycles:
        stats.save_timing(args.timing)
    print(json.dumps(summary), flush=True)
    return 0


def _null_nan(v):
    """NaN (no realtime data) as JSON null."""
    return None if v != v else v
