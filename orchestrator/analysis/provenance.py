"""What an analysis used: the sessions (and the ones skipped, with why), an original-rig
tree's experiments, unreadable files, dropped rows and impossible columns."""

from __future__ import annotations

from orchestrator.analysis import handshakes, legacy, rules, selection
from orchestrator.analysis.dataset import Dataset
from orchestrator.analysis.errors import natural_key


def sessions_table(data: Dataset) -> list[dict]:
    """participant, protocol, status, trials, q0 of every session used."""
    per: dict[str, int] = {}
    for t in data.trials:
        per[str(t.path.parent)] = per.get(str(t.path.parent), 0) + 1
    return [{"participant": s.participant, "protocol": selection.label(
                selection.protocol_of(s.manifest)),
             "status": str(s.manifest.get("status") or "unknown"),
             "trials": per.get(str(s.path), 0), "q0": s.manifest.get("q0"),
             "session": str(s.path)} for s in data.sessions]


def skipped_sessions_table(data: Dataset) -> list[dict]:
    """The sessions left out, each with the reason."""
    return [{"participant": s.participant, "session": str(s.path), "reason": why}
            for s, why in data.skipped_sessions]


def read_table(data: Dataset) -> list[dict]:
    """An original-rig tree: experiment, files, rows, rows flagged (read as recorded: a
    closure outside the hand's range), skipped files."""
    inv = data.inventory
    if inv is None:
        return []
    unreadable = {p for p, _ in data.unreadable}
    rows = []
    for name in legacy.EXPERIMENTS:
        if name == legacy.Q0_SEARCH:
            files = inv.q0_search
            n_rows = sum(data.q0_search_rows.values())
            flagged = 0
        else:
            files = [p for p, _ in inv.trials] if name == legacy.TRIALS else inv.delays
            mine = [t for t in data.trials if t.experiment == name]
            n_rows = sum(t.n_rows for t in mine)
            flagged = sum(n for t in mine for n in t.flagged.values())
        rows.append({"experiment": name, "files": len(files) - len(unreadable & set(files)),
                     "rows": n_rows, "flagged": flagged,
                     "skipped": len(unreadable & set(files))})
    classified = {p for p, _ in inv.trials} | set(inv.delays) | set(inv.q0_search)
    rows.append({"experiment": "other files", "files": 0, "rows": 0, "flagged": 0,
                 "skipped": len({p for p, _ in inv.skipped} | (unreadable - classified))})
    return rows


def skipped_files_table(data: Dataset) -> list[dict]:
    """Files not read: stray files of an original-rig tree and unreadable ones, each once
    (a stray file that is unreadable too is listed with why it cannot be read)."""
    unreadable = {p for p, _ in data.unreadable}
    out = [{"file": str(p), "reason": why} for p, why in
           (data.inventory.skipped if data.inventory else []) if p not in unreadable]
    out += [{"file": str(p), "reason": why} for p, why in data.unreadable]
    return out


def trials_by_experiment(data: Dataset) -> dict[str, int]:
    """Recordings read per experiment (an original-rig tree's) or per phase kind."""
    out: dict[str, int] = {}
    for t in data.trials:
        name = t.experiment or t.kind or "unknown kind"
        out[name] = out.get(name, 0) + 1
    order = {name: i for i, name in enumerate(legacy.EXPERIMENTS)}
    return dict(sorted(out.items(), key=lambda kv: (order.get(kv[0], len(order)), kv[0])))


def dropped_rows_table(data: Dataset) -> list[dict]:
    """Rows dropped for impossible values (--keep-going), per file and reason."""
    return [{"file": str(t.path), "reason": why, "rows": n}
            for t in data.trials for why, n in t.dropped.items()]


def flagged_rows_table(data: Dataset) -> list[dict]:
    """Rows read as recorded although a value is outside the device's range (the original
    rig's unclamped references), per file and reason, with the values' extent."""
    return [{"file": str(t.path), "reason": why, "rows": n}
            for t in data.trials for why, n in t.flagged.items()]


def flags_table(data: Dataset) -> list[dict]:
    """Constant, physically impossible columns: each flag once, with how many files hold it
    and the first of them."""
    rows: dict[tuple[str, str], dict] = {}
    for t in data.trials:
        for f in t.flags:
            key = (t.experiment or t.kind, f)
            row = rows.setdefault(key, {"experiment": key[0], "flag": f, "files": 0,
                                        "first_file": str(t.path)})
            row["files"] += 1
    return list(rows.values())


def delay_test(data: Dataset, r: rules.Rules) -> tuple[list[dict], dict] | None:
    """The original rig's delay-preference files, per participant and file, apart from
    the controllers: handshakes, durations and F_h under the same rules."""
    trials = [t for t in data.trials if t.experiment == legacy.DELAY_TEST]
    if not trials:
        return None
    hs = [rules.apply(handshakes.segment(t), r) for t in trials]
    rows = [{"participant": h.trial.participant, "file": h.trial.path.name,
             **rules.summarise([h], r)}
            for h in sorted(hs, key=lambda h: (natural_key(h.trial.participant),
                                               h.trial.index))]
    constant = all(any("constant" in f for f in t.flags) for t in trials)
    return rows, {**rules.summarise(hs, r), "files": len(trials),
                  "fifth_column_constant": constant}


def left_out(data: Dataset, summary: dict, command: str = "handshake analyze") -> list[str]:
    """What --keep-going left out (files, report sections, rows), as lines for stderr; none
    when nothing was (the command then exits 0, else 1)."""
    dropped = [(t.path, f"{sum(t.dropped.values())} row(s) dropped: "
                + ", ".join(f"{n} {why}" for why, n in t.dropped.items()))
               for t in data.trials if t.dropped]
    sections = summary.get("skipped_sections", [])
    if not (data.unreadable or dropped or sections):
        return []
    return [f"{command}: --keep-going left out {len(data.unreadable)} file(s), "
            f"{len(sections)} report section(s) and dropped rows in {len(dropped)} file(s):",
            *(f"  skipped {path}: {why}" for path, why in data.unreadable),
            *(f"  skipped a report section: {sec['file']}: {sec['reason']}" for sec in sections),
            *(f"  {path}: {why}" for path, why in dropped)]
