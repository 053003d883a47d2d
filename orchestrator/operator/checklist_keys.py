"""The pre-run checklist at the terminal, one key per answer, read by the panel's own
``KeyReader``: ``y``/Enter confirms, ``n`` refuses, ``x`` stops at the key press (the reader
acts on the byte, no Enter needed), Ctrl-C interrupts. The terminal is restored on every way
out, as during the run."""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import IO, Any

from orchestrator.operator.inputs import OperatorEvent, OperatorInput
from orchestrator.operator.keys import Binding, KeyReader

# "confirm" confirms the item; "quit" refuses it (no other event kind means "no")
CHECKLIST_KEYMAP: Mapping[str, Binding] = {
    "enter": ("confirm", None),
    "y": ("confirm", None),
    "c": ("confirm", None),
    "n": ("quit", None),
}
PROMPT = "(y/Enter = yes, n = no, x = stop)"


class _Answers(OperatorInput):
    """The reader's events, with a wake-up for the thread waiting on the operator."""

    def __init__(self) -> None:
        super().__init__()
        self.arrived = threading.Event()
        self.on_emergency(lambda reason, source: self.arrived.set())

    def put(self, event: OperatorEvent) -> None:
        super().put(event)
        self.arrived.set()


class KeyAnswers:
    """``ask()`` waits for one answer key; ``with`` starts and stops the reader."""

    def __init__(self, stream: IO[Any] | int) -> None:
        self.inputs = _Answers()
        self.reader = KeyReader(self.inputs, stream=stream, keymap=CHECKLIST_KEYMAP,
                                prompt_keymap={})

    def __enter__(self) -> KeyAnswers:
        self.reader.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.reader.stop()

    def ask(self) -> str:
        """``yes``, ``no``, ``x`` (emergency), or ``eof`` when the terminal went away."""
        while True:
            if self.inputs.emergency_reason is not None:
                return "x"
            for event in self.inputs.drain():
                return "yes" if event.kind == "confirm" else "no"
            if not self.reader.running:
                return "x" if self.inputs.emergency_reason is not None else "eof"
            # woken by a key; the timeout only notices a reader that died (EOF, hang-up)
            self.inputs.arrived.wait(0.2)
            self.inputs.arrived.clear()
