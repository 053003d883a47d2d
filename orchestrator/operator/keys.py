"""The key reader: one thread turns key presses into ``OperatorEvent``s; ``x`` stops at once.

The terminal is put in cbreak mode (no echo, no line buffering, but ISIG kept so Ctrl-C still
arrives as SIGINT for the orchestrator to handle) and restored on every way out: ``stop()``,
leaving the ``with`` block (exceptions included), the reader thread dying, and ``atexit``.

``x`` (either case) is never queued: the reader calls ``inputs.emergency()`` from its own thread
as soon as the bytes arrive — before it decodes anything else in the same read, in every mode,
including while a note is being typed (so a note cannot contain the letter x).

With ``on_lost`` (the run's reader) a terminal that goes away is reported, not just left:
EOF or EIO on the keys, or the run found in the background (where no key reaches it), call
``on_lost(why)``, which takes the emergency path. After a stop and continue (SIGSTOP, ``fg``)
single-key mode is put back (``reapply_mode``), as a shell leaves the terminal in line mode.
"""

from __future__ import annotations

import atexit
import codecs
import os
import select
import sys
import termios
import threading
import tty
from collections.abc import Callable, Iterable, Mapping
from typing import IO, Any

from orchestrator.operator import signals
from orchestrator.operator.inputs import OperatorEvent, OperatorInput
from orchestrator.operator.snapshot import SnapshotBox

Binding = tuple[str, Any]  # (OperatorEvent kind, value)

EMERGENCY_KEYS = frozenset({"x", "X"})
_EMERGENCY_BYTES = (b"x", b"X")
_NOTE = "note"


def make_keymap(
    coarse_step: int = 500, fine_step: int = 100, delay_step_s: float = 0.01
) -> dict[str, Binding]:
    """The default key -> event map, with the jog and delay steps of the running phase.

    Jog values are signed ticks (positive closes the hand). ``o`` has no value: it starts a
    note line, sent as one ``note`` event when Enter ends it.
    """
    return {
        "enter": ("start", None),
        "n": ("start", None),
        "e": ("end_trial", None),
        "[": ("jog", -coarse_step),
        "]": ("jog", coarse_step),
        "{": ("jog", -fine_step),
        "}": ("jog", fine_step),
        "down": ("jog", -coarse_step),
        "up": ("jog", coarse_step),
        "left": ("jog", -fine_step),
        "right": ("jog", fine_step),
        "c": ("confirm", None),
        "+": ("delay", delay_step_s),
        "=": ("delay", delay_step_s),  # '+' without shift on most layouts
        "-": ("delay", -delay_step_s),
        "p": ("pause", None),
        "r": ("resume", None),
        "o": (_NOTE, None),
        **{str(k): ("answer", k) for k in range(10)},  # scales up to 9 points, or 2 digits
        "backspace": ("correct", None),
        "s": ("suspend", None),
        "q": ("quit", None),
    }


DEFAULT_KEYMAP: Mapping[str, Binding] = make_keymap()


def phase_keymaps(protocol: Any) -> dict[str, Mapping[str, Binding]]:
    """One keymap per phase name whose steps differ from the defaults: a calibrate_q0 phase
    jogs by its own ``coarse_step``/``fine_step``, a delay_preference phase moves the delay by
    its ``step_s``, so ``]`` closes by what the panel says it does."""
    maps: dict[str, Mapping[str, Binding]] = {}
    for phase in getattr(protocol, "phases", ()):
        steps: dict[str, Any] = {}
        for attr, arg, kind in (("coarse_step", "coarse_step", int),
                                ("fine_step", "fine_step", int),
                                ("step_s", "delay_step_s", float)):
            value = getattr(phase, attr, None)
            if value is not None:
                steps[arg] = kind(value)
        if steps:  # the rest keep make_keymap's defaults
            maps[phase.name] = make_keymap(**steps)
    return maps


# While a prompt or the questionnaire waits, Enter confirms instead of starting the next step.
DEFAULT_PROMPT_KEYMAP: Mapping[str, Binding] = {"enter": ("confirm", None)}

# What the panel's key line says for each event kind (the orchestrator picks the kinds valid now).
KEY_HELP: Mapping[str, tuple[str, str]] = {
    # the one table the panel's key line is built from (operator/panel_state.keys_for)
    "emergency": ("x", "EMERGENCY STOP (opens the hand)"),
    "start": ("Enter", "start the trial"),
    "pause_resume": ("p / r", "pause / resume"),
    "retry": ("c", "confirm: participant ready, redo the trial"),
    "end_trial": ("e", "end trial"),
    "jog": ("[ ] { } ←→↑↓", "jog open/close"),
    "confirm": ("c/Enter", "confirm"),
    "delay": ("+/-", "delay"),
    "pause": ("p", "pause"),
    "resume": ("r", "resume"),
    "note": ("o", "operator note"),
    "answer": ("0-9", "answer"),
    "correct": ("Bksp", "correct"),
    "suspend": ("s", "suspend the trial (participant pulled out)"),
    "quit": ("q", "quit"),
}


