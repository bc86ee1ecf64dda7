"""Serve a front end's channels over Zenoh, and a client for them.

:class:`ChannelServer` puts any *channel source* on the network, following
``docs/protocol.md``:

* ``rts/<ifo>/models/<model>/ch/get``, ``ch/put``, ``ch/list``: queryables
  for reading, writing (validated by the source; a refusal carries its
  reason) and listing channels;
* ``rts/<ifo>/models/<model>/rb``: the slow readbacks, published at 16 Hz
  (the EPICS rate);
* ``rts/<ifo>/models/<model>/ch/tp`` and ``tp/<CHANNEL>``: test-point
  streams, opened on request and closed when nobody subscribes any more;
  they drop blocks a slow client cannot take, so that it never stalls the
  cycle that publishes them;
* ``rts/<ifo>/models/<model>/alive``: the daemon's liveliness token.

A channel source is any object with

``get(name)``
    The value of a channel (number or string); ``KeyError`` if unknown.
``put(name, value)``
    Apply a setting, or raise ``KeyError`` (unknown), ``PermissionError``
    (read-only), ``TypeError`` or ``ValueError`` (wrong type, NaN, out of
    range) with the reason as message, changing nothing.
``channels(glob)``
    The channels whose names match a shell-style pattern, each a mapping or
    an object with ``name`` and optionally ``type``, ``rate``, ``readonly``,
    ``units`` and ``testpoint`` (true for per-cycle signals that can be
    streamed, as opposed to 16 Hz records).

and optionally ``readbacks()`` (a consistent ``{name: value}`` snapshot of
the records, used instead of one ``get`` per record) and ``gps_ns`` (the
GPS time of the data, stamped on the readbacks). Queries arrive on Zenoh's
threads: the source must accept calls from threads other than the
runner's (the runner applies settings between blocks). The runner feeds
the test-point streams with :meth:`ChannelServer.publish_testpoints`, for
the names in :attr:`ChannelServer.wanted_testpoints`.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from typing import Any, Iterable

import numpy as np
import zenoh

from drivers import wire
from drivers.zenoh_entities import request, stream_publisher, undeclare_all

#: How often the slow readbacks are published, Hz (EPICS).
READBACK_RATE = 16.0


def _field(info: Any, name: str, default=None):
    if isinstance(info, dict):
        return info.get(name, default)
    return getattr(info, name, default)


def channel_record(info: Any) -> dict[str, Any]:
    """The JSON form of a channel description (a mapping or an object)."""
    return {
        "name": _field(info, "name"),
        "type": _field(info, "type", "float64"),
        "rate": _field(info, "rate", READBACK_RATE),
        "readonly": bool(_field(info, "readonly", False)),
        "units": _field(info, "units", "") or "",
        "testpoint": bool(_field(info, "testpoint", False)),
    }


def _reason(exc: BaseException) -> str:
    if isinstance(exc, KeyError) and exc.args:
        return str(exc.args[0])
    return str(exc) or type(exc).__name__


def _json_value(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)  # JSON has no NaN or infinity; readers see "nan" / "inf"
    return value


class ChannelServer:
    """Serve a channel source over Zenoh.

    Parameters
    ----------
    source : object
        The channel source (see the module documentation).
    session : zenoh.Session
        An open session; the server does not close it.
    ifo : str
        Site prefix, e.g. ``"X1"``.
    model : str
        Model name, e.g. ``"x1isip1"``.
    readback_rate : float
        Readback publications per second from the server's own thread; 0
        leaves them to the owner (:meth:`publish_readback`).
    tp_check : float
        Seconds between checks that a streamed test point still has a
        subscriber (streams nobody listens to are closed).
    """

    def __init__(self, source, session: zenoh.Session, ifo: str, model: str, *,
                 readback_rate: float = READBACK_RATE, tp_check: float = 1.0):
        self.source, self.session, self.ifo, self.model = source, session, ifo, model
        self.readback_rate, self.tp_check = readback_rate, tp_check
        self._tp_pubs: dict[str, zenoh.Publisher] = {}
        self._tp_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.readbacks_published = 0
        key = lambda leaf: wire.model_key(ifo, model, leaf)  # noqa: E731
        self._rb_pub = session.declare_publisher(key("rb"))
        self._entities = [
            self._rb_pub,
            session.declare_queryable(key("ch/get"), self._on_get),
            session.declare_queryable(key("ch/put"), self._on_put),
            session.declare_queryable(key("ch/list"), self._on_list),
            session.declare_queryable(key("ch/tp"), self._on_tp),
            session.liveliness().declare_token(key("alive")),
        ]
        self._start(self._readback_loop, readback_rate > 0)
        self._start(self._tp_reaper, True)

    def _start(self, target, enabled: bool) -> None:
        if enabled:
            t = threading.Thread(target=target, daemon=True, name=f"{self.model}-{target.__name__}")
            t.start()
            self._threads.append(t)

    def close(self) -> None:
        """Stop publishing and undeclare everything (the session stays open)."""
        self._stop.set()
        for t in self._threads:
            t.join(5)
        with self._tp_lock:
            pubs, self._tp_pubs = list(self._tp_pubs.values()), {}
        undeclare_all(self._entities + pubs)
        self._entities.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ requests

    def _refuse(self, query: zenoh.Query, reason: str, channel: str | None = None) -> None:
        query.reply_err(wire.encode_json({"error": reason, "channel": channel}))

    def _on_get(self, query: zenoh.Query) -> None:
        req = request(query, "get request")
        if req is None:
            return
        names = req.get("names")
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            return self._refuse(query, "get request needs 'names': a list of channel names")
        values = {}
        for n in names:
            try:
                values[n] = _json_value(self.source.get(n))
            except Exception as exc:  # the source's refusal, whatever its type
                return self._refuse(query, _reason(exc), n)
        query.reply(query.key_expr, wire.encode_json({"values": values, "gps_ns": self._gps()}))

    def _on_put(self, query: zenoh.Query) -> None:
        req = request(query, "put request")
        if req is None:
            return
        name, value = req.get("name"), req.get("value")
        if not isinstance(name, str) or "value" not in req:
            return self._refuse(query, "put request needs 'name' (a channel) and 'value'")
        try:
            old = _json_value(self.source.get(name))
            self.source.put(name, value)
            new = _json_value(self.source.get(name))
        except Exception as exc:
            return self._refuse(query, _reason(exc), name)
        query.reply(query.key_expr, wire.encode_json({"name": name, "old": old, "value": new}))

    def _on_list(self, query: zenoh.Query) -> None:
        req = request(query, "list request")
        if req is None:
            return
        glob = req.get("glob", "*")
        if not isinstance(glob, str):
            return self._refuse(query, "list request 'glob' must be a string pattern")
        try:
            records = [channel_record(i) for i in self.source.channels(glob)]
        except Exception as exc:
            return self._refuse(query, _reason(exc))
        query.reply(query.key_expr, wire.encode_json({"channels": records}))

    def _on_tp(self, query: zenoh.Query) -> None:
        req = request(query, "test-point request")
        if req is None:
            return
        names = req.get("names")
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            return self._refuse(query, "test-point request needs 'names': a list of test points")
        streams = {}
        for n in names:
            try:
                found = [channel_record(i) for i in self.source.channels(n)]
            except Exception as exc:
                return self._refuse(query, _reason(exc), n)
            if not found:
                return self._refuse(query, f"no channel {n!r} in model {self.model}", n)
            if not found[0]["testpoint"]:
                return self._refuse(query, f"{n} is a {found[0]['rate']:g} Hz record, not a test "
                                    "point (read it with get, or watch the readbacks)", n)
            streams[n] = wire.model_key(self.ifo, self.model, f"tp/{n}")
        with self._tp_lock:
            for n, key in streams.items():
                if n not in self._tp_pubs:
                    self._tp_pubs[n] = stream_publisher(self.session, key)
        query.reply(query.key_expr, wire.encode_json({"streams": streams}))

    # ------------------------------------------------------------ publications

    def _gps(self):
        return getattr(self.source, "gps_ns", None)

    def readback_values(self) -> dict[str, Any]:
        """One snapshot of every record (not the test points), as JSON values."""
        return {k: _json_value(v) for k, v in self._snapshot().items()}

    def _snapshot(self) -> dict[str, Any]:
        if hasattr(self.source, "readbacks"):
            return self.source.readbacks()
        values = {}
        for info in self.source.channels("*"):
            rec = channel_record(info)
            if not rec["testpoint"]:
                values[rec["name"]] = self.source.get(rec["name"])
        return values

    def publish_readback(self) -> None:
        """Publish one readback message now.

        With ``readback_rate=0`` the owner calls this itself, e.g. between
        blocks at 16 Hz: a snapshot of a thousand records takes a millisecond
        or two of Python, which a readback thread would take from the runner
        thread at any moment (Python switches threads every 5 ms).
        """
        values = self._snapshot()
        try:
            # Finite numbers and strings, as nearly always: one pass of orjson. The
            # per-value conversion (NaN) costs far more, holding the GIL against the cycle.
            msg = wire.readback_message(self._gps(), values)
        except (TypeError, ValueError):
            msg = wire.readback_message(self._gps(), {k: _json_value(v) for k, v in values.items()})
        self._rb_pub.put(msg)
        self.readbacks_published += 1

    def _readback_loop(self) -> None:
        period = 1.0 / self.readback_rate
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set():
            try:
                self.publish_readback()
            except Exception:  # a failing source must not stop the readbacks for good
                pass
            k += 1
            self._stop.wait(max(0.0, t0 + k * period - time.monotonic()))

    def _tp_reaper(self) -> None:
        idle: dict[str, int] = {}
        while not self._stop.wait(self.tp_check):
            with self._tp_lock:
                for n, pub in list(self._tp_pubs.items()):
                    idle[n] = 0 if pub.matching_status.matching else idle.get(n, 0) + 1
                    if idle[n] >= 2:  # two checks in a row without a subscriber
                        pub.undeclare()
                        del self._tp_pubs[n]
                        idle.pop(n)

    @property
    def wanted_testpoints(self) -> frozenset[str]:
        """The test points somebody streams right now."""
        with self._tp_lock:
            return frozenset(self._tp_pubs)

    def publish_testpoints(self, cycle: int, gps_ns: int, rate: int,
                           data: dict[str, np.ndarray]) -> None:
        """Publish one block of samples for each wanted test point.

        Parameters
        ----------
        cycle : int
            Cycle count (at ``rate``) of the first sample.
        gps_ns : int
            GPS time of the first sample, ns.
        rate : int
            Sample rate of the test points, Hz (the model rate).
        data : dict of str to numpy.ndarray
            Samples per test point name; names nobody wants are ignored.
        """
        with self._tp_lock:
            pubs = [(self._tp_pubs[n], a) for n, a in data.items() if n in self._tp_pubs]
        for pub, samples in pubs:
            pub.put(wire.encode_block(wire.TESTPOINT, 0, rate, cycle, gps_ns,
                                      np.asarray(samples, np.float64)))


class ChannelRefused(Exception):
    """The daemon refused a request; the message is its reason."""

    def __init__(self, reason: str, channel: str | None = None):
        super().__init__(reason)
        self.reason, self.channel = reason, channel


class ChannelClient:
    """Read, write, list and stream a daemon's channels over Zenoh.

    Parameters
    ----------
    session : zenoh.Session
    ifo, model : str
        Which daemon.
    timeout : float
        Seconds to wait for a reply.
    """

    def __init__(self, session: zenoh.Session, ifo: str, model: str, *, timeout: float = 2.0):
        self.session, self.ifo, self.model, self.timeout = session, ifo, model, timeout

    def _ask(self, leaf: str, body: dict) -> dict:
        key = wire.model_key(self.ifo, self.model, leaf)
        replies = list(self.session.get(key, payload=wire.encode_json(body), timeout=self.timeout))
        if not replies:
            raise TimeoutError(f"no reply on {key} within {self.timeout:g} s: daemon {self.model} "
                               "absent, or this client is not permitted to ask")
        r = replies[0]
        if r.ok is None:
            try:
                err = wire.decode_refusal(r.err.payload.to_bytes(), key)
            except wire.ProtocolMismatch as exc:
                raise ChannelRefused(str(exc)) from None
            raise ChannelRefused(err.get("error", "refused"), err.get("channel"))
        return wire.decode_json(r.ok.payload.to_bytes(), f"reply from {key}")

    def get(self, *names: str) -> dict[str, Any]:
        """Values of one or more channels, ``{name: value}``."""
        return self._ask("ch/get", {"names": list(names)})["values"]

    def put(self, name: str, value: Any) -> tuple[Any, Any]:
        """Write a setting; return ``(old, new)``; raise :class:`ChannelRefused` with the reason."""
        r = self._ask("ch/put", {"name": name, "value": value})
        return r["old"], r["value"]

    def list(self, glob: str = "*") -> list[dict]:
        """Channel descriptions matching ``glob``."""
        return self._ask("ch/list", {"glob": glob})["channels"]

    def stream(self, names: Iterable[str]) -> "TestpointStream":
        """Open test-point streams; use the result as a context manager."""
        return TestpointStream(self, list(names))

    def readbacks(self) -> "ReadbackSubscription":
        """Subscribe to the 16 Hz readbacks; use the result as a context manager."""
        return ReadbackSubscription(self)


class TestpointStream:
    """Blocks of test-point samples as they arrive: ``get(timeout) -> (name, Block)``."""

    def __init__(self, client: ChannelClient, names: list[str]):
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        prefix = wire.model_key(client.ifo, client.model, "tp/")

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                blk = wire.decode_block(sample.payload.to_bytes(), wire.TESTPOINT)
            except Exception:
                return
            self._q.put((str(sample.key_expr)[len(prefix):], blk))

        # Subscribe first, then ask: the daemon keeps streams that have a subscriber.
        self._subs = [client.session.declare_subscriber(prefix + n, on_sample) for n in names]
        try:
            self.keys = client._ask("ch/tp", {"names": names})["streams"]
        except Exception:
            self.close()
            raise

    def get(self, timeout: float = 1.0):
        """The next ``(name, block)``; ``queue.Empty`` after ``timeout`` seconds."""
        return self._q.get(timeout=timeout)

    def close(self) -> None:
        """Stop streaming (the daemon notices and closes the stream)."""
        for s in self._subs:
            s.undeclare()
        self._subs = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ReadbackSubscription:
    """Readback publications as they arrive: ``get(timeout) -> {"gps_ns", "values"}``."""

    def __init__(self, client: ChannelClient):
        self._q: queue.SimpleQueue = queue.SimpleQueue()

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                self._q.put(wire.decode_json(sample.payload.to_bytes(), "readback"))
            except Exception:
                return

        self._sub = client.session.declare_subscriber(
            wire.model_key(client.ifo, client.model, "rb"), on_sample)

    def get(self, timeout: float = 1.0) -> dict:
        """The next readback message; ``queue.Empty`` after ``timeout`` seconds."""
        return self._q.get(timeout=timeout)

    def close(self) -> None:
        """Unsubscribe."""
        self._sub.undeclare()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
