"""The device conformance kit: what a hand or force-sensor package runs in its own tests
(docs/devices.md, "The conformance kit")::

    from orchestrator.api.testing import ServedLimits, check_hand, check_sensor

    def test_my_hand_conforms():
        check_hand(MY_HAND, {"id": 1}, limits=ServedLimits(("--q-max", "12000"), 0, 12000))

Each check starts the device's own emulator: in process on a simulated world
(``Emulator.register`` / ``sim_url``) for the lifecycle, in a process of its own on a pty
(``Emulator.command``) for the rest, so the driver meets a real port. A failed check raises
``AssertionError`` naming the device, the check and what was expected; a check that passes
adds its measurements (seconds) to the returned figures. ``checks=`` runs some of them
(``HAND_CHECKS``, ``SENSOR_CHECKS``), e.g. one per parametrized test.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from hardware.clock import MonotonicClock
from orchestrator.api._kit_checks import (
    FUZZ_S,
    sensor_fuzz,
    sensor_lifecycle,
    sensor_lost,
    sensor_silence,
)
from orchestrator.api._kit_open import OPEN_BOUND_S, open_from_thread
from orchestrator.api._kit_ports import (
    HAND_MEMBERS,
    FuzzProxy,
    OwnProcessEmulator,
    SilentPort,
    bounded,
    expect,
    lacks,
    quiet,
    refused,
)
from orchestrator.api._kit_world import kit_world
from orchestrator.api.devices import (
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    Hand,
    HandKind,
    SensorKind,
    Settings,
)
from orchestrator.api.params import JSON, Param

__all__ = ["HAND_CHECKS", "OPEN_BOUND_S", "SENSOR_CHECKS", "ServedLimits", "check_hand",
           "check_sensor"]

HAND_CHECKS = ("lifecycle", "open_from_thread", "timeout", "lost", "limits", "fuzz")
SENSOR_CHECKS = ("lifecycle", "timeout", "lost", "fuzz")
HOST_MARGIN_S = 0.1  # scheduling on a busy host, on top of the device's own timeout


@dataclass(frozen=True)
class ServedLimits:
    """Limits the hand's own-process emulator serves when given ``options`` (e.g.
    ``("--q-max", "12000")``): the kit checks ``limits`` reports them after connect, and that
    they differ from what the emulator serves without the options."""

    options: tuple[str, ...]
    q_min: int
    q_max: int


@dataclass
class _Run:
    name: str
    settings: dict[str, JSON]
    options: tuple[str, ...]
    timeout_s: float
    connect_timeout_s: float
    seed: int
    figures: dict[str, float]

    def fail(self, check: str, message: str) -> AssertionError:
        return AssertionError(f"device '{self.name}', check {check}: {message}")


def check_hand(kind: HandKind, settings: Settings | None = None, *, limits: ServedLimits,
               emulator_options: Sequence[str] = (), timeout_s: float | None = None,
               connect_timeout_s: float = 5.0, checks: Sequence[str] | None = None,
               seed: int = 0) -> dict[str, float]:
    """Run the hand checks (all of ``HAND_CHECKS`` by default) against ``kind``'s emulator.

    ``settings`` are the driver settings (the kind's declared defaults fill the rest),
    ``emulator_options`` go to its own-process emulator every time, ``timeout_s`` is how long
    a request may wait on a silent port before DeviceTimeoutError (default: the settings'
    ``timeout_s`` times 1 + ``retries``, else 1 s), ``connect_timeout_s`` the same for
    ``connect()``; ``seed`` seeds the fuzzing. Returns the measured figures."""
    run = _start(kind.name, kind.settings, settings, emulator_options, timeout_s,
                 connect_timeout_s, seed)
    steps: dict[str, Callable[[], None]] = {
        "lifecycle": lambda: _hand_lifecycle(kind, run),
        "open_from_thread": lambda: _hand_open_from_thread(kind, run),
        "timeout": lambda: _hand_silence(kind, run),
        "lost": lambda: _hand_lost(kind, run),
        "limits": lambda: _hand_limits(kind, run, limits),
        "fuzz": lambda: _hand_fuzz(kind, run),
    }
    return _perform(run, steps, HAND_CHECKS, checks)


def check_sensor(kind: SensorKind, settings: Settings | None = None, *,
                 emulator_options: Sequence[str] = (), timeout_s: float = 0.5,
                 connect_timeout_s: float = 5.0, checks: Sequence[str] | None = None,
                 seed: int = 0) -> dict[str, float]:
    """Run the sensor checks (all of ``SENSOR_CHECKS`` by default) against ``kind``'s
    emulator; the arguments are :func:`check_hand`'s (``timeout_s``: how soon a vanished
    port raises DeviceLostError and silence shows in ``heartbeat_age``)."""
    run = _start(kind.name, kind.settings, settings, emulator_options, timeout_s,
                 connect_timeout_s, seed)
    steps: dict[str, Callable[[], None]] = {
        "lifecycle": lambda: sensor_lifecycle(kind, run.settings, run.figures, run.fail),
        "timeout": lambda: sensor_silence(kind, run.settings, run.options, run.timeout_s,
                                          run.connect_timeout_s, run.figures, run.fail),
        "lost": lambda: sensor_lost(kind, run.settings, run.options, run.timeout_s,
                                    run.figures, run.fail),
        "fuzz": lambda: sensor_fuzz(kind, run.settings, run.options, run.seed, run.figures,
                                    run.fail),
    }
    return _perform(run, steps, SENSOR_CHECKS, checks)


def _start(name: str, params: tuple[Param, ...], given: Settings | None,
           options: Sequence[str], timeout_s: float | None, connect_timeout_s: float,
           seed: int) -> _Run:
    settings: dict[str, JSON] = {p.name: p.default for p in params}
    settings.update(given or {})
    if timeout_s is None:
        per_try, retries = settings.get("timeout_s"), settings.get("retries", 0)
        timeout_s = (float(per_try) * (1 + int(retries))  # type: ignore[arg-type]
                     if isinstance(per_try, int | float) else 1.0)
    return _Run(name, settings, tuple(options), float(timeout_s), connect_timeout_s, seed, {})


def _perform(run: _Run, steps: Mapping[str, Callable[[], None]], known: tuple[str, ...],
             checks: Sequence[str] | None) -> dict[str, float]:
    chosen = tuple(checks) if checks is not None else known
    unknown = [c for c in chosen if c not in steps]
    if unknown:
        raise ValueError(f"unknown checks {unknown}; allowed: {', '.join(known)}")
    for check in chosen:
        t0 = time.perf_counter()
        steps[check]()
        run.figures[f"{check}_s"] = time.perf_counter() - t0
    return run.figures


def _hand_lifecycle(kind: HandKind, run: _Run) -> None:
    """created -> connect -> activate -> set_reference/read_state -> deactivate -> close, on
    the in-process emulator; each call out of that order refused with DeviceError."""
    kind.emulator.register()
    with kit_world() as w:
        hand = kind.open(kind.emulator.sim_url(w.name, run.settings), w.clock, run.settings)
        missing = lacks(hand, HAND_MEMBERS)
        if missing:
            raise run.fail("lifecycle", f"open() gave {hand!r}, not an orchestrator.api.Hand "
                           f"(it lacks {', '.join(missing)})")
        for what, call in (("limits before connect()", lambda: hand.limits),
                           ("activate() before connect()", hand.activate),
                           ("set_reference() before connect()", lambda: hand.set_reference(0)),
                           ("read_state() before connect()", hand.read_state)):
            refused(run.fail, "lifecycle", what, call, DeviceError)
        quiet(run.fail, "lifecycle", "open() before connect()", hand.open)
        hand.connect()
        try:
            lim = hand.limits
            if not lim.q_min < lim.q_max:
                raise run.fail("lifecycle", f"limits [{lim.q_min}, {lim.q_max}] are empty")
            hand.activate()
            start = hand.read_state().q_output
            target = lim.q_min + (lim.q_max - lim.q_min) * 2 // 5
            hand.set_reference(target)
            w.clock.advance(1.0)
            moved = hand.read_state()
            if abs(moved.q_output - target) >= max(abs(start - target), 1) * 0.5:
                raise run.fail("lifecycle", f"set_reference({target}) did not move the hand: "
                               f"q_output {start} -> {moved.q_output} after 1 s")
            hand.open()
            w.clock.advance(1.0)
            opened = hand.read_state().q_output
            if opened > lim.q_min + (lim.q_max - lim.q_min) * 0.05:
                raise run.fail("lifecycle", f"open() did not open the hand: q_output "
                               f"{moved.q_output} -> {opened} after 1 s (q_min {lim.q_min})")
            hand.deactivate()
            hand.read_state()  # still connected: it answers
        finally:
            hand.close()
        quiet(run.fail, "lifecycle", "close() a second time", hand.close)
        quiet(run.fail, "lifecycle", "open() after close()", hand.open)
        refused(run.fail, "lifecycle", "read_state() after close()", hand.read_state,
                DeviceError)
        refused(run.fail, "lifecycle", "set_reference() after close()",
                lambda: hand.set_reference(0), DeviceError)


def _connected_hand(kind: HandKind, run: _Run, path: str) -> Hand:
    hand = kind.open(path, MonotonicClock(), run.settings)
    out = bounded(hand.connect, run.connect_timeout_s + 1.0)
    if out.hung or out.error is not None:
        hand.close()
        raise run.fail("connect", f"connect() to its own emulator on {path} "
                       f"{'hung' if out.hung else f'raised {out.error!r}'}")
    hand.activate()
    return hand


def _hand_open_from_thread(kind: HandKind, run: _Run) -> None:
    emu = OwnProcessEmulator(kind.emulator.command, run.options)
    try:
        hand = _connected_hand(kind, run, emu.path)
        try:
            open_from_thread(hand, emu, run.figures, run.fail)
        finally:
            hand.close()
    finally:
        emu.kill()


def _hand_silence(kind: HandKind, run: _Run) -> None:
    """A port that never answers: connect() raises DeviceTimeoutError; an emulator that goes
    silent mid-run: read_state() raises DeviceTimeoutError within the device's timeout."""
    port = SilentPort()
    try:
        hand = kind.open(port.path, MonotonicClock(), run.settings)
        out = bounded(hand.connect, run.connect_timeout_s + 1.0)
        hand.close()
        expect(run.fail, "timeout", "connect() on a silent port", out, DeviceTimeoutError,
                run.connect_timeout_s)
        run.figures["silent_connect_s"] = out.seconds
    finally:
        port.close()
    emu = OwnProcessEmulator(kind.emulator.command, run.options)
    try:
        hand = _connected_hand(kind, run, emu.path)
        try:
            hand.read_state()
            emu.pause()
            out = bounded(hand.read_state, run.timeout_s + 1.0)
            expect(run.fail, "timeout", "read_state() on a silent port", out, DeviceTimeoutError,
                    run.timeout_s + HOST_MARGIN_S)
            run.figures["silent_read_s"] = out.seconds
            emu.resume()
            if not any(bounded(hand.read_state, 1.0).error is None for _ in range(3)):
                raise run.fail("timeout", "read_state() did not answer again after the port "
                               "came back (3 tries)")
        finally:
            hand.close()
    finally:
        emu.kill()


