"""``handshake calibrate fsr FILE...`` and ``handshake calibrate force-map SESSION...``: fit
the cubic through the origin and print it; with ``--rig FILE`` the fit is written into the rig
profile (atomically, comments kept) and the fit it replaces moves to the profile's
``history:`` with its source (docs/rig.md)."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the two calibrations."""
    sub = parser.add_subparsers(dest="what", metavar="WHAT", required=True)
    fsr = sub.add_parser("fsr", help="FSR sum (gram-force) -> load-cell force in N (2.6)")
    fsr.add_argument("files", nargs="+", type=Path, metavar="FILE",
                     help="CSVs with load_cell_N and FSR1_raw,FSR2_raw (or fsr_sum, FSR1,FSR2), "
                     "or session folders holding FSR calibration trials")
    fsr.add_argument("--rm-ohm", type=float, default=3300.0, help="divider resistor (ohm)")
    fsr.add_argument("--noise-counts", type=int, default=3, help="counts read as 0")
    fm = sub.add_parser("force-map", help="F_r (N) -> q_ref - q0 (ticks) from pseudorandom "
                        "sessions (4.5)")
    fm.add_argument("files", nargs="+", type=Path, metavar="SESSION",
                    help="session folders (or their trial CSVs) with pseudorandom trials")
    fm.add_argument("--tw", type=float, default=1.0, help="transient window TW (s)")
    for p in (fsr, fm):
        p.add_argument("--plot", type=Path, default=None,
                       help="residual plot path (default: <what>_fit.png beside the first input)")
        p.add_argument("--rig", metavar="FILE", default=None,
                       help="write the fit into this rig profile (its calibration: "
                            "sensor_model or force_map), the old fit kept in its history:")


def _yaml(key: str, coefficients: list[float]) -> str:
    """The protocol snippet: ``fsr`` nests under ``cubic`` (it also holds rm_ohm, ...)."""
    a3, a2, a1 = coefficients
    values = f"[{a3:.6g}, {a2:.6g}, {a1:.6g}]"
    return (f"calibration: {{fsr: {{cubic: {values}}}}}" if key == "fsr"
            else f"calibration: {{{key}: {values}}}")


def _force_map_points(args: argparse.Namespace):
    """(F_h, q_ref - q0) from every usable session, and the sessions skipped with why: a
    session is usable when its manifest has a q0 above 0 and it holds pseudorandom trials."""
    from orchestrator.analysis import dataset, fits, transient
    from orchestrator.analysis.errors import AnalysisInputError
    from orchestrator.commands import loaded_registry

    reg = loaded_registry()
    map_kind = reg.thesis_kind("4.3")  # the thesis fitted its map (4.5) on these

    options = dataset.LoadOptions(fmt="session", kinds=reg, include_aborted=True,
                                  allow_mixed_protocols=True)
    data = dataset.load(args.files, progress=dataset.rich_progress(), options=options)
    by_folder: dict = {}
    for t in data.trials:
        by_folder.setdefault(t.path.parent, []).append(t)
    holds, skipped = [], []
    for folder, trials in sorted(by_folder.items()):
        found = [h for t in trials if t.kind == map_kind for h in transient.find_holds(t)]
        q0 = trials[0].q0
        if not found:
            skipped.append((folder, f"no {map_kind} trials"))
        elif q0 is None:
            skipped.append((folder, "no q0 in its manifest (q_ref - q0 is unknown)"))
        elif q0 <= 0:
            skipped.append((folder, f"q0 = {q0:g}, not a closure at first contact"))
        else:
            holds += found
    if not holds:
        why = "; ".join(f"{f}: {w}" for f, w in skipped) or "no trials"
        raise AnalysisInputError(args.files[0], None, f"no usable session ({why})")
    x, y = fits.force_map_points([transient.step_means(holds, map_kind, args.tw)])
    return x, y, skipped


def _fsr_points(args: argparse.Namespace):
    """(FSR1 + FSR2 in gram-force, load in N, the saturated samples' mask, the ceilings): a
    sensor's samples at or above the reading where it stopped following the load are marked
    (orchestrator/analysis/saturation.py), so the fit can leave them out."""
    import numpy as np

    from hardware.fsr.model import FsrConversion
    from orchestrator.analysis import fits, saturation
    from orchestrator.analysis.errors import AnalysisInputError
    from orchestrator.commands import loaded_registry

    conv = FsrConversion(rm_ohm=args.rm_ohm, noise_counts=args.noise_counts)
    # a folder's FSR calibration trials: <index>-<kind>[-...].csv, the kind whose analysis
    # role is the FSR calibration
    pattern = f"*-{loaded_registry().kinds('fsr')[0]}*.csv"
    files = [g for f in args.files for g in (sorted(f.rglob(pattern)) if f.is_dir() else [f])]
    if not files:
        raise AnalysisInputError(args.files[0], None, "no FSR calibration trials found")
    pts = [fits.fsr_calibration_parts(f, conv) for f in files]
    y = np.concatenate([load for _parts, load in pts])
    names = {tuple(parts) for parts, _load in pts}
    if len(names) == 1:  # every file has the same sensors: judge each sensor on its own
        parts = {n: np.concatenate([p[n] for p, _load in pts]) for n in names.pop()}
    else:
        parts = {"FSR1 + FSR2": np.concatenate([np.sum(list(p.values()), axis=0)
                                                for p, _load in pts])}
    x = np.sum(list(parts.values()), axis=0)
    saturated, ceilings = saturation.saturated_samples(parts, y)
    return x, y, saturated, ceilings


