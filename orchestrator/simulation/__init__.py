"""The simulated people of a dry run: the participant (population, grip, handshakes, answers)
and the operator who presses the keys. They are not devices, so they live here, beside the
orchestrator; the simulated world in ``hardware/sim`` only sees the small ``Occupant``
interface of ``hardware/sim/world.py``."""
