"""The SoftHand 2's two motors on one tendon, for its emulator (``hardware.qb.softhand2_emulator``).

Each motor is a :class:`~hardware.sim.motor.MotorPlant` of its own (half the one-motor hand's
top speed, the same gain), travelling between the hand's position limits ``[inf, sup]``
(``inf < 0``). The tendon's closure is the sum of the two motor positions, as the host-side
synergies have it (:mod:`hardware.qb.synergy`); the hand around it (the simulated world, or
a bare motor) follows that sum as one closure, kept at 0 while the sum is below it (a slack
tendon: the hand is open). So a dry run's participant feels the SoftHand 2 close as they
feel the SoftHand, and with ``m = 0`` the sum of the motors equals the world's closure
exactly (the same closed form, scaled by one half). Both motors pull the same tendon, so
each carries the hand's current; :meth:`TwoMotorHand.jam` adds a current of its own to one
motor (a fault drill for the current trip).
"""

from __future__ import annotations

from hardware.base import MOTOR_TOP_SPEED_TICKS_PER_S, Clock, HandPhysics
from hardware.qb.softhand2_emulator import INF, SUP, SoftHand2Emulator
from hardware.sim.motor import MotorPlant


class TwoMotorHand:
    """Two motors whose summed position drives one closure; implements ``HandPhysics``
    (closure, the larger current) for anything that asks as of a one-motor hand."""

    def __init__(self, closure: HandPhysics, inf: int, sup: int, *,
                 speed_ticks_per_s: float = MOTOR_TOP_SPEED_TICKS_PER_S / 2, kp: float = 40.0,
                 t_start: float = 0.0) -> None:
        if not inf < 0 < sup:
            raise ValueError(f"a SoftHand 2's limits are [negative, positive], got [{inf}, {sup}]")
        self.closure = closure
        self.inf, self.sup = int(inf), int(sup)
        self.motors = tuple(
            MotorPlant(q_max=sup - inf, speed_ticks_per_s=speed_ticks_per_s, kp=kp,
                       current_idle_ma=0.0, ma_per_newton=0.0, ma_per_tick_per_s=0.0,
                       q_start=-inf, t_start=t_start)
            for _ in range(2))
        self.jammed = [0, 0]  # extra mA per motor (jam())

    def set_references(self, r1: int, r2: int, t: float) -> None:
        """Each motor follows its reference (already clamped into the limits) from ``t``."""
        self.motors[0].set_reference(r1 - self.inf, t)
        self.motors[1].set_reference(r2 - self.inf, t)
        self.closure.set_reference(max(0, int(r1) + int(r2)), t)

    def positions(self, t: float) -> tuple[int, int]:
        """Each motor's position in wire ticks at ``t``."""
        return (round(self.motors[0].position(t)) + self.inf,
                round(self.motors[1].position(t)) + self.inf)

    def currents(self, t: float) -> tuple[int, int]:
        """Each motor's current in mA at ``t``: the hand's, plus a jam's."""
        _, i = self.closure.measure(t)
        return i + self.jammed[0], i + self.jammed[1]

    def jam(self, motor: int, extra_ma: int) -> None:
        """Motor 1 or 2 draws ``extra_ma`` more from now on (0 clears it)."""
        self.jammed[motor - 1] = int(extra_ma)

    def set_enabled(self, on: bool, t: float) -> None:
        """Power both motors on or off (off: they hold where they are)."""
        for plant in self.motors:
            plant.set_enabled(on, t)
        switch = getattr(self.closure, "set_enabled", None)
        if switch is not None:
            switch(on, t)
        elif not on:
            self.closure.set_reference(self.closure.measure(t)[0], t)

    # -- HandPhysics, as a one-motor hand would be asked -------------------------------------

    def set_reference(self, q_ref: int, t: float) -> None:
        """Both motors alike to a closure of ``q_ref`` ticks (half each)."""
        half = int(q_ref) // 2
        self.set_references(half, int(q_ref) - half, t)

    def measure(self, t: float) -> tuple[int, int]:
        """(the closure: the sum of the motor positions, the larger of the two currents)."""
        p1, p2 = self.positions(t)
        i1, i2 = self.currents(t)
        return p1 + p2, i1 if abs(i1) >= abs(i2) else i2


def softhand2_for(closure: HandPhysics, clock: Clock, device_id: int = 1, *,
                  firmware: int = 7, serial_number: int | None = None,
                  acks: str = "firmware", limits: tuple[int, int] = (INF, SUP)
                  ) -> SoftHand2Emulator:
    """A SoftHand 2 emulator whose summed motors drive ``closure`` (the simulated world's hand
    or a bare motor), each motor within ``limits`` (default the emulator's ``[INF, SUP]``)."""
    hand = TwoMotorHand(closure, limits[0], limits[1], t_start=clock.now())
    return SoftHand2Emulator(hand, clock, device_id, firmware=firmware,
                             serial_number=serial_number, acks=acks)
