"""``--lsl``, ``--lsl-listen`` and ``--lsl-wait`` for ``run``, ``dry-run`` and ``resume``: their
typed form (``LabOptions``; the command-line options are in orchestrator/commands/options.py),
the check that the extra is installed (before any port opens), and the context that opens the
streams around a run.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from orchestrator.core.exit_codes import ExitCode
from orchestrator.spec.lsl import with_command_line

Around = Callable[[Any], Any]
RESUME_WAIT_S = 15.0  # a LabRecorder that recorded the part before reconnects within seconds


@dataclass(frozen=True)
class LabOptions:
    """What the command line asks of the Lab Streaming Layer: ``--lsl``, ``--lsl-listen``
    (stream names), ``--lsl-wait`` (None: the protocol's), and the ports the streams name."""

    lsl: bool = False
    listen: tuple[str, ...] = ()
    wait_s: float | None = None
    hand: str | None = None
    sensors: str | None = None


def check_extra(options: LabOptions) -> None:
    """Exit 2 with the ``pip install`` to run when LSL is asked for on the command line and
    ``pylsl`` cannot load liblsl -- before the session folder or any port is opened."""
    if options.lsl or options.listen:
        _require()


def _require() -> Any:
    from orchestrator.lab.lsl import LslMissing, load_pylsl
    from orchestrator.run.launch import LaunchError

    try:
        return load_pylsl()
    except LslMissing as exc:
        raise LaunchError(f"not started: {exc}", ExitCode.BAD_INPUT) from None


@contextmanager
def lab_streams(options: LabOptions, prepared: Any, clock: Any, mode: str, *,
                outlet_factory: Callable[[Any], Any] | None = None) -> Iterator[Around | None]:
    """Open the LSL outlets and listeners the protocol and the options ask for (before the
    devices connect), yield the ``around`` hook that taps the run, and close them after.
    Yields None when LSL is off. ``outlet_factory`` replaces ``pylsl.StreamOutlet`` (the
    tests pass one whose push fails)."""
    from orchestrator.run.launch import LaunchError

    settings = with_command_line(getattr(prepared.protocol, "lsl", None) or _off(),
                                 lsl=options.lsl, listen=list(options.listen),
                                 wait_s=options.wait_s)
    if not settings.wanted:
        yield None
        return
    session = prepared.session
    try:
        pylsl = _require()
    except LaunchError as exc:  # the protocol asked for it: nothing moved, say why
        session.journal("lsl", "lsl_unavailable", error=str(exc))
        session.update_manifest(status="aborted", reason=str(exc))
        raise
    from orchestrator.lab.lsl_log import liblsl_stderr_to

    with liblsl_stderr_to(session.path):
        with _opened(pylsl, settings, options, prepared, clock, mode,
                     outlet_factory) as around:
            yield around


@contextmanager
def _opened(pylsl: Any, settings: Any, options: LabOptions, prepared: Any, clock: Any,
            mode: str, outlet_factory: Callable[[Any], Any] | None) -> Iterator[Around]:
    """The outlets and listeners of ``lab_streams``, open for the body."""
    from orchestrator.lab.lsl import LabStreams
    from orchestrator.lab.lsl_listen import MarkerListener, wait_connected
    from orchestrator.run.launch import LaunchError

    session = prepared.session
    streams = LabStreams(pylsl, session, prepared.protocol, clock, prefix=settings.prefix,
                         mode=mode, outlet_factory=outlet_factory,
                         ports=(options.hand, options.sensors))
    wait_s = settings.wait_for_consumers_s

    def report(event: str, details: dict[str, Any], panel: str) -> None:
        streams.inbox.append(("lsl", event, details))
        streams._warn(f"listen:{details['stream']}", panel)

    listeners = [MarkerListener(pylsl, name,
                                lambda m: streams.inbox.append(("lsl", "external_marker", m)),
                                streams.time.from_lsl, report,
                                not_found_after_s=wait_s if wait_s > 0 else None)
                 for name in settings.listen]
    try:
        if settings.listen:  # first: an inlet only gets what is pushed after it connects
            session.journal("lsl", "lsl_listening", streams=list(settings.listen),
                            lsl_offset_s=streams.time.offset,
                            virtual_clock=streams.time.virtual)
            for listener in listeners:
                listener.start()
        try:
            if settings.enabled:
                streams.open()
                streams.wait_for_consumers(wait_s, _tell)
            wait_connected(listeners, wait_s)
            for listener in listeners:
                if wait_s > 0 and not listener.connected.is_set():
                    _tell(f"no LSL stream called {listener.name!r} within {wait_s:g} s; "
                          "going on, still listening (check the name)")
        except KeyboardInterrupt:
            session.update_manifest(status="aborted",
                                    reason="interrupted while waiting for LSL inlets")
            raise LaunchError("not started: interrupted while waiting for LSL inlets",
                              ExitCode.INTERRUPTED) from None
        if settings.enabled:
            streams.start_markers()
        streams.write_inbox()  # what the listeners found (or not) during the wait
        yield streams.attach
    finally:
        for listener in listeners:
            listener.stop()
        if settings.enabled:
            streams.close()
        else:
            streams.write_inbox()


def resume_wait(options: LabOptions, session: Path) -> LabOptions:
    """On a resume without ``--lsl-wait``: when an inlet (LabRecorder) was on the streams of
    the part before, wait up to RESUME_WAIT_S for it to reconnect -- an inlet only gets what
    is pushed after it connects, and the resumed part's ``lsl_started`` comes first."""
    if options.wait_s is not None:
        return options
    try:
        lines = (Path(session) / "journal.jsonl").read_text().splitlines()
    except OSError:
        return options
    for text in reversed(lines):
        if '"lsl_started"' not in text:
            continue
        try:
            line = json.loads(text)
        except ValueError:
            continue
        if line.get("event") == "lsl_started":
            if any((line.get("consumers") or {}).values()):
                return replace(options, wait_s=RESUME_WAIT_S)
            return options
    return options


def compose(around: Around | None, lab: Around | None) -> Around | None:
    """One ``around`` factory entering ``around(orch)`` and then ``lab(orch)``."""
    if lab is None:
        return around

    @contextmanager
    def both(orch: Any) -> Iterator[None]:
        with ExitStack() as stack:
            if around is not None:
                stack.enter_context(around(orch))
            stack.enter_context(lab(orch))
            yield

    return both


def _off() -> Any:
    from orchestrator.spec.lsl import LslSettings

    return LslSettings()


def _tell(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
