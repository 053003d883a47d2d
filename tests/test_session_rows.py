"""TrialWriter.write's fast row formatting gives exactly the bytes csv.writer gives."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.base import SensorSample
from orchestrator.control.clock import VirtualClock
from orchestrator.control.loop import TickRecord
from orchestrator.control.modes import TickInputs
from orchestrator.recording.session import CLOCK_COLUMNS, TRIAL_COLUMNS, TrialWriter

floats = st.floats(allow_nan=False, allow_infinity=False, width=64)
ints = st.integers(-40000, 40000)
counts = st.integers(0, 1023)
text = st.text(min_size=1, max_size=12)


def csv_row(values: list) -> str:
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow(["" if v is None else v for v in values])
    return out.getvalue()


@settings(max_examples=200, deadline=None)
@given(fsr=st.tuples(floats, floats, floats), q=ints, q_ref=ints, t=floats, F_h=floats,
       contact=st.booleans(), F_r=st.none() | floats, current=ints,
       raw=st.none() | st.tuples(counts, counts, counts), seq=st.integers(0, 2**40),
       phase=text, trial=st.integers(1, 99), controller=st.none() | text,
       extra=st.lists(floats | ints | text, max_size=2), clocked=st.booleans(),
       board_us=st.integers(0, 2**40), t_sample=st.none() | floats)
def test_a_tick_row_is_what_csv_writer_writes(tmp_path_factory, fsr, q, q_ref, t, F_h, contact,
                                              F_r, current, raw, seq, phase, trial, controller,
                                              extra, clocked, board_us, t_sample) -> None:
    path: Path = tmp_path_factory.mktemp("rows") / "trial.csv"
    extra_cols = [f"x{i}" for i in range(len(extra))] + (CLOCK_COLUMNS if clocked else [])
    sample = None if raw is None else SensorSample(raw, seq, board_us, t, t_sample)
    inp = TickInputs(t, sample, fsr, F_h, 0.0, contact, q, current)
    with TrialWriter(path, [*TRIAL_COLUMNS, *extra_cols], clock=VirtualClock()) as w:
        w.write(TickRecord(inp, q_ref, F_r, None, 0.0), phase=phase, trial=trial,
                controller=controller, extra=extra)
    expected = csv_row([*TRIAL_COLUMNS, *extra_cols]) + csv_row([
        *fsr, q, q_ref, t, F_h, int(contact), F_r, current,
        *(("",) * 3 if raw is None else raw), "" if raw is None else seq,
        phase, trial, controller or "", *extra,
        *(() if not clocked else ("", "") if raw is None else (
            board_us / 1e6, t if t_sample is None else t_sample)),
    ])
    assert path.read_bytes().decode("utf-8") == expected
