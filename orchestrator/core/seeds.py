"""Every seed the project derives, each named by what it seeds.

Three derivations exist and all are frozen: changing one would change the data of a
session already recorded (the schedule on resume, the simulated hand of a dry run, the made-up
participant information of a dry run).

- :func:`schedule_seed` seeds a participant's trial order (the user study's shuffled blocks).
  SHA-256, so the order is the same on every machine and Python version.
- :func:`sim_participant_seed` seeds the simulated participant's profile in dry runs
  (``--seed``). CRC-32 of the id, xor the run's seed.
- :func:`made_up_answer_seed` picks a dry run's made-up answer to one participant-information
  field. The first 4 bytes of SHA-256.
"""

from __future__ import annotations

import hashlib
import zlib


def schedule_seed(base_seed: int, participant_id: str) -> int:
    """A stable 63-bit seed for one participant's schedule: the first 8 bytes of
    ``sha256("<base_seed>:<participant_id>")``, shifted right by one bit."""
    digest = hashlib.sha256(f"{int(base_seed)}:{participant_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def sim_participant_seed(participant_id: str, seed: int | None) -> int:
    """The simulated participant's seed: stable for an id, changed by ``--seed``
    (``crc32(participant_id) xor seed``; no seed counts as 0)."""
    return zlib.crc32(participant_id.encode()) ^ (seed or 0)


def made_up_answer_seed(participant_id: str, field_id: str) -> int:
    """A dry run's stable made-up answer to field ``field_id``: the first 4 bytes of
    ``sha256("<participant_id>:<field_id>")``."""
    return int.from_bytes(hashlib.sha256(f"{participant_id}:{field_id}".encode()).digest()[:4],
                          "big")
