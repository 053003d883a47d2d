"""The SoftHand 2 Motors over pyserial: two motors, one closure (docs/protocol-qb.md,
"SoftHand 2 Motors").

The run commands one closure ``q_ref`` in ticks; this driver turns it into the closure
``s = q_ref / (L + l)`` and, with the rig's direction ``m``, into the two motor references of
the host-side multiplicative synergies (:mod:`hardware.qb.synergy`), sent together in one
SET_INPUTS. The measured closure ``q_output`` is the sum of the two motor positions (the
inverse map), and ``current_ma`` the motor current of larger magnitude, so the safety
envelope's current trip acts on either motor. :meth:`SoftHand2.open` sends both motors to
0, the same frame the guardian writes. Activation homes the hand as qbrobotics' host library
does: the synergies ``(s1, 0)`` until the direction synergy is within 200 ticks, then
``(l, 0)`` until the closure synergy is at -1000 or below, then both references 0.

Everything else (ports, timeouts, retries, the 6.x and 7.x replies, the lost and timeout
errors) is the one-motor driver's, :class:`hardware.qb.driver.SoftHand`.
"""

from __future__ import annotations

from collections.abc import Callable

from hardware.base import (
    Clock,
    DeviceError,
    FrameError,
    HandLimits,
    HandState,
    MotorState,
    UnsupportedDeviceError,
)
from hardware.qb import codec, synergy
from hardware.qb import softhand2_codec as sh2
from hardware.qb.driver import SoftHand

HOMING_STEP_S = 2.0  # each homing step gives up after this long (qbrobotics' host library)
HOMING_POLL_S = 0.001  # and asks for the synergies every millisecond
HOMING_DIRECTION_TICKS = 200  # step 1 ends once |direction synergy| <= this
HOMING_CLOSURE_TICKS = -1000  # step 2 ends once the closure synergy <= this
_CURRENTS_REPLY_BYTES = 10  # "::", id, LEN, cmd, 2 int16, checksum
_MEASUREMENTS_REPLY_BYTES = 14  # 4 int16


def _is_currents(f: codec.Frame) -> bool:
    return f.command == codec.CMD_GET_CURRENTS and len(f.payload) == 4


def _is_measurements(f: codec.Frame) -> bool:
    return f.command == codec.CMD_GET_MEASUREMENTS and len(f.payload) == 8


def _is_synergies(f: codec.Frame) -> bool:
    return f.command == sh2.CMD_GET_SYNERGIES and len(f.payload) == 4


