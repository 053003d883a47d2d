"""The operator's live panel: what is happening, at a glance, in an 80x24 terminal.

``render(snapshot)`` is a pure function of one ``Snapshot``; ``LiveDisplay`` runs it in its own
thread at a steady rate, reading ``box.value``. The loop only assigns ``box.value``, so a slow or
frozen display can never delay it. When stdout is not a terminal (a log file, CI), the display
prints one plain line per state change and per second of the run instead.

``python -m orchestrator.commands.panel_svg --svg FILE`` exports the panel for a representative
snapshot; with ``--from-ansi CAPTURE`` it converts a capture of a real terminal instead (the
user guide's screenshot, ``docs/panel.svg``, is a tmux capture of a realtime dry run).
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable, Sequence
from itertools import groupby

import numpy as np
from rich.console import Console, Group, RenderableType
from rich.live import Live
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from orchestrator.operator.snapshot import Snapshot, SnapshotBox
from orchestrator.operator.terminal_watch import is_terminal_loss

PLOT_ROWS = 6
TRACE_WINDOW_S = 5.0
BODY_LINES = 19  # + 2 border lines: the panel is 21 lines, whatever the snapshot holds
_F_H_STYLE = "bold cyan"
_F_R_STYLE = "bold magenta"
_STATUS_STYLE = {"running": "blue", "completed": "green", "aborted": "bold red"}


def render(snapshot: Snapshot, width: int = 80, window_s: float = TRACE_WINDOW_S) -> Panel:
    """The panel for one snapshot: exactly ``BODY_LINES + 2`` lines, ``width`` columns."""
    inner = width - 4  # border and one column of padding each side
    s = snapshot
    lines: list[RenderableType] = [
        _values_line(s),
        _positions_line(s),
        _time_line(s, inner),
        _plot_header(s, window_s),
        *_plot(s.trace, inner, window_s),
        *_pad(_warning_lines(s), 2),
        *_pad(_prompt_lines(s), 3),
        _one_line(Text(s.message or "", style="italic")),
        *_pad(_key_lines(s.keys, inner), 2),
    ]
    assert len(lines) == BODY_LINES
    path = " › ".join(p for p in s.state_path if p) or "waiting"
    style = _STATUS_STYLE.get(s.status, "blue")
    return Panel(
        Group(*lines),
        title=Text(path, style="bold"),
        title_align="left",
        subtitle=Text(f"{s.status.upper()}  t={s.t:7.2f} s", style=style),
        subtitle_align="right",
        border_style=style,
        width=width,
        padding=(0, 1),
    )


def _one_line(text: Text) -> Text:
    text.no_wrap = True
    text.overflow = "ellipsis"
    return text


def _pad(lines: list[RenderableType], n: int) -> list[RenderableType]:
    """Exactly ``n`` lines: a fixed layout does not jump while the operator reads it."""
    return (lines + [Text("")] * n)[:n]


def _fmt_force(f: float | None) -> str:
    return "   —   " if f is None or math.isnan(f) else f"{f:5.1f} N"


def _values_line(s: Snapshot) -> Text:
    t = Text()
    t.append("F_h ", style="dim").append(_fmt_force(s.F_h), style=_F_H_STYLE)
    t.append("   target F_r ", style="dim").append(_fmt_force(s.F_r), style=_F_R_STYLE)
    t.append("   ")
    if s.contact:
        t.append("● contact", style="bold green")
    else:
        t.append("○ no contact", style="dim")
    t.append("   handshakes ", style="dim").append(str(s.handshakes), style="bold")
    return _one_line(t)


def _positions_line(s: Snapshot) -> Text:
    t = Text()
    t.append("q_ref ", style="dim").append(f"{s.q_ref:5d}", style="bold")
    t.append("   q_output ", style="dim").append(f"{s.q_output:5d}", style="bold")
    t.append("   current ", style="dim").append(f"{s.current_ma:4d} mA")
    t.append("   delay ", style="dim").append(f"{s.delay_s * 1000:3.0f} ms")
    return _one_line(t)


def _clock(seconds: float) -> str:
    seconds = max(0.0, seconds)
    return f"{int(seconds // 60)}:{seconds % 60:04.1f}"


def _time_line(s: Snapshot, inner: int) -> RenderableType:
    if s.phase_total_s is None or s.phase_total_s <= 0:
        return _one_line(Text(f"elapsed {_clock(s.phase_elapsed_s)}   (untimed)", style="dim"))
    grid = Table.grid(padding=(0, 1))
    grid.add_column(no_wrap=True)
    grid.add_column(no_wrap=True)
    grid.add_column(no_wrap=True)
    left = Text(f"elapsed {_clock(s.phase_elapsed_s)}", style="dim")
    right = Text(f"remaining {_clock(s.phase_total_s - s.phase_elapsed_s)}", style="bold")
    bar_width = max(10, inner - len(left) - len(right) - 2)
    bar = ProgressBar(
        total=s.phase_total_s, completed=min(s.phase_elapsed_s, s.phase_total_s), width=bar_width
    )
    grid.add_row(left, bar, right)
    return grid


def _plot_header(s: Snapshot, window_s: float) -> Text:
    t = Text()
    t.append("• F_h", style=_F_H_STYLE).append("  ")
    t.append("─ F_r", style=_F_R_STYLE).append("  ")
    t.append("◆ both", style="bold white")
    t.append(f"   last {window_s:g} s", style="dim")
    return _one_line(t)


def _nice_ceiling(value: float) -> float:
    """The y-axis top: 10, 20, 25, 50, ... so the scale does not flicker with every sample."""
    value = max(value, 5.0)
    magnitude = 10 ** math.floor(math.log10(value))
    for step in (1, 2, 2.5, 5, 10):
        if value <= step * magnitude:
            return step * magnitude
    return 10 * magnitude


def _plot(
    trace: Sequence[tuple[float, float, float]], inner: int, window_s: float
) -> list[Text]:
    """F_h and F_r over the last ``window_s`` seconds: PLOT_ROWS rows plus a time axis."""
    label_w = 6
    cols = inner - label_w
    data = np.asarray(trace, dtype=float).reshape(-1, 3)
    if len(data):
        data = data[data[:, 0] >= data[-1, 0] - window_s]
    grid = [[" "] * cols for _ in range(PLOT_ROWS)]
    styles = [[""] * cols for _ in range(PLOT_ROWS)]
    top = _nice_ceiling(float(np.nanmax(data[:, 1:])) if len(data) else 0.0)
    if len(data) >= 2:
        t_end = data[-1, 0]
        times = np.linspace(t_end - window_s, t_end, cols)
        inside = times >= data[0, 0]  # no data yet on the left: leave it blank
        for column, char, style in ((2, "─", _F_R_STYLE), (1, "•", _F_H_STYLE)):
            ok = ~np.isnan(data[:, column])
            if ok.sum() < 2:
                continue
            values = np.interp(times, data[ok, 0], data[ok, column])
            rows = np.clip(np.rint(values / top * (PLOT_ROWS - 1)), 0, PLOT_ROWS - 1)
            for c in np.flatnonzero(inside):
                r = PLOT_ROWS - 1 - int(rows[c])
                both = grid[r][c] != " "
                grid[r][c] = "◆" if both else char
                styles[r][c] = "bold white" if both else style
    lines = []
    for r in range(PLOT_ROWS):
        level = top * (PLOT_ROWS - 1 - r) / (PLOT_ROWS - 1)
        label = f"{level:4.0f} ┤" if r in (0, PLOT_ROWS - 1) else "     │"
        line = Text(label.ljust(label_w), style="dim")
        # one append per run of equal style: a frame costs a few ms, not one call per cell
        for style, run in groupby(zip(styles[r], grid[r], strict=True), key=lambda sc: sc[0]):
            line.append("".join(ch for _, ch in run), style=style or None)
        lines.append(_one_line(line))
    axis = Text(" " * label_w + f"-{window_s:g} s".ljust(cols - 3) + "now", style="dim")
    lines.append(_one_line(axis))
    return lines


def _warning_lines(s: Snapshot) -> list[RenderableType]:
    counters = Text()
    for label, count in (
        ("late ticks", s.late_ticks),
        ("dropped frames", s.dropped_frames),
        ("corrupt frames", s.corrupt_frames),
    ):
        counters.append(f"{label} ", style="dim")
        counters.append(f"{count}   ", style="bold yellow" if count else "dim")
    lines: list[RenderableType] = [_one_line(counters)]
    if s.warnings:
        lines.append(_one_line(Text("⚠ " + " · ".join(s.warnings), style="bold yellow")))
    return lines


def _prompt_lines(s: Snapshot) -> list[RenderableType]:
    if s.prompt is None:
        return []
    lines: list[RenderableType] = [
        _one_line(Text(part, style="bold reverse" if i == 0 else "bold"))
        for i, part in enumerate(s.prompt.splitlines()[:2])
    ]
    if s.answers:
        t = Text("answers ", style="dim")
        for i, a in enumerate(s.answers, start=1):
            t.append(f"Q{i} ", style="dim")
            t.append(f"{a if a is not None else '_'}  ", style="bold" if a is not None else "dim")
        lines.append(_one_line(t))
    return lines


def _key_lines(keys: Sequence[tuple[str, str]], inner: int) -> list[RenderableType]:
    """The keys that work now, packed into two lines; ``x`` first and always there."""
    if not any(k == "x" for k, _ in keys):
        keys = (("x", "EMERGENCY STOP"), *keys)
    lines: list[Text] = [Text()]
    for key, what in keys:
        chunk_len = len(key) + len(what) + 5
        if len(lines[-1]) and len(lines[-1]) + chunk_len > inner:
            lines.append(Text())
        line = lines[-1]
        style = "bold white on red" if key == "x" else "bold reverse"
        line.append(f" {key} ", style=style).append(f" {what}  ")
    return [_one_line(t) for t in lines]


MIN_COLUMNS, MIN_ROWS = 80, 24  # the panel's size; smaller terminals get small_view


def small_view(s: Snapshot, width: int, height: int) -> RenderableType:
    """What a terminal too small for the panel shows instead of a clipped panel: the warning,
    the state and values on as many lines as fit, and the emergency key."""
    lines = [
        Text(f"⚠ terminal {width}x{height}: the panel needs {MIN_COLUMNS}x{MIN_ROWS}; "
             "enlarge the window", style="bold yellow"),
        Text("x = EMERGENCY STOP (opens the hand)", style="bold red"),
        Text(plain_line(s)),
    ]
    return Group(*lines)


def plain_line(s: Snapshot) -> str:
    """One log line for a non-terminal stdout."""
    path = " > ".join(p for p in s.state_path if p) or "waiting"
    f_r = "-" if s.F_r is None else f"{s.F_r:.1f}"
    parts = [
        f"t={s.t:.2f}s [{s.status}] {path}",
        f"F_h={s.F_h:.1f}N F_r={f_r}N q_ref={s.q_ref} q_output={s.q_output}"
        f" contact={int(s.contact)} handshakes={s.handshakes}",
    ]
    if s.phase_total_s is not None:
        parts.append(f"elapsed={s.phase_elapsed_s:.1f}/{s.phase_total_s:.1f}s")
    if s.late_ticks or s.dropped_frames or s.corrupt_frames:
        parts.append(
            f"late={s.late_ticks} dropped={s.dropped_frames} corrupt={s.corrupt_frames}"
        )
    if s.warnings:
        parts.append("warnings: " + "; ".join(s.warnings))
    if s.prompt is not None:
        answers = ",".join("-" if a is None else str(a) for a in s.answers)
        parts.append("prompt: " + s.prompt.replace("\n", " / ") + f" answers={answers}")
    if s.message:
        parts.append(s.message)
    return " | ".join(parts)


class LiveDisplay:
    """Shows ``box.value`` at ``refresh_hz`` from its own thread until ``stop()``.

    ``renderer`` (terminal) and ``formatter`` (plain lines) are hooks: a test injects a renderer
    that blocks to show that the writer of ``box.value`` never waits for the display.
    ``note_text`` (e.g. ``KeyReader``'s property) echoes a note while the operator types it,
    in place of the snapshot's message. ``on_lost(why)`` is called when a write fails
    because the terminal or the pipe behind stdout went away (``operator.terminal_watch``).
    """

    def __init__(
        self,
        box: SnapshotBox,
        *,
        console: Console | None = None,
        refresh_hz: float = 10.0,
        renderer: Callable[[Snapshot], RenderableType] = render,
        formatter: Callable[[Snapshot], str] = plain_line,
        plain: bool | None = None,
        note_text: Callable[[], str | None] | None = None,
        on_lost: Callable[[str], None] | None = None,
    ) -> None:
        if refresh_hz <= 0:
            raise ValueError("refresh_hz must be positive")
        self.box = box
        self.console = console if console is not None else Console()
        self.period_s = 1.0 / refresh_hz
        self.renderer = renderer
        self.formatter = formatter
        self.note_text = note_text
        self.on_lost = on_lost  # a write that fails because the terminal went away
        self.plain = (not self.console.is_terminal) if plain is None else plain
        self.frames = 0  # panels drawn or lines printed
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> LiveDisplay:
        """Start the display thread."""
        if self._thread is not None:
            raise RuntimeError("LiveDisplay already started")
        target = self._run_plain if self.plain else self._run_live
        self._thread = threading.Thread(target=self._guard(target), name="display", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 1.0) -> bool:
        """Stop after one last frame; False when the display thread is stuck (left behind)."""
        self._stop.set()
        if self._thread is None:
            return True
        self._thread.join(timeout_s)
        stuck = self._thread.is_alive()
        if stuck and not self.plain:
            self.console.show_cursor(True)  # Live could not restore it from a frozen thread
        return not stuck

    def __enter__(self) -> LiveDisplay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _guard(self, target: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                target()
            except Exception as exc:  # a broken display must not take the run with it
                self.error = exc
                if self.on_lost is not None and is_terminal_loss(exc):
                    self.on_lost(f"display: {getattr(exc, 'strerror', None) or exc}")

        return run

    def _note(self) -> str | None:
        return self.note_text() if self.note_text is not None else None

    @staticmethod
    def _with_note(snap: Snapshot, note: str | None) -> Snapshot:
        if note is None:
            return snap
        return dataclasses.replace(snap, message=f"note: {note}▏  (Enter stores it, Esc cancels)")

    def _run_live(self) -> None:
        with Live(
            console=self.console,
            auto_refresh=False,
            redirect_stdout=False,  # a frozen display must not trap other threads' prints
            redirect_stderr=False,
            vertical_overflow="crop",
        ) as live:
            shown: tuple[Snapshot, str | None, bool] | None = None
            while True:
                stopping = self._stop.is_set()
                snap, note = self.box.value, self._note()
                size = self.console.size
                small = size.width < MIN_COLUMNS or size.height < MIN_ROWS
                if shown is None or snap is not shown[0] or note != shown[1] or (
                    small != shown[2]
                ):
                    view = self._with_note(snap, note)
                    live.update(small_view(view, size.width, size.height) if small else
                                self.renderer(view), refresh=True)
                    shown = (snap, note, small)
                    self.frames += 1
                if stopping:
                    return
                self._stop.wait(self.period_s)

    def _run_plain(self) -> None:
        last_key: tuple[object, ...] | None = None
        last_t = -math.inf
        while True:
            stopping = self._stop.is_set()
            snap = self._with_note(self.box.value, self._note())
            key = (snap.state_path, snap.status, snap.prompt, snap.answers, snap.message)
            if snap.t < last_t:  # a new run on a fresh clock
                last_t = -math.inf
            if key != last_key or snap.t - last_t >= 1.0:
                self.console.out(self.formatter(snap), highlight=False)
                last_key, last_t = key, snap.t
                self.frames += 1
            if stopping:
                return
            self._stop.wait(self.period_s)


def sample_snapshot() -> Snapshot:
    """A representative mid-trial snapshot of the user study (docs screenshot, tests)."""
    rate = 100
    ts = np.arange(0, 6, 1 / rate)
    # one finished handshake, then a second one still going on "now"
    first = np.clip((ts - 0.4) / 2.8, 0, 1)
    second = np.clip((ts - 4.1) / 2.8, 0, 1)
    f_h = 24 * np.sin(first * np.pi) + 24 * np.sin(second * np.pi)
    f_r = np.where(f_h > 0.1, (17.4 + f_h) / 2, 0.0)  # C4: (F_int + F_h) / 2
    t0 = 41.0
    trace = tuple((t0 + t, float(h), float(r)) for t, h, r in zip(ts, f_h, f_r, strict=True))
    return Snapshot(
        t=t0 + 6,
        state_path=("study", "trial 7/15", "C4", "handshaking"),  # a phase named study
        phase="study",
        trial_index=7,
        trial_count=15,
        controller="C4",
        F_h=round(float(f_h[-1]), 2),
        F_r=round(float(f_r[-1]), 2),
        q_ref=10870,
        q_output=10690,
        current_ma=212,
        contact=True,
        handshakes=4,
        phase_elapsed_s=47.0,
        phase_total_s=120.0,
        delay_s=0.12,
        late_ticks=2,
        warnings=("F_h near its limit",),
        keys=(
            ("x", "EMERGENCY STOP"),
            ("e", "end trial"),
            ("o", "note"),
            ("p", "pause after this trial"),
        ),
        trace=trace,
    )
