"""``rts run MODEL.yaml``: the per-platform daemon.

Runs one model against its cards, serves its channels over Zenoh, records
its DAQ list, and shuts down cleanly on SIGINT or SIGTERM (recording
finished, settings saved, sessions closed). See :mod:`rts.daemon`.
"""

from __future__ import annotations

import logging
import signal
import sys

HELP = "run a model: the per-platform front-end daemon"


def add_arguments(parser) -> None:
    """Options of ``rts run``."""
    from drivers import zsession
    from rts import sched

    parser.add_argument("model", metavar="MODEL.yaml", help="the model file")
    parser.add_argument("--clock", choices=("adc", "timer", "free"), default="adc",
                        help="adc: the cards' ADC blocks clock the model (the IOP's way, "
                             "default); timer: the daemon's own wall-clock deadlines (a virtual "
                             "IOP); free: as fast as the cards deliver")
    parser.add_argument("--cards", choices=("zenoh", "loopback"), default="zenoh",
                        help="zenoh: the card host over Zenoh (sim_hw or a hardware bridge, "
                             "default); loopback: cards that return DAC channel k on ADC channel "
                             "k one block later (tests)")
    parser.add_argument("--replay", metavar="FILE.mcap",
                        help="run against a card recording (--record-adc) instead of cards: its ADC "
                             "sets as fast as the model takes them; the daemon stops after the last")
    parser.add_argument("--record-adc", metavar="FILE.mcap",
                        help="record every ADC set the model runs, as the wire carries it, for "
                             "--replay")
    parser.add_argument("--card-host", metavar="NAME",
                        help="card set to use over Zenoh (default: the model name)")
    parser.add_argument("--record", metavar="FILE|DIR",
                        help="record the DAQ list to this MCAP file, or to <model>_<gps>.mcap "
                             "in this directory")
    parser.add_argument("--settings", metavar="FILE",
                        help="settings snapshot restored at start and saved at shutdown "
                             "(default $RTS_STATE_DIR/<model>/<model>_safe.snap, RTS_STATE_DIR "
                             "defaulting to ~/.local/state/gemini-rts)")
    parser.add_argument("--no-restore", action="store_true",
                        help="start from the model's defaults, not the saved settings")
    parser.add_argument("--ipc-wait", type=float, metavar="SECONDS",
                        help="how long an IPC receiver waits for a missing sample (default 1 s "
                             "when the cards run in lockstep, else 0: late is lost, and counted)")
    parser.add_argument("--autosave", type=float, default=60.0, metavar="SECONDS",
                        help="save changed settings this often, so that a killed daemon restarts "
                             "with recent ones (default 60; 0: only at shutdown)")
    sched.add_argument(parser)
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    zsession.add_arguments(parser)


def main(args) -> int:
    """Configure, activate and run the daemon until SIGINT/SIGTERM."""
    import zenoh

    from drivers import zsession
    from rts.daemon import Daemon
    from rts.model import ModelError, load

    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, stream=sys.stderr,
                        format="%(asctime)s rts run: %(message)s")
    try:
        model = load(args.model)
        z = model.zenoh
        cfg = zsession.config_from_args(args, listen=z.listen, connect=z.connect, mode=z.mode,
                                        config_file=z.config)
        cards = "replay" if args.replay else args.cards
        daemon = Daemon(model, cfg, cards=cards, card_host=args.card_host,
                        clock=args.clock, record=args.record, settings_file=args.settings,
                        restore=not args.no_restore, ipc_wait=args.ipc_wait,
                        autosave=args.autosave, replay=args.replay, record_adc=args.record_adc,
                        rt_priority=args.rt_priority)
    except (ModelError, OSError, ValueError, zenoh.ZError) as exc:
        print(f"rts run: {exc}", file=sys.stderr)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: daemon.stop())
    try:
        daemon.configure()
        daemon.activate()
        m = daemon.model
        print(f"{m.name} active: channels {m.prefix}* and {m.fec_prefix}*, clock {args.clock}, "
              f"cards {cards}" + (f", recording {daemon.recording}" if daemon.recording
                                       else ""), flush=True)
        daemon.run()
    except Exception as exc:
        print(f"rts run: {daemon.model.name}: {exc}", file=sys.stderr)
        return 1
    finally:
        daemon.shutdown()
    return 0
