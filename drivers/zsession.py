"""Zenoh session configuration for every gemini-rts process.

All daemons and tools open their sessions through :func:`make_config`, so
that the house rules hold everywhere: peer mode (or router mode for a
machine that routes between hosts), multicast and gossip scouting off,
endpoints only where the user asks for them (``tcp/127.0.0.1`` by default),
a 1 s lease so that a hung peer is declared gone after one second,
timestamping on (every sample carries its sender's clock: the card host
times the runners' answers by it), and optionally user/password
authentication and an access-control list from a Zenoh configuration file.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import zenoh

#: Where a daemon listens when nothing else is given.
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: Transport lease in milliseconds: a SIGSTOPped peer is dropped after this.
LEASE_MS = 1000


def make_config(
    *,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    mode: str = "peer",
    config_file: str | Path | None = None,
    user: str | None = None,
    password: str | None = None,
    lease_ms: int = LEASE_MS,
) -> zenoh.Config:
    """Build a Zenoh configuration that follows the house rules.

    Parameters
    ----------
    listen, connect : sequence of str
        Endpoints such as ``"tcp/127.0.0.1:7447"``. When both are empty and
        the configuration file names none, the session listens on
        :data:`DEFAULT_ENDPOINT`.
    mode : {"peer", "router", "client"}
        ``"router"`` is for the one session per machine that forwards between
        hosts (see ``docs/deployment.md``).
    config_file : path, optional
        A Zenoh JSON5 configuration (for example with ``transport/auth`` and
        ``access_control``); the arguments above override what it says about
        mode, endpoints, scouting and lease.
    user, password : str, optional
        Credentials for user/password authentication; they override those of
        the configuration file.
    lease_ms : int
        Transport lease.

    Returns
    -------
    zenoh.Config
    """
    if mode not in ("peer", "router", "client"):
        raise ValueError(f"Zenoh mode {mode!r}: expected 'peer', 'router' or 'client'")
    if config_file is not None:
        path = Path(config_file)
        if not path.is_file():
            raise FileNotFoundError(f"Zenoh configuration file {path} not found")
        cfg = zenoh.Config.from_file(str(path))
    else:
        cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("scouting/delay", "0")
    cfg.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    cfg.insert_json5("timestamping/enabled", "true")
    # Reconnect to a restarted peer within a fraction of a second, not after 1-4 s.
    cfg.insert_json5("connect/retry", '{"period_init_ms": 100, "period_max_ms": 500, '
                                      '"period_increase_factor": 1.5}')
    file_listen = _endpoints(cfg, "listen/endpoints")
    file_connect = _endpoints(cfg, "connect/endpoints")
    if listen or connect:
        cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
        cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    elif not file_listen and not file_connect:
        cfg.insert_json5("listen/endpoints", json.dumps([DEFAULT_ENDPOINT]))
        cfg.insert_json5("connect/endpoints", "[]")
    if (user is None) != (password is None):
        raise ValueError("user/password authentication needs both a user and a password")
    if user is not None:
        cfg.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return cfg


def _endpoints(cfg: zenoh.Config, key: str) -> list[str]:
    """Endpoints a configuration file set at ``key`` (Zenoh's defaults do not count)."""
    value = json.loads(cfg.get_json(key))
    if value == json.loads(zenoh.Config().get_json(key)):
        return []
    if isinstance(value, dict):
        value = [e for eps in value.values() for e in (eps or [])]
    return list(value or [])


def open_session(**kwargs) -> zenoh.Session:
    """Open a session with :func:`make_config` (same keyword arguments).

    Use it as a context manager, ``with open_session(connect=[...]) as s:``,
    so that the session is always closed.
    """
    return zenoh.open(make_config(**kwargs))


def add_arguments(parser) -> None:
    """Add the Zenoh options every daemon and tool shares to an argparse parser."""
    g = parser.add_argument_group("Zenoh")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help=f"endpoint to listen on (repeatable; default {DEFAULT_ENDPOINT} "
                        "when neither --listen nor --connect is given)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint of a peer or router to connect to (repeatable)")
    g.add_argument("--zenoh-config", metavar="FILE",
                   help="Zenoh JSON5 configuration (authentication, access control)")
    g.add_argument("--zenoh-mode", choices=("peer", "router", "client"),
                   help="session mode (default peer)")
    g.add_argument("--user", help="user for Zenoh user/password authentication")
    g.add_argument("--password", help="password for Zenoh user/password authentication")


def config_from_args(args, *, listen: Sequence[str] = (), connect: Sequence[str] = (),
                     mode: str | None = None, config_file: str | Path | None = None) -> zenoh.Config:
    """Build the configuration from options added by :func:`add_arguments`.

    Parameters
    ----------
    args : argparse.Namespace
    listen, connect, mode, config_file
        What to use where the command line says nothing (a model file's
        ``zenoh`` key): the endpoints when neither ``--listen`` nor
        ``--connect`` is given, the mode without ``--zenoh-mode``, the file
        without ``--zenoh-config``.
    """
    given = bool(args.listen or args.connect)
    return make_config(
        listen=args.listen if given else listen, connect=args.connect if given else connect,
        mode=args.zenoh_mode or mode or "peer", config_file=args.zenoh_config or config_file,
        user=args.user, password=args.password,
    )


def run_router(argv: list[str] | None = None) -> int:
    """Run a bare Zenoh router until SIGINT/SIGTERM: ``python -m drivers.zsession``.

    It routes between the peers of several machines (``docs/deployment.md``);
    it takes the options of :func:`add_arguments`, in router mode.
    """
    import argparse
    import signal
    import threading

    parser = argparse.ArgumentParser(prog="python -m drivers.zsession",
                                     description="a Zenoh router for gemini-rts daemons")
    add_arguments(parser)
    args = parser.parse_args(argv)
    args.zenoh_mode = "router"
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with zenoh.open(config_from_args(args)) as session:
        print(f"router {session.zid()} listening on {args.listen or [DEFAULT_ENDPOINT]}", flush=True)
        stop.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(run_router())
