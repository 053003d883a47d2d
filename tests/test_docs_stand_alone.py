"""The repository stands alone: no tracked file points at a path outside it or cites an issue
by its number, and every relative link in the Markdown docs reaches a file inside it.

The development notes the project was built from (a spec, an architecture page, device
research notes, a shared folder) are not shipped; a citation of them is a dead end for whoever
clones the repository. Facts from them live in docs/model.md, docs/architecture.md,
docs/hardware.md and docs/protocol-qb.md.
"""

# not timing: reads files; 'realtime' is only in a quoted sample
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
THIS = Path(__file__).resolve()

OUTSIDE = {
    "the unshipped spec": re.compile(r"\bSPEC(\.md\b|\s*§)"),
    "the unshipped architecture notes": re.compile(r"\bARCHITECTURE(\.md\b|\s+principle)"),
    "the unshipped research notes": re.compile(r"(?<![\w/.-])reference/[\w.-]+\.md"),
    "a folder beside the repository": re.compile(r"\.\./shared\b"),
    "an absolute path of the build machine": re.compile(r"(?<![\w.~-])/work/\w"),
}
# "issue 18", "Issue #3", "issues 13 and 16", "ticket 7": a number of a tracker the clone does not
# carry. Say what is meant instead (a URL of an upstream project's issue is not caught).
ISSUE_CITATION = re.compile(r"\b(?:[Ii]ssues?|[Tt]ickets?)\s*(?:no\.?\s*)?[#-]?\s*\d+")
# every tracked text file under these (README.md is the file itself)
CITATION_FREE = ("orchestrator", "hardware", "docs", "examples", "bench", "tests", "README.md")
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")


def tracked_text_files() -> list[Path]:
    """Every file git tracks (and every new one it would), that is text."""
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                              "--exclude-standard"], cwd=ROOT, capture_output=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    files = []
    for name in sorted(set(out.decode().split("\0")) - {""}):
        path = ROOT / name
        if not path.is_file() or path.resolve() == THIS:
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue  # binary
        files.append(path)
    return files


def test_no_tracked_file_cites_a_path_outside_the_repository():
    found = []
    for path in tracked_text_files():
        text = path.read_text(errors="replace")
        for what, pattern in OUTSIDE.items():
            for m in pattern.finditer(text):
                line = text.count("\n", 0, m.start()) + 1
                found.append(f"{path.relative_to(ROOT)}:{line}: {m.group(0)!r} ({what})")
    assert found == [], "cite a file inside the repository instead:\n" + "\n".join(found)


def test_the_check_catches_each_kind_of_outside_reference():
    samples = ["see SPEC.md", "(SPEC §2)", "ARCHITECTURE principle 3", "ARCHITECTURE.md",
               "reference/qb-protocol.md §4", "`../shared/x`", "cat /work/shared/seed"]
    for sample in samples:
        assert any(p.search(sample) for p in OUTSIDE.values()), sample
    for fine in ["docs/model.md", "the reference position", "sessions/ref01/", "~/work/x",
                 "hardware/qb/codec.py: reference frames"]:
        assert not any(p.search(fine) for p in OUTSIDE.values()), fine


def test_no_comment_or_doc_cites_an_issue_number():
    found = []
    for path in tracked_text_files():
        rel = path.relative_to(ROOT)
        if rel.parts[0] not in CITATION_FREE:
            continue
        text = path.read_text(errors="replace")
        for m in ISSUE_CITATION.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            found.append(f"{rel}:{line}: {m.group(0)!r}")
    assert found == [], "say what is meant, not which issue asked for it:\n" + "\n".join(found)


def test_the_check_catches_each_way_of_citing_an_issue():
    for sample in ["(issue 18)", "# issue 16: the realtime section", "Issue #3", "issues 13",
                   "see issue#4", "ticket 7", "issue no. 12", "Issue-9"]:
        assert ISSUE_CITATION.search(sample), sample
    for fine in ["the issue is the cable", "issue_16_fix", "https://github.com/pyserial/"
                 "pyserial/issues/123", "issued 2 frames", "tissue 3 mm"]:
        assert not ISSUE_CITATION.search(fine), fine


def test_every_relative_link_in_the_docs_reaches_a_file_inside_the_repository():
    broken = []
    for path in tracked_text_files():
        if path.suffix != ".md":
            continue
        for m in MD_LINK.finditer(path.read_text()):
            target = m.group(1).split("#", 1)[0]
            if not target or re.match(r"^[a-z][a-z0-9+.-]*:", target):
                continue  # an anchor on the same page, or a URL
            resolved = (path.parent / target).resolve()
            if not resolved.is_relative_to(ROOT) or not resolved.exists():
                broken.append(f"{path.relative_to(ROOT)}: ({m.group(1)})")
    assert broken == []
