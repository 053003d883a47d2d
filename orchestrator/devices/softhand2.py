"""The built-in hand kind ``softhand2``: a qbrobotics SoftHand 2 Motors, two motors driven
through the host-side synergies from one closure (hardware/qb/softhand2.py;
docs/protocol-qb.md, "SoftHand 2 Motors")."""

from __future__ import annotations

from orchestrator.api import Clock, Emulator, GuardianOpen, Hand, HandKind, Param, Settings
from orchestrator.devices import softhand
from orchestrator.devices.settings import number, settings_for, whole

SETTINGS = (
    *softhand.SETTINGS,
    Param("direction of closure m of the synergies: 0 closes both motors alike, +1 or -1 "
          "closes with one motor while the other holds", name="direction", default=0.0,
          minimum=-1, maximum=1),
)


def _settings(given: Settings) -> Settings:
    return settings_for(SETTINGS, given, "hand driver 'softhand2'")


def _open(url: str, clock: Clock, settings: Settings) -> Hand:
    from hardware.qb.softhand2 import SoftHand2

    s = _settings(settings)
    return SoftHand2(url, clock=clock, device_id=whole(s, "id"), baudrate=whole(s, "baudrate"),
                     timeout_s=number(s, "timeout_s"), retries=whole(s, "retries"),
                     direction=number(s, "direction"))


def _guardian_open(settings: Settings) -> GuardianOpen:
    """The resync zeros and SET_INPUTS(0, 0) once, then SET_INPUTS(0, 0) again and again:
    both motor references 0, the rest position that ends the hand's homing."""
    from hardware.qb import codec

    device_id = whole(_settings(settings), "id")
    return GuardianOpen(first=codec.open_burst(device_id),
                        repeat=codec.set_inputs(0, 0, device_id))


def _sim_url(world: str, settings: Settings) -> str:
    return f"qbsim://{world}?id={whole(_settings(settings), 'id')}&device=softhand2"


KIND = HandKind(
    name="softhand2",
    description="qbrobotics SoftHand 2 Motors (two motors, synergies), over USB serial",
    open=_open,
    guardian_open=_guardian_open,
    emulator=Emulator(register=softhand.KIND.emulator.register, sim_url=_sim_url,
                      command=("orchestrator", "emulate", "qb-hand", "--device", "softhand2")),
    settings=SETTINGS,
    motors=2,
)
