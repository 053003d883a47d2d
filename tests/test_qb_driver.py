"""The SoftHand driver, unchanged, against the in-process emulator (qbsim://), a pty served
from a thread, and the real `handshake emulate qb-hand` subprocess."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import tty
from collections.abc import Callable, Iterator

import pytest

from hardware.base import DeviceError, DeviceLostError, DeviceTimeoutError, HandLimits
from hardware.qb import codec
from hardware.qb.driver import SoftHand
from hardware.qb.emulator import QbDeviceEmulator
from hardware.sim import registry
from hardware.sim.motor import MotorPlant
from hardware.sim.standalone import standalone_hand
from hardware.urls.protocol_qbsim import emulator_for
from orchestrator.control.clock import MonotonicClock, VirtualClock
from tests.conftest import read_line_matching, stop_process


@pytest.fixture
def rig() -> Iterator[tuple[str, VirtualClock, MotorPlant]]:
    """A named simulated rig on a virtual clock: ('qbsim://NAME', clock, motor)."""
    name = f"qbtest{os.getpid()}_{threading.get_ident()}_{id(object())}"
    clock = VirtualClock()
    motor = MotorPlant()
    registry.register(name, registry.SimRig(clock, hand=motor))
    yield f"qbsim://{name}", clock, motor
    registry.unregister(name)


class ThreadPty:
    """The real emulator behind a pty, served from a thread the test can pause and tamper with."""

    def __init__(self, emulator: QbDeviceEmulator, mangle: Callable[[bytes], bytes] | None = None):
        self.emulator = emulator
        self.mangle = mangle
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self.received = bytearray()
        self.paused = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            if not select.select([self.master], [], [], 0.02)[0]:
                continue
            data = os.read(self.master, 4096)
            self.received += data
            if self.paused.is_set():
                continue
            out = self.emulator.feed(data)
            if out and self.mangle is not None:
                out = self.mangle(out)
            if out:
                os.write(self.master, out)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def thread_pty() -> Iterator[Callable[..., ThreadPty]]:
    made: list[ThreadPty] = []

    def make(mangle=None, **emu_kwargs) -> ThreadPty:
        emu = QbDeviceEmulator(MotorPlant(), MonotonicClock(), **emu_kwargs)
        p = ThreadPty(emu, mangle)
        made.append(p)
        return p

    yield make
    for p in made:
        p.close()


@pytest.fixture
def emulator_process() -> Iterator[Callable[..., tuple[subprocess.Popen, str]]]:
    """Start `handshake emulate qb-hand`; returns (process, device path from its first line)."""
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> tuple[subprocess.Popen, str]:
        proc = subprocess.Popen(
            [sys.executable, "-m", "orchestrator", "emulate", "qb-hand", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        procs.append(proc)
        return proc, read_line_matching(proc.stdout, r"/dev/pts/\d+", 10.0)

    yield start
    for proc in procs:
        stop_process(proc)


def exercise(hand: SoftHand, settle: Callable[[float], None], move_s: float = 1.2) -> None:
    """The same conversation for every transport: connect, close on 9000, open, switch off."""
    hand.connect()
    assert hand.limits == HandLimits(0, 19000, 750)  # limits (param 11), current (13)
    assert hand.resolutions == (3, 3, 3)
    assert "SoftHand-emulator" in hand.identity and hand.port in hand.identity
    hand.activate()
    hand.set_reference(9000)
    settle(move_s)
    state = hand.read_state()
    assert state.q_output == 9000
    assert state.current_ma > 0
    assert hand.read_inputs() == (9000, 0)
    hand.open()
    settle(move_s)
    assert hand.read_state().q_output == 0
    hand.deactivate()
    hand.close()


def test_driver_works_in_process_on_a_virtual_clock(rig) -> None:
    url, clock, _ = rig
    exercise(SoftHand(url, clock=clock), clock.advance)


def test_driver_works_against_the_standalone_qbsim_url() -> None:
    clock = MonotonicClock()
    hand = SoftHand("qbsim://?speed=60000", clock=clock)  # fast motor: a short test
    exercise(hand, lambda s: clock.sleep_until(clock.now() + s), 0.45)


def test_driver_works_unchanged_against_the_pty_emulator_process(emulator_process) -> None:
    _, path = emulator_process("--speed", "60000")
    clock = MonotonicClock()
    exercise(SoftHand(path, clock=clock), lambda s: clock.sleep_until(clock.now() + s), 0.45)
    again = SoftHand(path, clock=clock)  # reopening the port (a resumed session) works too
    again.connect()
    assert again.read_state().q_output == 0
    again.close()


def test_emulator_process_exits_0_on_sigterm_and_sigint(emulator_process) -> None:
    for sig in (signal.SIGTERM, signal.SIGINT):
        proc, path = emulator_process()
        assert path.startswith("/dev/")
        proc.send_signal(sig)
        assert proc.wait(timeout=5) == 0


@pytest.mark.parametrize("how", ["kill", "terminate"])
def test_killing_the_emulator_mid_stream_raises_within_the_timeout(emulator_process, how) -> None:
    proc, path = emulator_process()
    clock = MonotonicClock()
    hand = SoftHand(path, clock=clock, timeout_s=0.05, retries=2)
    hand.connect()
    hand.activate()
    for q in range(0, 5000, 100):
        hand.set_reference(q)
        hand.read_state()
    getattr(proc, how)()
    proc.wait(timeout=5)
    t0 = clock.now()
    with pytest.raises((DeviceLostError, DeviceTimeoutError)) as err:
        for _ in range(1000):  # would take >= 1 s if reads silently succeeded or hung
            hand.read_state()
    elapsed = clock.now() - t0
    assert elapsed < 2 * (hand.retries + 1) * hand.timeout_s + 0.05
    assert path in str(err.value)
    with pytest.raises(DeviceError):  # stays lost, and says so at once
        hand.set_reference(0)


def test_a_write_to_a_vanished_emulator_is_device_lost_at_once(emulator_process) -> None:
    proc, path = emulator_process()
    clock = MonotonicClock()
    hand = SoftHand(path, clock=clock)
    hand.connect()
    proc.kill()
    proc.wait(timeout=5)
    t0 = clock.now()
    with pytest.raises(DeviceLostError, match="went away"):
        hand.set_reference(100)
    assert clock.now() - t0 < hand.timeout_s


def test_driver_never_sends_a_reference_outside_the_limits_it_read(rig) -> None:
    url, clock, _ = rig
    url += "?q_max=16000"
    hand = SoftHand(url, clock=clock)
    hand.connect()
    assert hand.limits == HandLimits(0, 16000, 750)
    emu = emulator_for(url)
    emu.use_limits = False  # the device would no longer save us: the driver must
    hand.activate()
    hand.set_reference(25000)
    assert emu.refs[0] == 16000
    hand.set_reference(-300)
    assert emu.refs[0] == 0
    assert hand.clamps == 2
    hand.set_reference(15999)
    assert emu.refs[0] == 15999 and hand.clamps == 2


def test_no_answer_is_a_timeout_error_naming_the_port_and_what_to_check(rig) -> None:
    url, clock, _ = rig
    hand = SoftHand(url + "?id=2", clock=clock, device_id=1, timeout_s=0.01, retries=2)
    with pytest.raises(DeviceTimeoutError) as err:
        hand.connect()
    message = str(err.value)
    assert url in message and "3 attempts" in message and "handshake ports" in message
    assert hand.timeouts == 3


def test_a_missing_port_is_a_device_error_naming_it() -> None:
    hand = SoftHand("/dev/does-not-exist-qb", clock=MonotonicClock())
    with pytest.raises(DeviceError, match="does-not-exist-qb"):
        hand.connect()


def test_set_reference_before_connect_is_refused_and_open_is_a_no_op() -> None:
    hand = SoftHand("qbsim://", clock=MonotonicClock())
    hand.open()  # safe at any time
    with pytest.raises(DeviceError):
        hand.set_reference(1000)


def test_driver_resyncs_after_garbage_and_retries_a_bad_checksum(thread_pty) -> None:
    done: set[str] = set()

    def mangle(out: bytes) -> bytes:
        if "garbage" not in done:
            done.add("garbage")  # junk, then a torn header whose LEN swallows the ping reply
            return b"\x00\xff::\x01" + out
        if out[4] == codec.CMD_GET_CURR_AND_MEAS and "checksum" not in done:
            done.add("checksum")  # the first reading arrives with a bad checksum
            return out[:-1] + bytes((out[-1] ^ 0x55,))
        return out

    dev = thread_pty(mangle)
    hand = SoftHand(dev.path, clock=MonotonicClock(), timeout_s=0.05, retries=2)
    hand.connect()
    state = hand.read_state()
    assert state.q_output == 0 and state.current_ma == 0
    assert hand.timeouts == 1  # the damaged reply was never taken as a reading


def test_open_from_another_thread_does_not_wait_for_the_loops_reply(thread_pty) -> None:
    dev = thread_pty()
    clock = MonotonicClock()
    hand = SoftHand(dev.path, clock=clock, timeout_s=0.2, retries=0)
    hand.connect()
    hand.activate()
    hand.set_reference(12000)
    assert hand.read_inputs() == (12000, 0)  # answered, so the device has read every byte
    dev.paused.set()  # the device stops answering: the loop will sit in read_state
    before = len(dev.received)
    loop_error: list[BaseException] = []

    def loop() -> None:
        try:
            hand.read_state()
        except DeviceTimeoutError as exc:
            loop_error.append(exc)

    t = threading.Thread(target=loop)
    t.start()
    clock.sleep_until(clock.now() + 0.05)  # the loop is now waiting on its reply
    t0 = clock.now()
    hand.open()
    took = clock.now() - t0
    t.join()
    assert took < 0.05  # did not queue behind the 0.2 s wait
    assert loop_error, "the loop's read should have timed out"
    sent = bytes(dev.received[before:])
    assert codec.get_curr_and_meas(1) + codec.set_inputs(0, 0, 1) == sent


def test_open_hammered_from_another_thread_leaves_every_frame_whole(rig) -> None:
    url, clock, _ = rig
    hand = SoftHand(url, clock=clock)
    hand.connect()
    hand.activate()
    emu = emulator_for(url)
    ignored_before = emu.stats.ignored
    bad_before = emu.decoder.stats.bad_checksum + emu.decoder.stats.bad_length
    stop = threading.Event()

    def opener() -> None:
        while not stop.is_set():
            hand.open()

    t = threading.Thread(target=opener)
    t.start()
    try:
        for k in range(3000):
            hand.set_reference(k % 19000)
            hand.read_state()
    finally:
        stop.set()
        t.join()
    assert emu.stats.ignored == ignored_before
    assert emu.decoder.stats.bad_checksum + emu.decoder.stats.bad_length == bad_before


def test_activation_is_confirmed_with_get_activate(rig) -> None:
    url, clock, motor = rig
    hand = SoftHand(url, clock=clock)
    hand.connect()
    emu = emulator_for(url)
    hand.activate()
    assert emu.onoff & 1 and motor.enabled
    hand.deactivate()
    assert not emu.onoff & 1 and not motor.enabled


def test_standalone_emulator_starts_unpowered_at_the_open_position() -> None:
    emu = standalone_hand()
    assert not emu.active
    assert emu.physics.measure(emu.clock.now())[0] == 0


def test_the_state_reply_length_the_driver_reads_at_once_is_the_device_reply_length() -> None:
    # read_state asks for this many bytes in its first read: too few costs a second read a
    # tick, too many would wait a whole timeout for bytes that never come
    from hardware.qb.driver import CURR_AND_MEAS_REPLY_BYTES

    reply = codec.reply_int16(codec.CMD_GET_CURR_AND_MEAS, (120, 0, 9500, 0, 0), 1)
    assert CURR_AND_MEAS_REPLY_BYTES == len(reply)
