"""A SoftHand on its own: the legacy-protocol emulator driving a bare motor on wall time.

What ``qbsim://`` with no rig name and ``handshake emulate qb-hand`` serve: a powered hand with
nothing in it, for checking a driver, a cable-free setup or a latency measurement.
"""

from __future__ import annotations

from hardware.base import DEVICE_Q_MAX
from hardware.clock import MonotonicClock
from hardware.qb.emulator import QbDeviceEmulator
from hardware.qb.softhand2_emulator import INF, SUP, SoftHand2Emulator
from hardware.sim.motor import MotorPlant
from hardware.sim.two_motors import softhand2_for


def standalone_hand(
    device_id: int = 1, q_max: int = DEVICE_Q_MAX, speed: float | None = None, *,
    firmware: int = 6, serial_number: int | None = None, acks: str = "firmware",
) -> QbDeviceEmulator:
    """A fresh SoftHand with its own motor on wall time, limits ``[0, q_max]``, answering as
    the 6.x or the 7.x firmware (whose ping carries ``serial_number``), its ACKs shaped by
    ``acks`` (``hardware.qb.emulator.ACK_STYLES``)."""
    clock = MonotonicClock(spin_s=0.0)  # no spinning: the emulator answers, it does not pace
    if speed is None:
        plant = MotorPlant(q_max=q_max, t_start=0.0)
    else:
        plant = MotorPlant(q_max=q_max, t_start=0.0, speed_ticks_per_s=float(speed))
    return QbDeviceEmulator(plant, clock, device_id=device_id, q_limits=(0, q_max),
                            firmware=firmware, serial_number=serial_number, acks=acks)


def standalone_softhand2(device_id: int = 1, *, firmware: int = 7,
                         serial_number: int | None = None, acks: str = "firmware",
                         limits: tuple[int, int] = (INF, SUP)) -> SoftHand2Emulator:
    """A fresh SoftHand 2 Motors on wall time: its two motors (each within ``limits``, the
    emulator's by default) drive a bare closure, answering as ``firmware``."""
    clock = MonotonicClock(spin_s=0.0)
    return softhand2_for(MotorPlant(q_max=limits[0] + limits[1], t_start=0.0), clock,
                         device_id, firmware=firmware, serial_number=serial_number, acks=acks,
                         limits=limits)