def key_help(kinds: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """``Snapshot.keys`` for the event kinds that work now, ``x`` (emergency) always first."""
    return (KEY_HELP["emergency"],) + tuple(KEY_HELP[k] for k in kinds
                                            if k in KEY_HELP and k != "emergency")


class KeyDecoder:
    """Text from a terminal -> key names ('a', 'enter', 'backspace', 'escape', 'up', ...).

    Escape sequences may be split across reads: a trailing ESC waits for the next ``feed`` or
    for ``flush()`` (the caller's timeout), which turns a lone ESC into 'escape'.
    """

    _FINALS = {"A": "up", "B": "down", "C": "right", "D": "left", "H": "home", "F": "end"}
    _TILDE = {"2": "insert", "3": "delete", "5": "pageup", "6": "pagedown"}

    def __init__(self) -> None:
        self._pending = ""
        self._last_cr = False

    def feed(self, text: str) -> list[str]:
        """Keys completed by ``text``."""
        buf = self._pending + text
        self._pending = ""
        keys: list[str] = []
        i = 0
        while i < len(buf):
            ch = buf[i]
            if ch == "\x1b":
                end, key = self._escape(buf, i)
                if end is None:  # incomplete: wait for more bytes
                    self._pending = buf[i:]
                    break
                if key:
                    keys.append(key)
                i = end
                self._last_cr = False
                continue
            i += 1
            if ch == "\n" and self._last_cr:  # CR LF is one Enter
                self._last_cr = False
                continue
            self._last_cr = ch == "\r"
            if ch in "\r\n":
                keys.append("enter")
            elif ch in "\x7f\x08":
                keys.append("backspace")
            elif ch == "\t":
                keys.append("tab")
            elif ch >= " ":
                keys.append(ch)
            # other control characters are not keys we use
        return keys

    def flush(self) -> list[str]:
        """Give up waiting for the rest of an escape sequence."""
        if not self._pending:
            return []
        rest, self._pending = self._pending[1:], ""
        return ["escape", *self.feed(rest)]

    def _escape(self, buf: str, i: int) -> tuple[int | None, str | None]:
        """(index after the sequence, key name or None to drop it); (None, None) if incomplete."""
        if i + 1 >= len(buf):
            return None, None
        intro = buf[i + 1]
        if intro not in "[O":
            return i + 1, "escape"  # ESC then a normal key (Alt+key): both count
        j = i + 2
        while j < len(buf) and buf[j] in "0123456789;":
            j += 1
        if j >= len(buf):
            return None, None
        final, params = buf[j], buf[i + 2 : j]
        if final == "~":
            return j + 1, self._TILDE.get(params.split(";")[0])
        return j + 1, self._FINALS.get(final)


class KeyReader:
    """Reads single keys from ``stream`` in a thread and feeds ``inputs``.

    ``keymap`` (and ``prompt_keymap`` while a prompt is shown) may be replaced at any time,
    e.g. with ``make_keymap(coarse_step, fine_step)`` when a phase with other jog steps starts;
    ``phase_keymaps`` (see :func:`phase_keymaps`) does that by itself, picking the map of the
    phase named in ``box.value.phase``. A prompt is active when ``prompting`` is set or
    ``box.value.prompt`` is not None.
    """

    def __init__(
        self,
        inputs: OperatorInput,
        *,
        stream: IO[Any] | int = sys.stdin,
        keymap: Mapping[str, Binding] = DEFAULT_KEYMAP,
        prompt_keymap: Mapping[str, Binding] = DEFAULT_PROMPT_KEYMAP,
        box: SnapshotBox | None = None,
        poll_s: float = 0.05,
        phase_keymaps: Mapping[str, Mapping[str, Binding]] | None = None,
        on_lost: Callable[[str], None] | None = None,
    ) -> None:
        self.inputs = inputs
        self.on_lost = on_lost
        self.keymap = keymap
        self.phase_keymaps = dict(phase_keymaps or {})
        self.prompt_keymap = prompt_keymap
        self.box = box
        self.prompting = False
        self.poll_s = poll_s
        self.errors: list[BaseException] = []  # what a handler raised; the reader keeps going
        self.ignored = 0  # keys that mean nothing now
        self._fd = stream if isinstance(stream, int) else stream.fileno()
        self._note: str | None = None
        self._saved: list[Any] | None = None
        self._restore_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # lifecycle -------------------------------------------------------------------------------

    def start(self) -> KeyReader:
        """Enter cbreak mode (when the stream is a terminal) and start the reader thread."""
        if self._thread is not None:
            raise RuntimeError("KeyReader already started")
        if os.isatty(self._fd):
            self._saved = termios.tcgetattr(self._fd)
            atexit.register(self.restore_terminal)
            # clears ECHO and ICANON, keeps ISIG (Ctrl-C stays SIGINT); TCSAFLUSH drops keys
            # typed before the run started, so a stray Enter cannot start a phase
            tty.setcbreak(self._fd, termios.TCSAFLUSH)
            signals.add_continue_listener(self.reapply_mode)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="key-reader", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop the thread (within ``poll_s``) and restore the terminal."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self.restore_terminal()

    def restore_terminal(self) -> None:
        """Put the terminal settings back as they were before ``start()``; idempotent."""
        with self._restore_lock:
            saved, self._saved = self._saved, None
        if saved is None:
            return
        atexit.unregister(self.restore_terminal)
        signals.remove_continue_listener(self.reapply_mode)
        try:
            termios.tcsetattr(self._fd, termios.TCSANOW, saved)
        except termios.error:  # the terminal is gone (closed pty): nothing left to restore
            pass

    def reapply_mode(self) -> None:
        """Single-key mode again (after SIGCONT: ``fg`` leaves the terminal in line mode)."""
        with self._restore_lock:
            if self._saved is None:
                return
            try:
                tty.setcbreak(self._fd, termios.TCSANOW)
            except termios.error:  # the terminal is gone: the reader reports it
                pass

    @property
    def running(self) -> bool:
        """True while the reader thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def note_text(self) -> str | None:
        """The note being typed (for the panel), or None when no note is open."""
        return self._note

    def __enter__(self) -> KeyReader:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # the reader thread -----------------------------------------------------------------------

    def _run(self) -> None:
        decoder = KeyDecoder()
        utf8 = codecs.getincrementaldecoder("utf-8")(errors="replace")
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([self._fd], [], [], self.poll_s)
                if not ready:
                    for key in decoder.flush():
                        self._dispatch(key)
                    if self.on_lost is not None and self._in_background():
                        self._lost("the run is in the background, where no key reaches it")
                        return
                    continue
                try:
                    data = os.read(self._fd, 1024)
                except OSError as exc:  # EIO: the terminal hung up (or we are in the background)
                    self._lost("the run is in the background, where no key reaches it"
                               if self._in_background() else f"keys: {exc.strerror or exc}")
                    return
                if not data:
                    self._lost("keys: end of input")
                    return
                if any(b in data for b in _EMERGENCY_BYTES):
                    self._emergency()  # before anything else that arrived with it
                for key in decoder.feed(utf8.decode(data)):
                    self._dispatch(key)
        finally:
            self.restore_terminal()

    def _lost(self, why: str) -> None:
        if self.on_lost is None:
            return
        try:
            self.on_lost(why)
        except Exception as exc:  # noqa: BLE001 - recorded like a handler's failure
            self.errors.append(exc)

    def _in_background(self) -> bool:
        """True when this process's group is not the terminal's foreground group."""
        try:
            return os.tcgetpgrp(self._fd) != os.getpgrp()
        except OSError:  # not our controlling terminal, or gone: no job control to ask
            return False

    def _emergency(self) -> None:
        try:
            self.inputs.emergency("operator pressed x", "operator")
        except Exception as exc:  # a failing handler must not silence the next x
            self.errors.append(exc)

    def _dispatch(self, key: str) -> None:
        if key in EMERGENCY_KEYS:
            return  # already acted on when the bytes arrived
        try:
            if self._note is not None:
                self._edit_note(key)
                return
            binding = self._binding(key)
            if binding is None:
                self.ignored += 1
                return
            kind, value = binding
            if kind == _NOTE and value is None:
                self._note = ""
                return
            self.inputs.put(OperatorEvent(kind, value, "operator", {"key": key}))
        except Exception as exc:  # e.g. a bad custom keymap entry: record it, keep reading
            self.errors.append(exc)

    def _binding(self, key: str) -> Binding | None:
        name = key.lower() if len(key) == 1 else key
        snap = self.box.value if self.box is not None else None
        if self.prompting or (snap is not None and snap.prompt is not None):
            binding = self.prompt_keymap.get(name)
            if binding is not None:
                return binding
        keymap = self.keymap
        if snap is not None and self.phase_keymaps:
            keymap = self.phase_keymaps.get(snap.phase, keymap)
        return keymap.get(name)

    def _edit_note(self, key: str) -> None:
        assert self._note is not None
        if key == "enter":
            text, self._note = self._note.strip(), None
            if text:
                self.inputs.put(OperatorEvent("note", text, "operator", {"key": "o"}))
        elif key == "escape":
            self._note = None
        elif key == "backspace":
            self._note = self._note[:-1]
        elif len(key) == 1:
            self._note += key