class SoftHand2(SoftHand):
    """A qbrobotics SoftHand 2 Motors; implements ``Hand`` with one closure in ticks."""

    motors = 2

    def __init__(self, url: str, *, clock: Clock, device_id: int = 1,
                 baudrate: int = 2_000_000, timeout_s: float = 0.05, retries: int = 2,
                 direction: float = 0.0, device: str = "SoftHand 2") -> None:
        super().__init__(url, clock=clock, device_id=device_id, baudrate=baudrate,
                         timeout_s=timeout_s, retries=retries, device=device)
        self.direction = synergy.check_direction(direction)
        self.motor_limits: sh2.MotorLimits | None = None
        self.references = (0, 0)  # the motor references last sent
        self.homed = False
        self._req_currents = codec.get_currents(device_id)
        self._req_measurements = codec.get_measurements(device_id)
        self._req_synergies = sh2.get_synergies(device_id)
        self._ref_pairs: dict[int, tuple[bytes, tuple[int, int]]] = {}

    # -- connect ----------------------------------------------------------------------------

    def _check_device_type(self) -> None:
        kind = self.device_type
        if kind.code is not None and not kind.is_softhand2:
            raise UnsupportedDeviceError(
                self.device, self.port,
                f"the ping names {kind.name} (serial number {kind.digits}, type "
                f"{kind.code[0]}/{kind.code[1]}), not a SoftHand 2 Motors (006/020); for a "
                "one-motor SoftHand use the driver `softhand`")

    def _take_params(self, params: codec.ParamList) -> None:
        try:
            limits = sh2.position_limits(params)
        except FrameError as exc:
            if not sh2.has_four_limits(params):
                raise UnsupportedDeviceError(
                    self.device, self.port,
                    f"{exc}: this is a one-motor hand; use the driver `softhand`") from exc
            raise DeviceError(self.device, self.port, str(exc)) from exc
        self.motor_limits = limits
        span = min(synergy.closure_span(*limits), 32767)
        self._limits = HandLimits(0, span, params.current_limit)
        self.resolutions = params.resolutions
        self._ref_pairs.clear()

    # -- lifecycle --------------------------------------------------------------------------

    def activate(self) -> None:
        """Switch both motors on (state 0x03, confirmed), then home the hand."""
        self._switch(True)
        self.home()

    def home(self) -> None:
        """The SoftHand 2's homing: equalise the motors, wind them past open, then rest both
        at 0. DeviceError (after the rest command) if a step does not finish in 2 s."""
        limits = self._motor_limits()
        self.homed = False
        closure, _ = self.read_synergies()
        late = self._home_step(sh2.set_synergies(closure, 0, self.device_id),
                               lambda s1, s2: abs(s2) <= HOMING_DIRECTION_TICKS,
                               "equalising the motors (direction synergy within 200 ticks)")
        late = late or self._home_step(
            sh2.set_synergies(limits.inf, 0, self.device_id),
            lambda s1, s2: s1 <= HOMING_CLOSURE_TICKS,
            f"winding both motors past open (closure synergy down to {HOMING_CLOSURE_TICKS})")
        self._send_refs(0, 0)
        if late is not None:
            raise DeviceError(self.device, self.port,
                              f"homing did not finish: {late} took over {HOMING_STEP_S:g} s; "
                              "check that nothing blocks the fingers, then the power supply")
        self.homed = True

    def _home_step(self, command: bytes, done: Callable[[int, int], bool],
                   what: str) -> str | None:
        self._write(command)
        clock = self.clock
        deadline = clock.now() + HOMING_STEP_S
        while True:
            if done(*self.read_synergies()):
                return None
            if clock.now() >= deadline:
                return what
            clock.sleep_until(clock.now() + HOMING_POLL_S)

    def read_synergies(self) -> tuple[int, int]:
        """The device's synergies (closure, direction) from GET_SYNERGIES."""
        f = self._ask(self._req_synergies, _is_synergies, "get synergies")
        return sh2.decode_synergies(f)

    # -- the loop's calls -------------------------------------------------------------------

    def set_reference(self, q_ref: int) -> None:
        """The closure ``q_ref`` (ticks, clamped into [0, L + l]) onto both motors."""
        limits = self._limits
        if limits is None or self._ser is None or self.motor_limits is None:
            raise DeviceError(self.device, self.port, "set_reference before connect()")
        q = int(round(q_ref))
        if q < 0:
            q = 0
            self.clamps += 1
        elif q > limits.q_max:
            q = limits.q_max
            self.clamps += 1
        known = self._ref_pairs.get(q)
        if known is None:
            refs = synergy.references_for_ticks(q, self.direction, *self.motor_limits)
            known = (sh2.set_inputs(*refs, self.device_id), refs)
            if len(self._ref_pairs) < 65536:
                self._ref_pairs[q] = known
        self._write(known[0])
        self.references = known[1]

    def _send_refs(self, r1: int, r2: int) -> None:
        self._write(sh2.set_inputs(r1, r2, self.device_id))
        self.references = (r1, r2)

    def read_state(self) -> HandState:
        """GET_CURRENTS then GET_MEASUREMENTS: the closure (sum of the motor positions), the
        larger current, and each motor's state."""
        i1, i2 = sh2.decode_currents(self._ask(self._req_currents, _is_currents,
                                               "get currents", _CURRENTS_REPLY_BYTES))
        encoders = sh2.decode_measurements(self._ask(
            self._req_measurements, _is_measurements, "get measurements",
            _MEASUREMENTS_REPLY_BYTES))
        p1, p2 = sh2.motor_positions(encoders)
        r1, r2 = self.references
        return HandState(synergy.closure_ticks(p1, p2), i1 if abs(i1) >= abs(i2) else i2,
                         self.clock.now(), (MotorState(p1, i1, r1), MotorState(p2, i2, r2)))

    def open(self) -> None:
        """Both motor references 0 now (one frame); safe from any thread, a no-op when not
        connected."""
        if self._ser is None or self._limits is None:
            return
        if self._lost is not None:
            super().open()  # the emergency path still tries the wire
            return
        self._write(self._open_frame)
        self.references = (0, 0)

    def _motor_limits(self) -> sh2.MotorLimits:
        if self.motor_limits is None:
            raise DeviceError(self.device, self.port, "not connected (call connect())")
        return self.motor_limits

    # -- identity ---------------------------------------------------------------------------

    @property
    def identity(self) -> str:
        """One line for the session manifest."""
        lim = self.motor_limits
        motors = f"motors [{lim.inf}, {lim.sup}] ticks each" if lim else "motor limits unknown"
        sn = f", S/N {self.device_type.digits}" if self.serial_number is not None else ""
        return (f"{self.device} id {self.device_id} at {self.port} ({self.baudrate} baud): "
                f"firmware {self.firmware}{sn}; two motors, {motors}, closure "
                f"[0, {self.limits.q_max if self._limits else '?'}] ticks, direction "
                f"{self.direction:g}")

    @property
    def details(self) -> dict[str, object]:
        """The one-motor hand's details, and the two motors' limits and direction."""
        lim = self.motor_limits
        return {**super().details, "motors": 2, "direction": self.direction,
                "motor_limits": [lim.inf, lim.sup] if lim else None, "homed": self.homed}
