"""Closed-loop human-robot handshake studies: the orchestrator package."""

__version__ = "0.1.0"
