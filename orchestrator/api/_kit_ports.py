"""The conformance kit's ports (orchestrator.api.testing): a device's own-process emulator on
its pty, a pty nobody answers on, a relay that mutates the emulator's bytes on their way to
the driver, and a watchdog that tells a hang from a slow answer."""

from __future__ import annotations

import os
import random
import select
import signal
import subprocess
import sys
import threading
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

T = TypeVar("T")
START_S = 20.0  # an emulator that has not printed its pty by then failed to start


class OwnProcessEmulator:
    """``python -m COMMAND OPTIONS`` in a session of its own; ``path`` is the first line it
    prints (its pty). ``pause``/``resume`` freeze and thaw it (a silent port), ``kill`` makes
    the port vanish."""

    def __init__(self, command: Sequence[str], options: Sequence[str] = ()) -> None:
        if not command:
            raise AssertionError("the device's Emulator.command is empty: the kit needs an "
                                 "emulator it can run in its own process (python -m ARGS)")
        self.argv = [sys.executable, "-m", *command, *options]
        self.proc = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        self.path = self._first_line()

    def _first_line(self) -> str:
        out = self.proc.stdout
        assert out is not None
        ready = select.select([out], [], [], START_S)[0]
        line = out.readline().decode(errors="replace").strip() if ready else ""
        if not line.startswith("/"):
            self.kill()
            err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
            raise AssertionError(f"`{' '.join(self.argv[1:])}` did not print its pty's path "
                                 f"as its first line (got {line!r}); stderr: {err[-400:]}")
        return line

    def pause(self) -> None:
        os.killpg(self.proc.pid, signal.SIGSTOP)

    def resume(self) -> None:
        os.killpg(self.proc.pid, signal.SIGCONT)

    def kill(self) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait()
        for pipe in (self.proc.stdout, self.proc.stderr):
            if pipe is not None:
                pipe.close()


class _Pty:
    """A raw pty pair the kit holds both ends of; ``path`` is the one the driver opens."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # binary: no echo, no line discipline
        self.path = os.ttyname(self._slave)
        self.closed = False

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            for fd in (self.master, self._slave):
                try:
                    os.close(fd)
                except OSError:
                    pass


class SilentPort(_Pty):
    """A port that takes every byte and never answers."""

    def __init__(self) -> None:
        super().__init__()
        self._thread = threading.Thread(target=self._drain, daemon=True, name="kit-silent")
        self._thread.start()

    def _drain(self) -> None:
        while not self.closed:
            try:
                if select.select([self.master], [], [], 0.05)[0]:
                    os.read(self.master, 4096)
            except (OSError, ValueError):
                return


@dataclass
class FuzzStats:
    """What the relay did to the emulator's bytes."""

    chunks: int = 0
    mutated: int = 0
    injected: int = 0
    kinds: dict[str, int] = field(default_factory=dict)


class FuzzProxy(_Pty):
    """Relays between the driver (on ``path``) and the emulator (on ``device_path``); while
    ``fuzzing`` is set it mutates what the emulator sends (bit flips, dropped, doubled and
    inserted bytes, whole chunks replaced by random bytes) and injects random bursts of its
    own. Seeded: a failure names the seed that reproduces it. For a sensor the stream is
    scripted instead (``capturing`` then ``play(fuzz_script(seed, captured))``): fixed bytes
    per seed, written in a fixed order, so the verdict does not depend on the port's timing."""

    def __init__(self, device_path: str, seed: int, rate: float = 0.3) -> None:
        super().__init__()
        self.device = os.open(device_path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.device)
        self.rng = random.Random(seed)
        self.rate = rate
        self.fuzzing = threading.Event()
        self.stats = FuzzStats()
        self.captured = bytearray()  # clean bytes of the device while ``capturing`` is set
        self.capturing = threading.Event()
        self.played = threading.Event()  # the script given to ``play`` was all written
        self._script: list[bytes] = []
        self._thread = threading.Thread(target=self._relay, daemon=True, name="kit-fuzz")
        self._thread.start()

    def close(self) -> None:
        super().close()
        try:
            os.close(self.device)
        except OSError:
            pass
        self._thread.join(timeout=1.0)

    def _relay(self) -> None:
        last_burst = time.monotonic()
        while not self.closed:
            try:
                ready = select.select([self.master, self.device], [], [], 0.005)[0]
                if self.master in ready:
                    _write_all(self.device, os.read(self.master, 4096))
                if self.device in ready:
                    data = os.read(self.device, 4096)
                    self.stats.chunks += 1
                    if not self._script:  # a scripted stream replaces the device's for now
                        if self.capturing.is_set() and len(self.captured) < TEMPLATE_BYTES:
                            self.captured += data
                        if self.fuzzing.is_set() and self.rng.random() < self.rate:
                            data = self._mutate(data)
                        _write_all(self.master, data)
                if self._script:
                    _write_all(self.master, self._script.pop(0))
                    if not self._script:
                        self.played.set()
                    time.sleep(0.002)
                    continue
                if self.fuzzing.is_set() and time.monotonic() - last_burst > 0.02:
                    last_burst = time.monotonic()
                    self.stats.injected += 1
                    _write_all(self.master, self.rng.randbytes(self.rng.randint(1, 40)))
            except (OSError, ValueError):
                return

    def play(self, script: list[bytes]) -> None:
        """Write ``script``'s chunks to the driver in order, instead of the device's bytes,
        then relay the device again (``played`` is set when the last chunk was written)."""
        self.played.clear()
        self._script = list(script) or [b""]

    def _mutate(self, data: bytes) -> bytes:
        return mutate(self.rng, data, self.stats)