def _hand_lost(kind: HandKind, run: _Run) -> None:
    """The emulator's process killed mid-run: the next call raises DeviceLostError within
    the device's timeout; open() and close() then raise nothing but DeviceError."""
    emu = OwnProcessEmulator(kind.emulator.command, run.options)
    try:
        hand = _connected_hand(kind, run, emu.path)
        try:
            hand.read_state()
            emu.kill()
            out = bounded(hand.read_state, run.timeout_s + 1.0)
            expect(run.fail, "lost", "read_state() on a vanished port", out, DeviceLostError,
                    run.timeout_s + HOST_MARGIN_S)
            run.figures["lost_read_s"] = out.seconds
            after = bounded(hand.open, 1.0)
            if after.hung or (after.error is not None
                              and not isinstance(after.error, DeviceError)):
                raise run.fail("lost", f"open() on a vanished port {after.error!r}; allowed: "
                               "returns or DeviceError, at once")
        finally:
            quiet(run.fail, "lost", "close() on a vanished port", hand.close)
    finally:
        emu.kill()


def _hand_limits(kind: HandKind, run: _Run, served: ServedLimits) -> None:
    """``limits`` reports what the device serves, not a constant of the driver."""
    seen = []
    for options in (run.options, run.options + served.options):
        emu = OwnProcessEmulator(kind.emulator.command, options)
        try:
            hand = _connected_hand(kind, run, emu.path)
            lim = hand.limits
            seen.append((lim.q_min, lim.q_max))
            hand.close()
        finally:
            emu.kill()
    want = (served.q_min, served.q_max)
    if seen[1] != want:
        raise run.fail("limits", f"the emulator served {list(want)} ({' '.join(served.options)}"
                       f") but limits reported {list(seen[1])}; limits must be read from the "
                       "device at connect")
    if seen[0] == want:
        raise run.fail("limits", f"the emulator's default limits equal the served ones "
                       f"{list(want)}: choose ServedLimits that differ, or the check proves "
                       "nothing")


