"""``handshake emulate qb-hand|fsr-board|NAME``: serve an emulated device on a pseudo-terminal.

``NAME`` is a device kind of an installed plug-in package (``handshake plugins``): its
emulator's ``python -m`` command runs in a process of its own, with the options after NAME.

The first line of output is the device path (e.g. ``/dev/pts/7``) so scripts can read it;
the emulator serves until Ctrl-C or SIGTERM. ``--link PATH`` adds a symlink to that path for
tools that only look for names like ``/dev/ttyUSB*``, and ``--mode`` opens the pty to other
users (docs/hardware.md, "Reaching an emulator from other tools").
"""

from __future__ import annotations

import argparse
import sys

from hardware.base import DEVICE_Q_MAX
from orchestrator.core.exit_codes import ExitCode


def serial_number(text: str) -> int:
    """An argparse type: a 7.x serial number that fits the ping's 4 bytes."""
    from hardware.qb.firmware import check_serial_number

    try:
        return check_serial_number(int(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            str(exc) if text.strip().lstrip("+-").isdigit() else f"{text!r} is not a whole number"
        ) from None


def motor_limits(text: str) -> tuple[int, int]:
    """An argparse type: a SoftHand 2's ``INF,SUP`` position limits (INF < 0 < SUP, |INF| <
    SUP)."""
    try:
        inf, sup = (int(x) for x in text.split(","))
    except ValueError:
        inf = sup = 0
    if not (-32768 <= inf < 0 < sup <= 32767 and inf + sup > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give INF,SUP with INF negative and SUP "
                                         "positive and larger than |INF|, e.g. -3000,22000")
    return inf, sup


def file_mode(text: str) -> int:
    """An argparse type: permission bits in octal, e.g. ``0666`` or ``660``."""
    try:
        mode = int(text, 8)
    except ValueError:
        mode = -1
    if not 0 <= mode <= 0o777:
        raise argparse.ArgumentTypeError(f"{text!r} is not a file mode: give octal permission "
                                         "bits such as 0660 (group) or 0666 (everyone)")
    return mode


def _add_port_options(parser: argparse.ArgumentParser, example: str, fresh: bool) -> None:
    each = (" that gives each client a fresh pty, so an immediate reopen is never refused by "
            "the exclusive flag" if fresh else "")
    parser.add_argument("--link", metavar="PATH", default=None,
                        help=f"also reach the emulator as PATH, a symlink{each} (removed at "
                             f"exit; e.g. {example}; qbrobotics' tools list only /dev/ttyUSB* "
                             "names, and a name in /dev needs sudo)")
    parser.add_argument("--mode", type=file_mode, default=None, metavar="OCTAL",
                        help="permission bits of the pty (default: the system's, 0620, so only "
                             "you can open it); 0666 lets a client running as another user in")


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the emulate options."""
    sub = parser.add_subparsers(dest="device", metavar="DEVICE", required=True)
    qb = sub.add_parser("qb-hand", help="a SoftHand speaking the legacy qbrobotics protocol")
    qb.add_argument("--device", dest="hand_device", choices=("softhand", "softhand2"),
                    default="softhand",
                    help="softhand (default): the one-motor SoftHand; softhand2: the SoftHand 2 "
                         "Motors (two references, four encoders, two currents, parameter 11 "
                         "with four values, the synergy commands its homing uses), answering "
                         "as the 7.x firmware with serial number 60200001 unless --firmware 6")
    qb.add_argument("--motor-limits", type=motor_limits, default=None, metavar="INF,SUP",
                    help="--device softhand2 only: each motor's position limits (parameter "
                         "11), the lower one negative, written with '=' since it starts "
                         "with a minus: --motor-limits=-2000,18000 (default -3000,22000: a "
                         "closure of 0..19000 ticks)")
    qb.add_argument("--id", type=int, default=1, help="device id (default 1)")
    qb.add_argument("--q-max", type=int, default=DEVICE_Q_MAX,
                    help=f"upper position limit (ticks, default {DEVICE_Q_MAX})")
    qb.add_argument("--speed", type=float, default=None, help="max closing speed, ticks/s")
    qb.add_argument("--firmware", type=int, choices=(6, 7), default=None,
                    help="answer as the legacy 6.x firmware (the SoftHand's default) or the 7.x "
                         "one (the SoftHand 2's default: its ping carries the serial number, "
                         "GET_INFO is framed, writes are ACKed)")
    qb.add_argument("--serial-number", type=serial_number, default=None, metavar="N",
                    help="the 7.x serial number; its first digits give the device type "
                         "(default 60010001 = 0060010001, a SoftHand; 60200001 = SoftHand 2)")
    qb.add_argument("--acks", choices=("firmware", "qbapi"), default="firmware",
                    help="firmware (default): a parameter write gets the reply the firmware "
                         "sends (none on 6.x, an ACK echoing the command on 7.x); qbapi: every "
                         "write is ACKed and every ACK is the legacy ':: id 02 01 01', which "
                         "is what qbrobotics' qbAPI v6.1.0 waits for")
    qb.add_argument("--wiretap", metavar="PATH", default=None,
                    help="diagnostics: append '<monotonic_ns> <hex>' per received frame to PATH")
    _add_port_options(qb, "/tmp/ttyUSB-hand", fresh=True)
    fsr = sub.add_parser("fsr-board", help="the Arduino FSR board streaming framed samples")
    fsr.add_argument("--rate", type=float, default=100.0, help="sample rate in Hz (default 100)")
    fsr.add_argument(
        "--counts",
        default="0,0,0",
        help="constant ADC counts per channel, comma separated (default 0,0,0)",
    )
    fsr.add_argument("--drift-ppm", type=float, default=0.0, metavar="PPM",
                     help="the board's clock runs this many ppm fast (negative: slow), as a "
                          "real board's resonator does; the host's clock fit must find it "
                          "(default 0: the host's clock)")
    fsr.add_argument("--usb-delay-ms", type=float, default=0.0, metavar="MS",
                     help="hold each frame back by a random delay of up to MS ms, as a USB "
                          "path does (default 0)")
    fsr.add_argument("--seed", type=int, default=0, help="seed of the USB delays (default 0)")
    _add_port_options(fsr, "/tmp/ttyUSB-fsr", fresh=False)
    for name, (package, command) in plugin_emulators().items():
        # every word after NAME is the plug-in emulator's own (its --help included): a
        # parser that knows no option prefix passes them on as they are
        sp = sub.add_parser(name, help=f"a plug-in device of {package} (python -m "
                                       f"{' '.join(command)}; its own options follow NAME)",
                            prefix_chars="+", add_help=False)
        sp.add_argument("options", nargs="*", help="passed to the plug-in's emulator")
        sp.set_defaults(plugin_command=command)


def plugin_emulators() -> dict[str, tuple[str, tuple[str, ...]]]:
    """Each plug-in device kind with an own-process emulator: name -> (package, command).
    A broken plug-in adds nothing here; the command itself refuses it (cli.DEVICE_COMMANDS)."""
    from orchestrator.devices import HAND_WHAT, SENSOR_WHAT, device_registry
    from orchestrator.protocol.registry import CORE_PACKAGE, PluginError

    try:
        reg = device_registry()
    except PluginError:
        return {}
    found: dict[str, tuple[str, tuple[str, ...]]] = {}
    for what, kinds in ((HAND_WHAT, reg.hands), (SENSOR_WHAT, reg.sensors)):
        for name, kind in kinds.items():
            package = reg.package(what, name)
            if package != CORE_PACKAGE and kind.emulator.command and name not in found:
                found[name] = (package, kind.emulator.command)
    return found


def run(args: argparse.Namespace) -> int:
    """Serve the chosen emulator until stopped."""
    if getattr(args, "plugin_command", None):
        return _run_plugin(args.plugin_command, args.options)
    if args.device == "qb-hand":
        return _run_hand(args)
    from hardware.fsr.emulator import serve_pty as serve_fsr

    try:
        counts = tuple(int(c) for c in args.counts.split(","))
    except ValueError:
        counts = ()
    if len(counts) not in (3, 4) or not all(0 <= c <= 1023 for c in counts):
        print(f"handshake emulate fsr-board: --counts {args.counts!r}: give 3 or 4 whole ADC "
              "counts 0..1023, comma separated (e.g. --counts 0,512,1023)", file=sys.stderr)
        return ExitCode.BAD_INPUT
    if not -10_000 <= args.drift_ppm <= 10_000 or not 0 <= args.usb_delay_ms <= 1000:
        print(f"handshake emulate fsr-board: --drift-ppm {args.drift_ppm:g} / --usb-delay-ms "
              f"{args.usb_delay_ms:g}: give a drift within +-10000 ppm and a delay of 0..1000 "
              "ms", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        return ExitCode(serve_fsr(rate_hz=args.rate, counts=counts, link=args.link,
                                  mode=args.mode, drift_ppm=args.drift_ppm,
                                  usb_delay_s=args.usb_delay_ms / 1e3, seed=args.seed))
    except ValueError as exc:  # --link
        print(f"handshake emulate fsr-board: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT


def _run_plugin(command: tuple[str, ...], options: list[str]) -> int:
    """``python -m COMMAND OPTIONS`` in its own process; its stdout (the pty's path first) is
    ours. Ctrl-C reaches it through the terminal, SIGTERM is passed on."""
    import signal
    import subprocess

    proc = subprocess.Popen([sys.executable, "-m", *command, *options])
    old = signal.signal(signal.SIGTERM, lambda _sig, _frame: proc.terminate())
    try:
        while True:
            try:
                code = proc.wait()
                break
            except KeyboardInterrupt:  # the emulator got it too: let it finish its own way
                continue
    finally:
        signal.signal(signal.SIGTERM, old)
    if code < 0:  # stopped by a signal: as asked when it was Ctrl-C or SIGTERM
        return ExitCode.OK if -code in (signal.SIGINT, signal.SIGTERM) else ExitCode.FAILED
    return code if code in set(ExitCode) else ExitCode.FAILED


def _run_hand(args: argparse.Namespace) -> int:
    from hardware.qb.emulator import QbDeviceEmulator, serve_pty
    from hardware.sim.standalone import standalone_hand, standalone_softhand2

    two = args.hand_device == "softhand2"
    firmware = args.firmware if args.firmware is not None else (7 if two else 6)
    if args.serial_number is not None and firmware != 7:
        print("handshake emulate qb-hand: --serial-number needs --firmware 7 (the 6.x ping "
              "carries no serial number): add --firmware 7 or drop --serial-number",
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    if two and (args.speed is not None or args.q_max != DEVICE_Q_MAX):
        print("handshake emulate qb-hand: --q-max and --speed are the one-motor SoftHand's; "
              "the SoftHand 2's limits are its parameter 11 (four values): drop them",
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.motor_limits is not None and not two:
        print("handshake emulate qb-hand: --motor-limits is the SoftHand 2's (four position "
              "limits): add --device softhand2, or give --q-max for a SoftHand",
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    hand: QbDeviceEmulator
    if two:
        hand = standalone_softhand2(args.id, firmware=firmware,
                                    serial_number=args.serial_number, acks=args.acks,
                                    **({"limits": args.motor_limits} if args.motor_limits
                                       else {}))
    else:
        hand = standalone_hand(args.id, args.q_max, args.speed, firmware=firmware,
                               serial_number=args.serial_number, acks=args.acks)
    try:
        return ExitCode(serve_pty(hand, wiretap=args.wiretap, link=args.link, mode=args.mode))
    except ValueError as exc:  # --link
        print(f"handshake emulate qb-hand: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
