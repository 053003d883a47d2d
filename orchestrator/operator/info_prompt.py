"""The participant-information prompt of ``handshake run`` and ``study next``: the protocol's
fields not given with ``--info``, asked one by one at the terminal before any port opens.

``x`` (alone, then Enter) and Ctrl-C work here as on every other screen: each ends the command
with one line, its exit code, and nothing started; Ctrl-D ends the input (exit 2, naming the
``--info`` that would give the field). A refused answer is asked again, saying why.
"""

from __future__ import annotations

import os
import select
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import TextIO

from orchestrator.core.errors import LaunchError
from orchestrator.core.exit_codes import ExitCode
from orchestrator.spec.participant_info import InfoError, InfoField

WHERE = "at the participant information; nothing was started"
POLL_S = 0.1


def read_line(prompt: str) -> str:
    """``input()`` for a terminal that Ctrl-C always interrupts: the kernel may hand SIGINT to
    any thread (numpy's BLAS threads exist by now), and then a main thread blocked in read()
    would never see it. Polling lets the interpreter raise KeyboardInterrupt within POLL_S."""
    print(prompt, end="", flush=True)
    fd = sys.stdin.fileno()
    while not select.select([fd], [], [], POLL_S)[0]:
        pass
    data = os.read(fd, 4096)  # a canonical-mode terminal returns one line per read
    if not data:
        raise EOFError
    return data.decode(errors="replace").rstrip("\r\n")


def ask_missing(fields: Sequence[InfoField], given: Mapping[str, str],
                ask: Callable[[str], str] = read_line, out: TextIO | None = None) -> dict[str, str]:
    """``given`` plus an answer for every field it lacks, as typed (``collect`` checks them
    again); LaunchError for ``x`` (3), Ctrl-C (130) and Ctrl-D (2)."""
    out = out if out is not None else sys.stderr
    answers = dict(given)
    current: InfoField | None = None
    try:
        for current in (f for f in fields if f.id not in given):
            answers[current.id] = _ask_one(current, ask, out)
    except KeyboardInterrupt:
        print(file=out, flush=True)  # the ^C the terminal echoed ends the prompt's line
        raise LaunchError(f"not started: interrupted (Ctrl-C) {WHERE}",
                          ExitCode.INTERRUPTED) from None
    except EOFError:
        print(file=out, flush=True)
        field = current.id if current is not None else "ID"
        raise LaunchError(f"not started: the participant information ended (Ctrl-D) at "
                          f"{field}; give it with --info {field}=VALUE",
                          ExitCode.BAD_INPUT) from None
    return answers


def _ask_one(field: InfoField, ask: Callable[[str], str], out: TextIO) -> str:
    """One field's answer, asked until it is accepted; LaunchError (3) for a lone ``x``."""
    hint = f" [{' / '.join(field.choices)}]" if field.choices else ""
    while True:
        answer = ask(f"{field.label}{hint}: ")
        if answer.strip().lower() == "x":
            raise LaunchError(f"not started: x pressed {WHERE}", ExitCode.EMERGENCY)
        try:
            field.check(answer)
        except InfoError as exc:
            print(f"  {exc}; type it again (x stops)", file=out, flush=True)
            continue
        return answer
