"""The built-in devices pass the conformance kit (orchestrator.api.testing), one test per
check; and the kit fails a device that breaks each rule, so a pass means something."""

from __future__ import annotations

import threading
from typing import Any

import pytest

from hardware.base import DeviceError, DeviceLostError, DeviceTimeoutError, HandLimits
from orchestrator.api import Emulator, HandKind, SensorKind
from orchestrator.api.testing import (
    HAND_CHECKS,
    OPEN_BOUND_S,
    SENSOR_CHECKS,
    ServedLimits,
    check_hand,
    check_sensor,
)
from orchestrator.devices import fsr_board, softhand

SERVED = ServedLimits(("--q-max", "12000"), 0, 12000)


@pytest.mark.parametrize("check", HAND_CHECKS)
def test_the_built_in_softhand_passes_the_conformance_kit(check: str) -> None:
    figures = check_hand(softhand.KIND, {"id": 1}, limits=SERVED, checks=[check])
    if check == "open_from_thread":
        assert figures["open_answering_p90_s"] <= OPEN_BOUND_S
        assert figures["open_quiet_p90_s"] <= OPEN_BOUND_S


@pytest.mark.parametrize("check", SENSOR_CHECKS)
def test_the_built_in_fsr_board_passes_the_conformance_kit(check: str) -> None:
    check_sensor(fsr_board.KIND, {"rate_hz": 100.0, "channels": 3}, checks=[check])


# -- a device that breaks a rule fails the kit, with a message that says which ------------


class _Wrapped:
    """The built-in SoftHand with one rule broken (the kit is under test here)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.device, self.port = inner.device, inner.port

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def connect(self) -> None:
        self.inner.connect()

    def activate(self) -> None:
        self.inner.activate()

    def deactivate(self) -> None:
        self.inner.deactivate()

    def set_reference(self, q_ref: int) -> None:
        self.inner.set_reference(q_ref)

    def read_state(self) -> Any:
        return self.inner.read_state()

    def open(self) -> None:
        self.inner.open()

    @property
    def limits(self) -> HandLimits:
        return self.inner.limits  # type: ignore[no-any-return]

    def close(self) -> None:
        self.inner.close()


class _OpenWaitsForTheLoop(_Wrapped):
    """open() takes the lock read_state() holds while it waits for the reply."""

    lock = threading.Lock()

    def read_state(self) -> Any:
        with self.lock:
            return self.inner.read_state()

    def open(self) -> None:
        with self.lock:
            self.inner.open()


class _ConstantLimits(_Wrapped):
    @property
    def limits(self) -> HandLimits:
        self.inner.limits  # noqa: B018 - still refused before connect
        return HandLimits()


class _TimeoutAsBuiltin(_Wrapped):
    def read_state(self) -> Any:
        try:
            return self.inner.read_state()
        except DeviceTimeoutError as exc:
            raise TimeoutError(str(exc)) from None


class _LostAsPlainError(_Wrapped):
    def read_state(self) -> Any:
        try:
            return self.inner.read_state()
        except DeviceLostError as exc:
            raise DeviceError(exc.device, exc.port, "something happened") from None


class _CrashesBeforeConnect(_Wrapped):
    def set_reference(self, q_ref: int) -> None:
        if self.inner._ser is None:
            raise AttributeError("'NoneType' object has no attribute 'write'")
        self.inner.set_reference(q_ref)


def _hand_kind(wrapper: type[_Wrapped]) -> HandKind:
    base = softhand.KIND
    return HandKind(name="broken_hand", description="", guardian_open=base.guardian_open,
                    open=lambda url, clock, s: wrapper(base.open(url, clock, s)),  # type: ignore[arg-type,return-value]
                    emulator=base.emulator, settings=base.settings)


@pytest.mark.parametrize(("wrapper", "check", "says"), [
    (_OpenWaitsForTheLoop, "open_from_thread", "open() from another thread while the device"),
    (_ConstantLimits, "limits", "limits must be read from the device"),
    (_TimeoutAsBuiltin, "timeout", "raised TimeoutError"),
    (_LostAsPlainError, "lost", "allowed: DeviceLostError"),
    (_CrashesBeforeConnect, "lifecycle", "set_reference() before connect() raised AttributeError"),
], ids=["open-waits", "constant-limits", "timeout-type", "lost-type", "out-of-order"])
def test_the_kit_fails_a_hand_that_breaks_a_rule(wrapper: type[_Wrapped], check: str,
                                                  says: str) -> None:
    with pytest.raises(AssertionError) as err:
        check_hand(_hand_kind(wrapper), {}, limits=SERVED, checks=[check])
    message = str(err.value)
    assert f"device 'broken_hand', check {check}" in message and says in message, message


def test_the_kit_fails_a_sensor_that_crashes_on_a_corrupt_frame() -> None:
    base = fsr_board.KIND

    class Crashing:
        def __init__(self, inner: Any) -> None:
            self.inner, self.device, self.port = inner, inner.device, inner.port

        def __getattr__(self, name: str) -> Any:
            return getattr(self.inner, name)

        def poll(self) -> None:
            self.inner.poll()
            if self.inner.stats.corrupt:  # a parser that trips over a bad frame
                raise IndexError("tuple index out of range")

    kind = SensorKind(name="crashing_board", description="", model=base.model,
                      open=lambda url, clock, s: Crashing(base.open(url, clock, s)),  # type: ignore[arg-type,return-value]
                      emulator=base.emulator, channels=base.channels, settings=base.settings)
    with pytest.raises(AssertionError, match=r"check fuzz: raised IndexError.*seed 0"):
        check_sensor(kind, {}, checks=["fuzz"])


def test_the_kit_needs_an_emulator_it_can_run_in_its_own_process() -> None:
    base = softhand.KIND
    kind = HandKind(name="no_emulator", description="", open=base.open,
                    guardian_open=base.guardian_open, settings=base.settings,
                    emulator=Emulator(register=base.emulator.register,
                                      sim_url=base.emulator.sim_url))
    with pytest.raises(AssertionError, match="Emulator.command is empty"):
        check_hand(kind, {}, limits=SERVED, checks=["lost"])


def test_the_kit_holds_open_to_the_switch_interval_a_run_uses() -> None:
    from orchestrator.api._kit_open import RUN_GIL_SLICE_S
    from orchestrator.run.launch import EMERGENCY_GIL_SLICE_S

    assert RUN_GIL_SLICE_S == EMERGENCY_GIL_SLICE_S