def _hand_fuzz(kind: HandKind, run: _Run) -> None:
    """Random and mutated bytes between the emulator and the driver: every call returns or
    raises a DeviceError, never another exception, never hangs; the hand answers again once
    the bytes are clean."""
    emu = OwnProcessEmulator(kind.emulator.command, run.options)
    proxy = FuzzProxy(emu.path, run.seed)
    try:
        hand = _connected_hand(kind, run, proxy.path)
        lim = hand.limits
        rng = proxy.rng
        errors = 0
        proxy.fuzzing.set()
        end = time.monotonic() + FUZZ_S
        bound = run.timeout_s + 1.0
        try:
            while time.monotonic() < end:
                q = rng.randint(lim.q_min, lim.q_max)
                for what, call in (("set_reference", lambda q=q: hand.set_reference(q)),
                                   ("read_state", hand.read_state)):
                    out = bounded(call, bound)
                    if out.hung:
                        raise run.fail("fuzz", f"{what}() hung ({bound:g} s) on fuzzed bytes "
                                       f"(seed {run.seed})")
                    if out.error is not None:
                        if not isinstance(out.error, DeviceError):
                            raise run.fail("fuzz", f"{what}() raised {out.error!r} on fuzzed "
                                           f"bytes (seed {run.seed}); allowed: DeviceError")
                        errors += 1
                        if isinstance(out.error, DeviceLostError):
                            bounded(hand.connect, run.connect_timeout_s)
            proxy.fuzzing.clear()
            time.sleep(0.05)
            if not any(bounded(hand.read_state, 1.0).error is None for _ in range(5)):
                raise run.fail("fuzz", "read_state() did not answer again once the bytes were "
                               f"clean (5 tries; seed {run.seed})")
        finally:
            proxy.fuzzing.clear()
            hand.close()
        run.figures.update(fuzz_mutated=float(proxy.stats.mutated),
                           fuzz_injected=float(proxy.stats.injected),
                           fuzz_device_errors=float(errors))
    finally:
        proxy.close()
        emu.kill()
