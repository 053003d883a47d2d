"""Device adapters for the handshake rig: SoftHand (qb), FSR sensor board, and their simulation.

Nothing here imports :mod:`orchestrator` (tests/test_hardware_imports.py holds it to that): the
interfaces are in :mod:`hardware.base` and the one clock in :mod:`hardware.clock`.
"""
