"""``handshake power PROTOCOL``: study power under the simulated population (the logic is in
``orchestrator.population.power``)."""

from orchestrator.population.power import configure, run

__all__ = ["configure", "run"]