TEMPLATE_BYTES = 4096  # the clean bytes a scripted fuzz stream is made from, at most
SCRIPT_CHUNK = 48  # bytes per chunk of a scripted stream


def fuzz_script(seed: int, template: bytes, rounds: int = 3, rate: float = 0.3,
                stats: FuzzStats | None = None) -> list[bytes]:
    """The fuzzed stream for ``seed``: ``template`` (the device's clean bytes) ``rounds``
    times, cut into fixed chunks, each mutated with probability ``rate`` and every fourth
    followed by a burst of random bytes. Pure: the same seed and template give the same
    chunks, whatever the timing of the port."""
    rng, stats = random.Random(seed), stats if stats is not None else FuzzStats()
    out: list[bytes] = []
    for _ in range(rounds):
        for k, i in enumerate(range(0, len(template), SCRIPT_CHUNK)):
            data = template[i:i + SCRIPT_CHUNK]
            stats.chunks += 1
            out.append(mutate(rng, data, stats) if rng.random() < rate else data)
            if k % 4 == 3:
                stats.injected += 1
                out.append(rng.randbytes(rng.randint(1, 40)))
    return out


def mutate(rng: random.Random, data: bytes, stats: FuzzStats) -> bytes:
    """``data`` with one of: a bit flipped, a byte dropped or doubled, bytes inserted, the
    whole replaced by random bytes, or cut short (the choice and place from ``rng``)."""
    b = bytearray(data)
    how = rng.choice(("flip", "drop", "double", "insert", "replace", "truncate"))
    stats.mutated += 1
    stats.kinds[how] = stats.kinds.get(how, 0) + 1
    i = rng.randrange(len(b)) if b else 0
    if how == "flip" and b:
        b[i] ^= 1 << rng.randrange(8)
    elif how == "drop" and b:
        del b[i]
    elif how == "double" and b:
        b.insert(i, b[i])
    elif how == "insert":
        b[i:i] = rng.randbytes(rng.randint(1, 8))
    elif how == "replace":
        b = bytearray(rng.randbytes(max(1, len(b))))
    elif how == "truncate":
        b = b[:i]
    return bytes(b)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    deadline = time.monotonic() + 0.5
    while view and time.monotonic() < deadline:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            n = 0
        view = view[n:]
        if view:
            select.select([], [fd], [], 0.01)


@dataclass
class Outcome:
    """How one call ended: its value or exception, and how long it took (s)."""

    value: object = None
    error: BaseException | None = None
    seconds: float = 0.0
    hung: bool = False


def bounded(call: Callable[[], object], bound_s: float) -> Outcome:
    """``call()`` in a thread of its own, waited for at most ``bound_s`` (``hung`` after)."""
    out = Outcome()
    done = threading.Event()

    def run() -> None:
        t0 = time.perf_counter()
        try:
            out.value = call()
        except BaseException as exc:  # noqa: BLE001 - what the device raised is the finding
            out.error = exc
        out.seconds = time.perf_counter() - t0
        done.set()

    threading.Thread(target=run, daemon=True, name="kit-call").start()
    if not done.wait(bound_s):
        out.hung = True
        out.seconds = bound_s
    return out


Fail = Callable[[str, str], AssertionError]  # (check, message) -> the error to raise


def expect(fail: Fail, check: str, what: str, out: Outcome, error: type[BaseException],
           within_s: float) -> None:
    """``out`` must be ``error`` raised within ``within_s``."""
    if out.hung:
        raise fail(check, f"{what} hung; allowed: {error.__name__} within {within_s:g} s")
    if not isinstance(out.error, error):
        got = "returned" if out.error is None else f"raised {out.error!r}"
        raise fail(check, f"{what} {got}; allowed: {error.__name__}")
    if out.seconds > within_s:
        raise fail(check, f"{what} raised {error.__name__} after {out.seconds:.3f} s; "
                   f"allowed: within {within_s:g} s")


def refused(fail: Fail, check: str, what: str, call: Callable[[], object],
            error: type[BaseException]) -> None:
    """``call`` (out of order) must raise ``error`` at once, nothing else."""
    out = bounded(call, 2.0)
    if out.hung:
        raise fail(check, f"{what} hung (2 s); allowed: {error.__name__} at once")
    if not isinstance(out.error, error):
        got = "returned" if out.error is None else f"raised {type(out.error).__name__}"
        raise fail(check, f"{what} {got}; allowed: {error.__name__} (out of order)")


def quiet(fail: Fail, check: str, what: str, call: Callable[[], object],
          allowed: type[BaseException] | None = None) -> object:
    """``call`` must return (or raise only ``allowed``) without hanging; its value."""
    out = bounded(call, 2.0)
    if out.hung or (out.error is not None and not (
            allowed is not None and isinstance(out.error, allowed))):
        got = "hung" if out.hung else f"raised {type(out.error).__name__}: {out.error}"
        also = f" or {allowed.__name__}" if allowed is not None else ""
        raise fail(check, f"{what} {got}; allowed: returns{also}, never hangs")
    return out.value


HAND_MEMBERS = ("connect", "activate", "set_reference", "read_state", "open", "deactivate",
                "limits", "close")
SENSOR_MEMBERS = ("connect", "poll", "latest", "rate_hz", "heartbeat_age", "stats", "close")


def lacks(device: object, members: tuple[str, ...]) -> list[str]:
    """The members of the interface ``device``'s class does not have (looked up on the class:
    a property such as ``limits`` may rightly raise before connect)."""
    missing = [m for m in members if not hasattr(type(device), m)]
    return missing + [a for a in ("device", "port") if not isinstance(
        getattr(device, a, None), str)]
