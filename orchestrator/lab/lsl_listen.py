"""``--lsl-listen NAME``: other LSL marker streams recorded into ``journal.jsonl``.

One thread per name resolves the stream (it may appear after the run starts), opens an inlet
and pulls. Each marker is handed to ``deliver`` -- which queues it for the loop's thread, the
journal's one writer -- with both clocks: the sender's time stamp, the same instant on this
host's LSL clock (``time_correction``), and on the session's clock.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

RESOLVE_S = 0.5  # one resolve attempt; repeated until the stream appears or the run ends
PULL_S = 0.2  # a pull waits at most this long, so a stop is noticed quickly
CORRECTION_EVERY = 50  # markers between two time_correction() refreshes


class MarkerListener:
    """Pulls the markers of the LSL stream called ``name`` until ``stop``."""

    def __init__(self, pylsl: Any, name: str, deliver: Callable[[dict[str, Any]], None],
                 to_session: Callable[[float], float],
                 on_error: Callable[[str, BaseException], None]) -> None:
        self.pylsl = pylsl
        self.name = name
        self.deliver = deliver
        self.to_session = to_session
        self.on_error = on_error
        self.received = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"lsl-listen-{name}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        try:
            inlet = self._resolve()
            if inlet is None:
                return
            info = inlet.info()
            source_id = info.source_id()
            correction = inlet.time_correction(timeout=2.0)
            while not self._stop.is_set():
                sample, ts = inlet.pull_sample(timeout=PULL_S)
                if sample is None:
                    continue
                self.received += 1
                if self.received % CORRECTION_EVERY == 0:
                    correction = inlet.time_correction(timeout=0.5)
                local = ts + correction
                self.deliver({"stream": self.name, "source_id": source_id,
                              "marker": sample[0] if len(sample) == 1 else list(sample),
                              "lsl_time": ts, "lsl_time_local": local,
                              "session_t": self.to_session(local)})
        except Exception as exc:  # noqa: BLE001 - liblsl or the network: report, go on
            self.on_error(self.name, exc)

    def _resolve(self) -> Any:
        p = self.pylsl
        while not self._stop.is_set():
            found = p.resolve_byprop("name", self.name, 1, RESOLVE_S)
            if found:
                inlet = p.StreamInlet(found[0], max_buflen=360, recover=True)
                inlet.open_stream(timeout=5.0)
                return inlet
        return None
