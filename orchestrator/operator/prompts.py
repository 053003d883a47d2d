"""The Likert questionnaire of the user study (thesis ch. 6) as a pure state machine.

The orchestrator feeds it the operator's ``answer``/``correct``/``confirm`` events and shows
``text()`` and ``answers`` on the panel. Nothing here does I/O, so a test can walk through a
whole questionnaire without a terminal. An invalid action never raises: it is ignored and
``message`` says why, so a stray key cannot crash a trial.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from orchestrator.spec.questions import THESIS_QUESTIONS, Question

# Thesis ch. 6: the five questions and what 1 and 7 mean.
DEFAULT_QUESTIONS: tuple[Question, ...] = tuple(Question(**q) for q in THESIS_QUESTIONS)


def as_question(item: Question | Mapping[str, Any]) -> Question:
    """A Question from a Question or a protocol mapping ``{id, text, low, high}``."""
    if isinstance(item, Question):
        return item
    return Question(str(item["id"]), str(item["text"]), str(item["low"]), str(item["high"]))


class Questionnaire:
    """Answers to ``questions`` on a 1..``scale`` scale, correctable until confirmed.

    The cursor ``index`` is the question being asked; ``answer`` fills it and moves on,
    ``correct`` goes back one and clears that answer, ``confirm`` is accepted only once every
    question has an answer and makes the questionnaire ``complete`` (read-only from then on).
    """

    def __init__(
        self,
        questions: Iterable[Question | Mapping[str, Any]] = DEFAULT_QUESTIONS,
        scale: int = 7,
    ) -> None:
        self.questions: tuple[Question, ...] = tuple(as_question(q) for q in questions)
        if not self.questions:
            raise ValueError("a questionnaire needs at least one question")
        if scale < 2:
            raise ValueError(f"scale must be at least 2, got {scale}")
        self.scale = scale
        self._answers: list[int | None] = [None] * len(self.questions)
        self.pending: int | None = None  # a first digit on a 10- or 11-point scale
        self.index = 0
        self.complete = False
        self.message: str | None = None

    @property
    def answers(self) -> tuple[int | None, ...]:
        """The answers so far, None where a question is not answered yet."""
        return tuple(self._answers)

    @property
    def current(self) -> Question | None:
        """The question being asked, or None when all are answered."""
        return self.questions[self.index] if self.index < len(self.questions) else None

    @property
    def awaiting_confirm(self) -> bool:
        """True when every question has an answer and the operator must confirm."""
        return not self.complete and self.index >= len(self.questions)

    def answer(self, k: Any, whole: bool = False) -> bool:
        """Record ``k`` for the current question and move on; False (with a message) if invalid.

        On a scale of 10 or 11 points a key gives one digit (``whole=False``): ``1`` waits for
        a second digit or for Enter (:meth:`confirm`). ``whole=True`` takes ``k`` as the
        whole answer (a script, the dry run's operator)."""
        if self.complete:
            return self._refuse("questionnaire already confirmed")
        if self.awaiting_confirm:
            return self._refuse("all answered: confirm, or correct to change the last answer")
        value = _as_int(k)
        if value is not None and not whole and self.scale >= 10 and 0 <= value <= 9:
            # one key per digit: 1 may begin 10 or 11, so it waits for a second digit or Enter
            typed = self.pending * 10 + value if self.pending is not None else value
            if self.pending is None and value * 10 <= self.scale and value != 0:
                self.pending = value
                self.message = f"{value}: next digit, or Enter for {value}"
                return True
            self.pending = None
            value = typed
        if value is None or not 1 <= value <= self.scale:
            self.pending = None
            return self._refuse(f"ignored {k!r}: answers are 1..{self.scale}")
        self._answers[self.index] = value
        self.index += 1
        self.message = None
        return True

    def correct(self) -> bool:
        """Go back one question and clear its answer; False (with a message) if at the start."""
        if self.complete:
            return self._refuse("questionnaire already confirmed")
        if self.pending is not None:  # Backspace drops a digit still being typed
            self.pending = None
            self.message = None
            return True
        if self.index == 0:
            return self._refuse("nothing to correct")
        self.index -= 1
        self._answers[self.index] = None
        self.message = None
        return True

    def confirm(self) -> bool:
        """Accept the answers; False (with a message) while a question is unanswered."""
        if self.complete:
            return self._refuse("questionnaire already confirmed")
        if self.pending is not None:  # Enter after a lone first digit: that digit is the answer
            value, self.pending = self.pending, None
            return self.answer(value, whole=True)
        if not self.awaiting_confirm:
            missing = len(self.questions) - self.index
            return self._refuse(f"{missing} question(s) still to answer")
        self.complete = True
        self.message = None
        return True

    def as_dict(self) -> dict[str, int | None]:
        """Answers by question id (the columns of the phase's responses file)."""
        return {q.id: a for q, a in zip(self.questions, self._answers, strict=True)}

    def text(self) -> str:
        """The current question with its scale labels, or the confirm prompt."""
        if self.complete:
            return "Answers confirmed."
        q = self.current
        if q is None:
            given = "  ".join(f"{qid}={a}" for qid, a in self.as_dict().items())
            return f"{given}\nEnter/c confirm · Backspace correct"
        n = len(self.questions)
        return (
            f"{q.id} ({self.index + 1}/{n}): {q.text}\n"
            f"1 = {q.low} … {self.scale} = {q.high}"
        )

    def keys(self) -> tuple[tuple[str, str], ...]:
        """The keys that work now, for the panel's key line."""
        if self.complete:
            return ()
        keys: list[tuple[str, str]] = []
        if self.current is not None:
            keys.append((f"1-{self.scale}" if self.scale <= 9 else "0-9 (1 then Enter = 1)",
                         "answer"))
        if self.index > 0:
            keys.append(("Bksp", "correct"))
        if self.awaiting_confirm:
            keys.append(("Enter/c", "confirm"))
        return tuple(keys)

    def _refuse(self, why: str) -> bool:
        self.message = why
        return False


def _as_int(k: Any) -> int | None:
    """An int from an int or a string of ASCII digits; None for anything else (bools included).

    ``str.isdigit`` is not enough: it is true for '²' or '①', which ``int()`` refuses, and a
    keyboard layout can send those from the digit row."""
    if isinstance(k, bool):
        return None
    if isinstance(k, int):
        return k
    if isinstance(k, str):
        text = k.strip()
        if text.isascii() and text.isdigit():
            return int(text)
    return None

