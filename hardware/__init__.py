"""Device adapters for the handshake rig: SoftHand (qb), FSR sensor board, and their simulation.

Nothing here imports :mod:`orchestrator`; the orchestrator depends on :mod:`hardware.base` only.
"""
