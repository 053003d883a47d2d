"""The simulation of the orchestrator, in one place: the simulated people of a dry run (the
population, the participant with their grip, handshakes and answers, and the operator who
presses the keys), the simulated rig they sit in, the fast path with the thesis's bands and
study power, synthetic recordings for the analysis, and two simulated hands shaking. The
device physics is in ``hardware/sim``, which only sees the small ``Occupant`` interface of
``hardware/sim/world.py``. The real rig's run path never imports this package (an import
contract)."""
