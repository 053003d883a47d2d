"""``bash .ci/run`` installs into a venv of its own (``.venv-ci``), never into the python3
that is first on PATH, and runs every check with that venv's tools. The script is run for real
in a copy of the repository's ``.ci`` folder, with recording stand-ins for the interpreters
(so no package is installed and no test runs)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

RECORDER = """#!/bin/sh
echo "{who} $(basename "$0") $*" >> "{log}"
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then
  mkdir -p "$3/bin"
  for tool in python3 python lint-imports handshake; do
    sed "s/^echo \\"{who} /echo \\"venv /" "$0" > "$3/bin/$tool"
    chmod +x "$3/bin/$tool"
  done
fi
exit 0
"""


def _stub(folder: Path, name: str, who: str, log: Path) -> None:
    path = folder / name
    path.write_text(RECORDER.format(who=who, log=log))
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


def _run(tmp_path: Path, env_extra: dict[str, str] | None = None) -> tuple[list[str], Path]:
    repo = tmp_path / "repo"
    (repo / ".ci").mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / ".ci" / "run", repo / ".ci" / "run")
    host = tmp_path / "host-bin"
    host.mkdir(exist_ok=True)
    log = tmp_path / "calls.log"
    log.unlink(missing_ok=True)
    _stub(host, "python3", "host", log)
    _stub(host, "lint-imports", "host", log)
    (host / "id").write_text("#!/bin/sh\necho 1000\n")  # not root: no apt-get
    (host / "id").chmod(0o755)
    env = {**os.environ, "PATH": f"{host}:/usr/bin:/bin", **(env_extra or {})}
    env.pop("VIRTUAL_ENV", None)
    done = subprocess.run(["bash", str(repo / ".ci" / "run")], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return log.read_text().splitlines(), repo


def test_the_project_is_installed_into_the_ci_venv_not_the_first_python3(tmp_path: Path
                                                                         ) -> None:
    calls, repo = _run(tmp_path)
    assert calls[0] == "host python3 -m venv .venv-ci"
    host_calls = [c for c in calls if c.startswith("host ")]
    assert host_calls == [calls[0]]  # the python3 on PATH only made the venv
    # the project and the two examples; the wheel check installs its wheel into a venv of its own
    installs = [c for c in calls if " pip install " in c and ".whl" not in c]
    assert len(installs) == 3
    assert all(c.startswith("venv python3 -m pip install") for c in installs)
    assert any("-e examples/force_matching" in c for c in installs)
    assert any("-e examples/loadcell_board" in c for c in installs)
    for check in ("venv python3 -m ruff check .", "venv python3 -m mypy orchestrator hardware",
                  "venv lint-imports", "venv python3 -m pytest -p no:cacheprovider"):
        assert any(c.startswith(check) for c in calls), check
    assert (repo / ".venv-ci" / "bin" / "python3").exists()


def test_a_second_run_reuses_the_venv_and_HANDSHAKE_CI_VENV_moves_it(tmp_path: Path) -> None:
    _run(tmp_path)
    calls, _repo = _run(tmp_path)
    assert not any(c.startswith("host ") for c in calls)
    elsewhere = tmp_path / "elsewhere"
    calls, _repo = _run(tmp_path, {"HANDSHAKE_CI_VENV": str(elsewhere)})
    assert calls[0] == f"host python3 -m venv {elsewhere}"
    assert (elsewhere / "bin" / "python3").exists()
