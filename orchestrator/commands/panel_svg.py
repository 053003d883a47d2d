"""Render the operator's live panel to SVG (for the docs), from its sample snapshot or from a
capture of a real terminal:

    python -m orchestrator.commands.panel_svg --svg docs/panel.svg
    python -m orchestrator.commands.panel_svg --from-ansi panel.ansi --svg docs/panel.svg
"""

from __future__ import annotations

import argparse
import sys

from rich.console import Console
from rich.text import Text

from orchestrator.core.exit_codes import ExitCode
from orchestrator.operator.display import render, sample_snapshot


def main(argv: list[str] | None = None) -> ExitCode:
    """Print the sample panel, or export it (or a real terminal's capture) as SVG."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--svg", help="write the panel as SVG to this file")
    parser.add_argument("--from-ansi", metavar="FILE",
                        help="use a capture of a real terminal instead of the sample snapshot "
                             "(e.g. `tmux capture-pane -e -p -t SESSION > FILE`)")
    parser.add_argument("--title", default="handshake run", help="the SVG window's title")
    args = parser.parse_args(argv)
    console = Console(record=bool(args.svg), width=80)
    try:
        if args.from_ansi:
            with open(args.from_ansi, encoding="utf-8") as capture:
                console.print(Text.from_ansi(capture.read().rstrip("\n")), crop=True)
        else:
            console.print(render(sample_snapshot()))
        if args.svg:
            console.save_svg(args.svg, title=args.title)
    except (OSError, UnicodeDecodeError) as exc:
        print(f"{getattr(exc, 'filename', None) or args.from_ansi}: cannot read or write it "
              f"({getattr(exc, 'strerror', None) or exc})", file=sys.stderr)
        return ExitCode.BAD_INPUT
    return ExitCode.OK


if __name__ == "__main__":
    raise SystemExit(main())
