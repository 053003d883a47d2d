"""Where code failed, in a few words: ``package/module.py:line in function``. Pure (reads
frames and tracebacks only); the one-line messages of plug-in faults use it."""

from __future__ import annotations

import site
import sysconfig
from types import FrameType, TracebackType

_STDLIB = tuple({sysconfig.get_path("stdlib"), sysconfig.get_path("platstdlib")})
# installed packages live under the standard library's folder (site-packages inside
# lib/python3.X, of the interpreter or of a venv): a plug-in installed from a wheel is the
# caller's own code, not the standard library's
_INSTALLED = tuple({sysconfig.get_path("purelib"), sysconfig.get_path("platlib"),
                    *site.getsitepackages(), site.getusersitepackages()})


def _in_stdlib(filename: str) -> bool:
    return filename.startswith(_STDLIB) and not filename.startswith(_INSTALLED)


def own_code(frame: FrameType | None) -> FrameType | None:
    """The innermost frame outside the standard library, from ``frame`` outwards: the line
    of the caller's own code that sleeps, waits or parses (``frame`` if there is none)."""
    f = frame
    while f is not None and _in_stdlib(f.f_code.co_filename):
        f = f.f_back
    return f if f is not None else frame


def where(frame: FrameType | None) -> str:
    """``package/module.py:line in function`` of ``frame`` (short: the module's own path),
    skipping frames of the standard library."""
    frame = own_code(frame)
    if frame is None:
        return "an unknown place"
    module = str(frame.f_globals.get("__name__", ""))
    path = (module.replace(".", "/") + ".py" if module and module != "__main__"
            else frame.f_code.co_filename.rsplit("/", 1)[-1])
    return f"{path}:{frame.f_lineno} in {frame.f_code.co_name}"


def innermost(tb: TracebackType | None) -> FrameType | None:
    """The frame that raised (the last of a traceback)."""
    frame = None
    while tb is not None:
        frame, tb = tb.tb_frame, tb.tb_next
    return frame


def raised_at(exc: BaseException) -> str:
    """Where ``exc`` was raised (``where`` of its innermost frame)."""
    return where(innermost(exc.__traceback__))


def defined_at(fn: object) -> str:
    """``package/module.py:line in function`` where ``fn`` (a function, a bound method or a
    class, by its ``__init__``) is defined: the place a refused return came from."""
    target = getattr(fn, "__init__", None) if isinstance(fn, type) else fn
    code = getattr(getattr(target, "__func__", target), "__code__", None)
    if code is None:
        return "an unknown place"
    module = str(getattr(target, "__module__", "") or "")
    path = (module.replace(".", "/") + ".py" if module and module != "__main__"
            else code.co_filename.rsplit("/", 1)[-1])
    return f"{path}:{code.co_firstlineno} in {code.co_name}"
