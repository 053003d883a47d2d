"""``--lsl-listen NAME``: other LSL marker streams recorded into ``journal.jsonl``.

One thread per name. A continuous resolver (liblsl keeps asking the network in the
background) finds the stream the moment it appears -- before or after the run starts -- and
the thread opens an inlet and pulls. Each marker is handed to ``deliver`` -- which queues it
for the loop's thread, the journal's one writer -- with both clocks: the sender's time stamp,
the same instant on this host's LSL clock (``time_correction``), and on the session's clock.

An inlet only receives what is pushed after it connects, so the run waits (``--lsl-wait``)
for the listeners as it waits for LabRecorder. A stream that breaks is reported
(``lsl_stream_lost``) and resolved again; one not found within the wait is reported
(``lsl_listen_not_found``), and still listened for.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

POLL_S = 0.01  # how often the resolver's results are looked at while the stream is missing
PULL_S = 0.2  # a pull waits at most this long, so a stop is noticed quickly
CORRECTION_EVERY = 50  # markers between two time_correction() refreshes
NOT_FOUND_GRACE_S = 2.0  # with no --lsl-wait: how long before a missing stream is reported
FORGET_S = 2.0  # the resolver forgets a stream that stopped answering for this long
RETRY_S = 1.0  # a listed stream whose inlet would not open is tried again after this long

Report = Callable[[str, dict[str, Any], str], None]  # event, journal details, panel line


class MarkerListener:
    """Pulls the markers of the LSL stream called ``name`` until ``stop``."""

    def __init__(self, pylsl: Any, name: str, deliver: Callable[[dict[str, Any]], None],
                 to_session: Callable[[float], float], report: Report, *,
                 not_found_after_s: float | None = None) -> None:
        self.pylsl = pylsl
        self.name = name
        self.deliver = deliver
        self.to_session = to_session
        self.report = report
        self.not_found_after_s = (NOT_FOUND_GRACE_S if not_found_after_s is None
                                  else max(not_found_after_s, 0.0))
        self.received = 0
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._started = 0.0
        self._thread = threading.Thread(target=self._run, name=f"lsl-listen-{name}", daemon=True)
        util = getattr(pylsl, "util", None)
        self._lost: type[BaseException] = getattr(pylsl, "LostError", None) or getattr(
            util, "LostError", RuntimeError)
        self._timeout: type[BaseException] = getattr(pylsl, "TimeoutError", None) or getattr(
            util, "TimeoutError", RuntimeError)

    def start(self) -> None:
        self._started = time.monotonic()
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        try:
            resolver = self.pylsl.ContinuousResolver(prop="name", value=self.name,
                                                     forget_after=FORGET_S)
            lost_at: float | None = None
            while not self._stop.is_set():
                inlet = self._resolve(resolver, lost_at)
                if inlet is None:
                    return
                self._pull(inlet)
                if self._stop.is_set():
                    return
                lost_at = time.monotonic()
                self.connected.clear()
                self.report("lsl_stream_lost",
                            {"stream": self.name, "received": self.received,
                             "effect": "its markers are missing until it comes back; the run "
                                       "goes on"},
                            f"LSL {self.name}: stream lost; listening for it again")
        except Exception as exc:  # noqa: BLE001 - liblsl or the network: report, go on
            self.report("lsl_failed",
                        {"stream": self.name, "error": f"{type(exc).__name__}: {exc}",
                         "effect": "no more markers from it; the run goes on"},
                        f"LSL {self.name} stopped: {type(exc).__name__}: {exc}")

    def _resolve(self, resolver: Any, lost_at: float | None) -> Any:
        """An open inlet on the stream, or None when stopped first. Reports a stream not
        found within the wait once, and a lost one that came back."""
        warned = False
        failed: dict[str, float] = {}  # uid -> when its inlet would not open (gone, listed)
        while not self._stop.is_set():
            found = resolver.results()
            now = time.monotonic()
            failed = {uid: at for uid, at in failed.items()
                      if uid in {info.uid() for info in found} and now - at < RETRY_S}
            live = [info for info in found if info.uid() not in failed]
            inlet = self._open(live[0]) if live else None
            if live and inlet is None:
                failed[live[0].uid()] = now
            if inlet is not None:
                self.connected.set()
                if lost_at is not None:
                    self.report("lsl_stream_back",
                                {"stream": self.name, "source_id": live[0].source_id(),
                                 "gone_s": round(time.monotonic() - lost_at, 3)},
                                f"LSL {self.name}: back (was lost)")
                elif warned:
                    self.report("lsl_listen_found",
                                {"stream": self.name, "source_id": live[0].source_id(),
                                 "after_s": round(time.monotonic() - self._started, 3)},
                                f"LSL {self.name}: found late; earlier markers are missing")
                return inlet
            if (not warned and lost_at is None
                    and time.monotonic() - self._started >= self.not_found_after_s):
                warned = True
                self.report("lsl_listen_not_found",
                            {"stream": self.name, "waited_s": self.not_found_after_s,
                             "effect": "still listening; its markers before it appears are "
                                       "not recorded (check the name)"},
                            f"LSL: no stream called {self.name!r} found; check the name")
            self._stop.wait(POLL_S)
        return None

    def _open(self, info: Any) -> Any:
        """An open inlet on ``info``'s stream, or None when it cannot be opened: after a
        break the resolver still lists the stream that went away until it forgets it
        (FORGET_S), and a restarted source is a new stream beside it."""
        inlet = self.pylsl.StreamInlet(info, max_buflen=360, recover=False)
        try:
            inlet.open_stream(timeout=5.0)
        except (self._lost, self._timeout):
            inlet.close_stream()
            return None
        return inlet

    def _pull(self, inlet: Any) -> None:
        """Pull until stopped or the stream is lost (returns in both cases)."""
        source_id = inlet.info().source_id()
        try:
            correction = inlet.time_correction(timeout=2.0)
        except self._lost:
            return
        while not self._stop.is_set():
            try:
                sample, ts = inlet.pull_sample(timeout=PULL_S)
                if sample is not None and self.received % CORRECTION_EVERY == CORRECTION_EVERY - 1:
                    correction = inlet.time_correction(timeout=0.5)
            except self._lost:
                return
            if sample is None:
                continue
            self.received += 1
            local = ts + correction
            self.deliver({"stream": self.name, "source_id": source_id,
                          "marker": sample[0] if len(sample) == 1 else list(sample),
                          "lsl_time": ts, "lsl_time_local": local,
                          "session_t": self.to_session(local)})


def wait_connected(listeners: Iterable[MarkerListener], seconds: float) -> None:
    """Before the run: wait up to ``seconds`` (wall time) for every listener's inlet."""
    deadline = time.monotonic() + seconds
    for listener in listeners:
        listener.connected.wait(max(0.0, deadline - time.monotonic()))
