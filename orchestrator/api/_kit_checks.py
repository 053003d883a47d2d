"""The conformance kit's force-sensor checks (orchestrator.api.testing: ``check_sensor``)."""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable

from hardware.clock import MonotonicClock
from orchestrator.api._kit_ports import (
    SENSOR_MEMBERS,
    Fail,
    FuzzProxy,
    FuzzStats,
    OwnProcessEmulator,
    SilentPort,
    bounded,
    expect,
    fuzz_script,
    lacks,
    quiet,
)
from orchestrator.api._kit_world import kit_world, squeeze
from orchestrator.api.devices import (
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    ForceSensor,
    SensorKind,
    SensorSample,
)
from orchestrator.api.params import JSON

Figures = dict[str, float]
FUZZ_S = 0.6
TEMPLATE_S = 0.3  # the device's clean bytes a sensor's fuzz script is made from
MODEL_TOLERANCE_N = 0.5  # the model's F_h against the world's true force: this or ...
MODEL_TOLERANCE = 0.2  # ... this share of it, whichever is larger


def sensor_lifecycle(kind: SensorKind, settings: dict[str, JSON], figures: Figures,
                     fail: Fail) -> None:
    """created -> connect -> samples stamped with the device's time -> close, on the
    in-process emulator; the model turns the samples into the world's force and contact."""
    kind.emulator.register()
    channels = kind.channels(settings)
    with kit_world(channels if kind.reports == "counts" else 3) as w:
        board = kind.open(kind.emulator.sim_url(w.name, settings), w.clock, settings)
        missing = lacks(board, SENSOR_MEMBERS)
        if missing:
            raise fail("lifecycle", f"open() gave {board!r}, not an orchestrator.api.ForceSensor "
                       f"(it lacks {', '.join(missing)})")
        early = quiet(fail, "lifecycle", "latest() before connect()", board.latest, DeviceError)
        if early is not None:
            raise fail("lifecycle", f"latest() before connect() gave {early!r}; allowed: None")
        age = quiet(fail, "lifecycle", "heartbeat_age() before connect()", board.heartbeat_age)
        if age != math.inf:
            raise fail("lifecycle", f"heartbeat_age() before the first frame is {age!r}; "
                       "allowed: inf")
        quiet(fail, "lifecycle", "poll() before connect()", board.poll, DeviceError)
        board.connect()
        try:
            samples = _collect(board, w.clock.advance, 0.5)
            _check_stamps(fail, samples, channels)
            model = kind.model({p.name: p.default for p in kind.model_params}, 0.1)
            worst = 0.0
            for s in samples[len(samples) // 2:]:
                reading = model.evaluate(s.raw)
                true = squeeze(s.t_sample)  # the grip alone: the robot hand stays open
                off = abs(float(reading.F_h) - true)
                worst = max(worst, off)
                if off > max(MODEL_TOLERANCE_N, MODEL_TOLERANCE * true) or not reading.contact:
                    raise fail("lifecycle", f"the model read F_h {reading.F_h:.3f} N (contact "
                               f"{reading.contact}) from {s.raw} where the world pressed "
                               f"{true:.3f} N; allowed: within {MODEL_TOLERANCE_N:g} N or "
                               f"{MODEL_TOLERANCE:.0%}, with contact")
            figures["model_worst_n"] = worst
            age = board.heartbeat_age()
            if not age < 0.1:
                raise fail("lifecycle", f"heartbeat_age() {age!r} s while frames arrive")
            board.stats  # noqa: B018 - it must answer
        finally:
            board.close()
        quiet(fail, "lifecycle", "close() a second time", board.close)
        quiet(fail, "lifecycle", "poll() after close()", board.poll, DeviceError)


def _collect(board: ForceSensor, wait: Callable[[float], None], seconds: float,
             step_s: float = 0.01) -> list[SensorSample]:
    """The distinct samples ``latest()`` shows over ``seconds``, polling every ``step_s``."""
    out: list[SensorSample] = []
    for _ in range(int(seconds / step_s)):
        wait(step_s)
        board.poll()
        s = board.latest()
        if s is not None and (not out or s.seq != out[-1].seq):
            out.append(s)
    return out


def _check_stamps(fail: Fail, samples: list[SensorSample], channels: int) -> None:
    if len(samples) < 5:
        raise fail("lifecycle", f"{len(samples)} samples in 0.5 s; allowed: at least 5")
    for a, b in zip(samples, samples[1:], strict=False):
        if not (b.seq != a.seq and b.board_time_us > a.board_time_us):
            raise fail("lifecycle", f"samples {a.seq} -> {b.seq} are not stamped with a rising "
                       f"device time ({a.board_time_us} -> {b.board_time_us} us)")
    if any(len(s.raw) < channels for s in samples):
        raise fail("lifecycle", f"a sample has fewer than the {channels} channels channels() "
                   "promises")


def _streaming(kind: SensorKind, settings: dict[str, JSON], path: str, fail: Fail,
               connect_timeout_s: float) -> ForceSensor:
    board = kind.open(path, MonotonicClock(), settings)
    out = bounded(board.connect, connect_timeout_s + 1.0)
    if out.hung or out.error is not None:
        board.close()
        raise fail("connect", f"connect() to its own emulator on {path} "
                   f"{'hung' if out.hung else f'raised {out.error!r}'}")
    if _fresh(board, None, 1.0) is None:
        board.close()
        raise fail("connect", "no sample within 1 s of connect()")
    return board


def _fresh(board: ForceSensor, after: int | None, seconds: float) -> SensorSample | None:
    """A sample other than seq ``after`` within ``seconds`` (wall time), or None."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            board.poll()
        except DeviceError:
            pass
        s = board.latest()
        if s is not None and s.seq != after:
            return s
        time.sleep(0.005)
    return None


def sensor_silence(kind: SensorKind, settings: dict[str, JSON], options: tuple[str, ...],
                   timeout_s: float, connect_timeout_s: float, figures: Figures,
                   fail: Fail) -> None:
    """A port that never answers: connect() raises DeviceTimeoutError; a board that goes
    silent mid-run shows it in heartbeat_age(), and streams again when it comes back."""
    port = SilentPort()
    try:
        board = kind.open(port.path, MonotonicClock(), settings)
        out = bounded(board.connect, connect_timeout_s + 1.0)
        board.close()
        expect(fail, "timeout", "connect() on a silent port", out, DeviceTimeoutError,
               connect_timeout_s)
        figures["silent_connect_s"] = out.seconds
    finally:
        port.close()
    emu = OwnProcessEmulator(kind.emulator.command, options)
    try:
        board = _streaming(kind, settings, emu.path, fail, connect_timeout_s)
        try:
            emu.pause()
            end = time.monotonic() + timeout_s
            while time.monotonic() < end:
                quiet(fail, "timeout", "poll() on a silent port", board.poll, DeviceError)
                time.sleep(0.01)
            age = board.heartbeat_age()
            if not age >= 0.8 * timeout_s:
                raise fail("timeout", f"heartbeat_age() is {age:.3f} s after {timeout_s:g} s "
                           "of silence; allowed: the time since the last good frame")
            figures["silent_heartbeat_age_s"] = age
            last = board.latest()
            emu.resume()
            if _fresh(board, last.seq if last else None, 1.0) is None:
                raise fail("timeout", "no new sample within 1 s after the port came back")
        finally:
            board.close()
    finally:
        emu.kill()


def sensor_lost(kind: SensorKind, settings: dict[str, JSON], options: tuple[str, ...],
                timeout_s: float, figures: Figures, fail: Fail) -> None:
    """The emulator's process killed mid-run: poll() raises DeviceLostError within
    ``timeout_s``; close() then raises nothing."""
    emu = OwnProcessEmulator(kind.emulator.command, options)
    try:
        board = _streaming(kind, settings, emu.path, fail, 5.0)
        try:
            emu.kill()

            def until_lost() -> None:
                while True:  # bounded() stops waiting; the device must raise on its own
                    board.poll()
                    time.sleep(0.005)

            out = bounded(until_lost, timeout_s + 1.0)
            expect(fail, "lost", "poll() on a vanished port", out, DeviceLostError, timeout_s)
            figures["lost_poll_s"] = out.seconds
        finally:
            quiet(fail, "lost", "close() on a vanished port", board.close)
    finally:
        emu.kill()


def sensor_fuzz(kind: SensorKind, settings: dict[str, JSON], options: tuple[str, ...],
                seed: int, figures: Figures, fail: Fail) -> None:
    """Random and mutated bytes between the emulator and the driver: poll/latest/heartbeat
    raise at most DeviceError, never hang; the board streams again once the bytes are clean.
    The fuzzed bytes are a script made from ``seed`` and the device's first clean bytes
    (``fuzz_script``), written in a fixed order; a failure names the seed and their hash."""
    emu = OwnProcessEmulator(kind.emulator.command, options)
    proxy = FuzzProxy(emu.path, seed)
    try:
        board = _streaming(kind, settings, proxy.path, fail, 5.0)
        errors = [0]
        try:
            proxy.capturing.set()  # the device's own clean frames, the script's material
            time.sleep(TEMPLATE_S)
            proxy.capturing.clear()
            stats = FuzzStats()
            script = fuzz_script(seed, bytes(proxy.captured), stats=stats)
            digest = hashlib.sha256(b"".join(script)).hexdigest()[:12]
            said = f"seed {seed}, fuzzed bytes sha256 {digest}"
            proxy.play(script)

            def fuzzed() -> None:
                while not proxy.played.is_set():
                    try:
                        board.poll()
                        board.latest()
                        board.heartbeat_age()
                        board.stats  # noqa: B018 - it must answer
                    except DeviceLostError:
                        errors[0] += 1
                        board.connect()
                    except DeviceError:
                        errors[0] += 1
                    time.sleep(0.002)
                board.poll()  # the last scripted bytes, before the clean ones

            out = bounded(fuzzed, FUZZ_S + 10.0)
            if out.hung:
                raise fail("fuzz", f"poll()/latest() hung on fuzzed bytes ({said})")
            if out.error is not None:
                raise fail("fuzz", f"raised {out.error!r} on fuzzed bytes ({said}); "
                           "allowed: DeviceError, or frames counted as corrupt")
            time.sleep(0.05)
            last = board.latest()
            if _fresh(board, last.seq if last else None, 1.0) is None:
                raise fail("fuzz", f"no new sample within 1 s once the bytes were clean "
                           f"({said})")
            proxy.stats = stats
            figures.update(fuzz_mutated=float(proxy.stats.mutated),
                           fuzz_injected=float(proxy.stats.injected),
                           fuzz_corrupt=float(board.stats.corrupt),
                           fuzz_device_errors=float(errors[0]))
        finally:
            proxy.fuzzing.clear()
            board.close()
    finally:
        proxy.close()
        emu.kill()