def _saturation_lines(ceilings, saturated, x) -> list[str]:
    """What the report says about saturation: each sensor's ceiling, the samples left out and
    the range the cubic holds on."""
    lines = [f"saturated: {c.sensor} stops following the load from about {c.load_n:.1f} N "
             f"(readings of {c.reading:.0f} gf and above)" for c in ceilings]
    if ceilings:
        kept = x[~saturated]
        top = f"; the cubic holds up to {kept.max():.0f} gf" if len(kept) else ""
        lines.append(f"left out of the fit: {int(saturated.sum())} of {len(x)} samples"
                     f"{top}")
    return lines


def run(args: argparse.Namespace) -> int:
    """Fit, print, plot; exit 2 on bad input."""
    import numpy as np

    from hardware.fsr.model import THESIS_FORCE_MAP, THESIS_FSR_CUBIC
    from orchestrator.analysis import fits, plots
    from orchestrator.analysis.errors import AnalysisInputError

    first = args.files[0].resolve()
    base = first if first.is_dir() else first.parent
    saturated = None
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if args.what == "fsr":
                x, y, saturated, ceilings = _fsr_points(args)
                notes = _saturation_lines(ceilings, saturated, x)
                key, ref = "fsr", THESIS_FSR_CUBIC
                labels = ("FSR1 + FSR2 (gram-force)", "load-cell force (N)",
                          "FSR calibration: cubic through the origin (2.6)")
            else:
                x, y, skipped = _force_map_points(args)
                for where, why in skipped:
                    print(f"skipped {where}: {why}", file=sys.stderr)
                key, ref = "force_map", THESIS_FORCE_MAP
                labels = ("force $F_h \\approx F_r$ (N)", "$q_{ref} - q_0$ (ticks)",
                          "Force map: cubic through the origin (4.5)")
            kept = np.ones(len(x), bool) if saturated is None else ~saturated
            fit = fits.fit_origin_cubic(x[kept], y[kept])
        except (AnalysisInputError, ValueError) as exc:
            print(f"handshake calibrate: {exc}", file=sys.stderr)
            return ExitCode.BAD_INPUT
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    plot = args.plot or base / f"{key}_fit.png"
    left_out = None if saturated is None or not saturated.any() else (x[saturated],
                                                                     y[saturated])
    plots.cubic_fit(fit, plot, xlabel=labels[0], ylabel=labels[1], title=labels[2],
                    reference=ref, reference_label="thesis", left_out=left_out)
    a3, a2, a1 = fit.coefficients
    for line in notes:
        print(line)
    print(f"points: {len(fit.x)}")
    print(f"a3 = {a3:.6g}\na2 = {a2:.6g}\na1 = {a1:.6g}")
    print(f"R^2 = {fit.r2:.5f}  RMSE = {fit.rmse:.4g}")
    print(f"residual plot: {plot}")
    if args.rig is None:
        print(_yaml(key, fit.coefficients))
        return ExitCode.OK
    return _into_rig(args, key, fit)


def _inputs(files: list[Path]) -> list[Path]:
    """The files a fit read: each file given, and the trial CSVs of each folder."""
    return [g for f in files for g in (sorted(f.rglob("*.csv")) if f.is_dir() else [f])]


def _into_rig(args: argparse.Namespace, key: str, fit) -> int:
    """Write the fit into ``--rig`` with its source (the inputs, today, their hash)."""
    import datetime
    import hashlib

    from orchestrator.rigfile import RigError, load_rig
    from orchestrator.rigfile.edit import write_fit

    def sha256(files: list[Path]) -> str:
        digest = hashlib.sha256()
        for f in _inputs(files):
            digest.update(f.read_bytes())
        return digest.hexdigest()

    today = datetime.date.today().isoformat()
    origin = "session" if args.files[0].is_dir() else "file"
    named: str | list[dict[str, str]] = str(args.files[0])  # one input: a path, as ever
    if len(args.files) > 1:  # a YAML list, each input with its own hash
        named = [{"path": str(f), "sha256": sha256([f])} for f in args.files]
    source = {origin: named, "date": today,
              "sha256": sha256(args.files), "command": f"handshake calibrate {args.what}",
              "points": int(len(fit.x)), "r2": round(float(fit.r2), 6)}
    coefficients = [float(f"{c:.6g}") for c in fit.coefficients]
    if key == "fsr":
        rig_key = "sensor_model"
        entry = {"rm_ohm": args.rm_ohm, "noise_counts": args.noise_counts,
                 "cubic": coefficients, "source": source}
    else:
        rig_key, entry = "force_map", {"coefficients": coefficients, "source": source}
    try:
        rig = write_fit(load_rig(args.rig), rig_key, entry, today)
    except RigError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        print(f"handshake calibrate: {args.rig} was not changed", file=sys.stderr)
        return ExitCode.BAD_INPUT
    print(f"written: {args.rig} calibration.{rig_key} (line "
          f"{rig.line(('calibration', rig_key))}); the fit it replaces is in its history:")
    return ExitCode.OK
