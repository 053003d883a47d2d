"""The SoftHand 2 Motors on the wire, as pure byte functions (docs/protocol-qb.md, "SoftHand 2
Motors"). It speaks the same legacy frames as the one-motor SoftHand (:mod:`hardware.qb.codec`);
what differs is the size of some payloads and two commands of its own:

* SET_INPUTS (130) carries a reference for each motor;
* GET_MEASUREMENTS (132) answers four encoder positions, two per motor (motor 1: encoders 1
  and 2, motor 2: encoders 3 and 4); GET_CURRENTS (133) one current per motor;
* parameter 11 (position limits) holds four int32 values, ``[inf, sup]`` per motor, the same
  for both motors and the lower one negative;
* SET_SYNERGIES (148, two int16, no reply) and GET_SYNERGIES (149, two int16) set and read
  the device's additive synergies (closure, direction). Codes above 146 mean other things on
  other qbrobotics devices: they are sent only to a hand identified as a SoftHand 2.

No I/O; bad bytes raise only :class:`hardware.base.FrameError`.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

from hardware.base import FrameError
from hardware.qb import codec

CMD_SET_SYNERGIES = 148
CMD_GET_SYNERGIES = 149
MOTORS = 2
ENCODERS = 4
MOTOR_ENCODER = (0, 2)  # the encoder of each pair that gives its motor's position


class MotorLimits(NamedTuple):
    """Parameter 11 of a SoftHand 2: ``[inf, sup]`` per motor, in wire ticks."""

    inf: int
    sup: int


def set_inputs(ref1: int, ref2: int, device_id: int = 1) -> bytes:
    """SET_INPUTS with one reference per motor (wire ticks). No reply."""
    return codec.set_inputs(ref1, ref2, device_id)


def set_synergies(closure: int, direction: int, device_id: int = 1) -> bytes:
    """SET_SYNERGIES (148): the device's additive synergies, two int16. No reply."""
    return codec.encode(CMD_SET_SYNERGIES, codec.pack_int16(closure, direction), device_id)


def get_synergies(device_id: int = 1) -> bytes:
    """GET_SYNERGIES (149); reply: the two synergies, int16."""
    return codec.encode(CMD_GET_SYNERGIES, b"", device_id)


def set_position_limits(inf: int, sup: int, device_id: int = 1) -> bytes:
    """Parameter 11 with four int32 values: ``[inf, sup]`` for motor 1, then for motor 2."""
    return codec.set_param(codec.PARAM_POS_LIMITS, struct.pack(">4i", inf, sup, inf, sup),
                           device_id)


def _expect(frame: codec.Frame, cmd: int, values: int) -> tuple[int, ...]:
    if frame.command != cmd:
        raise FrameError(f"expected a reply to command {cmd}, got command {frame.command}")
    if len(frame.payload) != 2 * values:
        raise FrameError(f"reply to command {cmd}: {len(frame.payload)} payload bytes, a "
                         f"SoftHand 2 sends {2 * values}")
    return codec.unpack_int16(frame.payload, values)


def decode_measurements(frame: codec.Frame) -> tuple[int, int, int, int]:
    """The four encoder positions (motor 1's two, then motor 2's)."""
    a, b, c, d = _expect(frame, codec.CMD_GET_MEASUREMENTS, ENCODERS)
    return a, b, c, d


def decode_currents(frame: codec.Frame) -> tuple[int, int]:
    """Each motor's current in mA."""
    a, b = _expect(frame, codec.CMD_GET_CURRENTS, MOTORS)
    return a, b


def decode_synergies(frame: codec.Frame) -> tuple[int, int]:
    """The device's two synergies: closure, direction (int16)."""
    a, b = _expect(frame, CMD_GET_SYNERGIES, 2)
    return a, b


def decode_inputs(frame: codec.Frame) -> tuple[int, int]:
    """Each motor's reference as the device holds it (after its clamping)."""
    a, b = _expect(frame, codec.CMD_GET_INPUTS, MOTORS)
    return a, b


def motor_positions(encoders: tuple[int, ...]) -> tuple[int, int]:
    """Each motor's position from the four encoder values."""
    return encoders[MOTOR_ENCODER[0]], encoders[MOTOR_ENCODER[1]]


def position_limits(params: codec.ParamList) -> MotorLimits:
    """Parameter 11 of a SoftHand 2: four values, equal for both motors, lower one below 0.

    FrameError saying what is wrong otherwise (a one-motor hand sends two values)."""
    v = params.values(codec.PARAM_POS_LIMITS)
    if len(v) != 4:
        raise FrameError(f"parameter 11 (position limits) holds {len(v)} values; a SoftHand 2 "
                         "sends four ([inf, sup] for each motor)")
    inf, sup, inf2, sup2 = (int(x) for x in v)
    if (inf, sup) != (inf2, sup2):
        raise FrameError(f"parameter 11: the motors' limits differ ([{inf}, {sup}] and "
                         f"[{inf2}, {sup2}]); a SoftHand 2 has the same limits on both")
    if not inf < 0 < sup or inf + sup <= 0:
        raise FrameError(f"parameter 11: limits [{inf}, {sup}] are not a SoftHand 2's (the "
                         "lower one negative, the upper one larger than its magnitude)")
    return MotorLimits(inf, sup)


def has_four_limits(params: codec.ParamList) -> bool:
    """Whether parameter 11 holds four values (a two-motor hand, whatever its ping said)."""
    param = params.params.get(codec.PARAM_POS_LIMITS)
    return param is not None and len(param.values) == 4
