"""Build the sensor-board firmware and its simavr harness with plain avr-gcc / gcc.

No Arduino IDE needed: Debian's arduino-core-avr ships the core sources, which we compile with
the sketch into ``firmware/build/fsr_board.elf``. The host-side ``firmware/build/harness`` runs
that ELF in simavr with UART0 on a pty (docs/hardware.md, "The board in a simulator"). Outputs are
cached by a hash of every input and flag, so a second call costs one hash.

    python firmware/build.py            # build both, print their paths
    python firmware/build.py --check    # say what is missing, exit 1 if anything is
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

FIRMWARE_DIR = Path(__file__).resolve().parent
BUILD_DIR = FIRMWARE_DIR / "build"
SKETCH = FIRMWARE_DIR / "fsr_board" / "fsr_board.ino"
HARNESS_SRC = FIRMWARE_DIR / "sim" / "harness.c"
ARDUINO_AVR = Path("/usr/share/arduino/hardware/arduino/avr")
CORE_DIR = ARDUINO_AVR / "cores" / "arduino"
VARIANT_DIR = ARDUINO_AVR / "variants" / "standard"
SIMAVR_INCLUDE = Path("/usr/include/simavr")

MCU_FLAGS = [
    "-mmcu=atmega328p",
    "-DF_CPU=16000000L",
    "-DARDUINO_AVR_UNO",
    "-DARDUINO_ARCH_AVR",
    "-DARDUINO=10807",
    "-DDECIMAL_DIG=17",  # core 1.8.7's WString.cpp needs it with Debian's avr-gcc 5.4
]
COMMON_FLAGS = ["-Os", "-g", "-ffunction-sections", "-fdata-sections", "-Wall"]
CXX_FLAGS = ["-std=gnu++11", "-fno-exceptions", "-fno-threadsafe-statics", "-fpermissive"]
HARNESS_LIBS = ["-lsimavrparts", "-lsimavr", "-lpthread", "-lutil"]


class BuildError(RuntimeError):
    """A compiler step failed; the message carries the command and its output."""


def missing_tools() -> str | None:
    """Why the firmware cannot be built and simulated here, or None when everything is present."""
    missing = []
    for tool, package in (("avr-gcc", "gcc-avr"), ("avr-g++", "gcc-avr"), ("gcc", "gcc")):
        if shutil.which(tool) is None:
            missing.append(f"{tool} (apt: {package})")
    if not (CORE_DIR / "Arduino.h").is_file():
        missing.append(f"Arduino core at {CORE_DIR} (apt: arduino-core-avr)")
    if not (SIMAVR_INCLUDE / "parts" / "uart_pty.h").is_file():
        missing.append(f"simavr headers at {SIMAVR_INCLUDE} (apt: libsimavr-dev)")
    if not missing:
        return None
    return "missing " + ", ".join(missing)


def _run(cmd: list[str]) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise BuildError(f"{' '.join(cmd)}\n{done.stdout}{done.stderr}")


def _digest(paths: list[Path], flags: list[str]) -> str:
    h = hashlib.sha256("\0".join(flags).encode())
    for p in paths:
        h.update(str(p).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _cached(target: Path, digest: str) -> bool:
    stamp = target.with_suffix(target.suffix + ".sha256")
    return target.is_file() and stamp.is_file() and stamp.read_text() == digest


def _stamp(target: Path, digest: str) -> None:
    target.with_suffix(target.suffix + ".sha256").write_text(digest)


def _core_sources() -> list[Path]:
    return sorted(p for p in CORE_DIR.iterdir() if p.suffix in (".c", ".cpp", ".S"))


def _compile_cmd(src: Path, obj: Path) -> list[str]:
    includes = [f"-I{CORE_DIR}", f"-I{VARIANT_DIR}"]
    if src.suffix == ".S":
        return ["avr-gcc", "-x", "assembler-with-cpp", *MCU_FLAGS, *includes, "-c", str(src),
                "-o", str(obj)]
    if src.suffix == ".c":
        return ["avr-gcc", "-std=gnu11", *MCU_FLAGS, *COMMON_FLAGS, *includes, "-c", str(src),
                "-o", str(obj)]
    lang = ["-x", "c++"] if src.suffix == ".ino" else []
    return ["avr-g++", *lang, *MCU_FLAGS, *COMMON_FLAGS, *CXX_FLAGS, *includes, "-c", str(src),
            "-o", str(obj)]


def build_firmware(force: bool = False) -> Path:
    """Compile the Arduino core and the sketch into ``build/fsr_board.elf``; return its path."""
    reason = missing_tools()
    if reason and ("avr-gcc" in reason or "Arduino core" in reason):
        raise BuildError(reason)
    elf = BUILD_DIR / "fsr_board.elf"
    sources = [SKETCH, *_core_sources()]
    headers = sorted(CORE_DIR.glob("*.h")) + sorted(VARIANT_DIR.glob("*.h"))
    digest = _digest(sources + headers, MCU_FLAGS + COMMON_FLAGS + CXX_FLAGS)
    if not force and _cached(elf, digest):
        return elf
    obj_dir = BUILD_DIR / "obj"
    obj_dir.mkdir(parents=True, exist_ok=True)
    jobs = [(src, obj_dir / f"{src.name}.o") for src in sources]
    with ThreadPoolExecutor() as pool:
        list(pool.map(lambda job: _run(_compile_cmd(*job)), jobs))
    _run(["avr-gcc", *MCU_FLAGS, "-Os", "-Wl,--gc-sections", *(str(o) for _, o in jobs),
          "-lm", "-o", str(elf)])
    _stamp(elf, digest)
    return elf


def build_harness(force: bool = False) -> Path:
    """Compile ``sim/harness.c`` against libsimavr + libsimavrparts; return the binary's path."""
    reason = missing_tools()
    if reason and ("simavr" in reason or "gcc (" in reason):
        raise BuildError(reason)
    exe = BUILD_DIR / "harness"
    flags = [f"-I{SIMAVR_INCLUDE}", f"-I{SIMAVR_INCLUDE / 'parts'}", "-O2", "-Wall", *HARNESS_LIBS]
    digest = _digest([HARNESS_SRC], flags)
    if not force and _cached(exe, digest):
        return exe
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    _run(["gcc", *flags[:-len(HARNESS_LIBS)], str(HARNESS_SRC), "-o", str(exe), *HARNESS_LIBS])
    _stamp(exe, digest)
    return exe


def main(argv: list[str] | None = None) -> int:
    """Build both outputs (or only check the tools) and print the paths."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report missing tools")
    parser.add_argument("--force", action="store_true", help="rebuild even when cached")
    args = parser.parse_args(argv)
    reason = missing_tools()
    if args.check:
        print(reason or "all tools present")
        return 1 if reason else 0
    try:
        print(build_firmware(force=args.force))
        print(build_harness(force=args.force))
    except BuildError as exc:
        print(exc, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
