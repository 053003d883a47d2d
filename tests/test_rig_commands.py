"""``handshake rig init`` names the ports it finds by their /dev/serial/by-id/ links,
``rig show`` prints every effective value with its layer and source, and ``calibrate ...
--rig`` writes the new fit into the profile (its comments kept) with the old one in history."""

from __future__ import annotations

import json
from pathlib import Path

from serial.tools.list_ports_common import ListPortInfo

from hardware import ports
from orchestrator.cli import main
from orchestrator.rigfile import init as rig_init
from orchestrator.rigfile import load_rig
from orchestrator.simulation.synthetic import write_fsr_calibration

SIM = Path(__file__).resolve().parents[1] / "rigs" / "sim.yaml"


def _port(device: str, vid: int, manufacturer: str) -> ListPortInfo:
    info = ListPortInfo(device, skip_link_detection=True)
    info.vid, info.pid, info.manufacturer = vid, 0x6015, manufacturer
    return info


def test_rig_init_writes_the_found_ports_as_their_by_id_links(tmp_path, monkeypatch,
                                                              capsys) -> None:
    dev = tmp_path / "dev"
    dev.mkdir()
    for name in ("ttyUSB0", "ttyACM0"):
        (dev / name).touch()
    by_id = tmp_path / "by-id"
    by_id.mkdir()
    hand_link = by_id / "usb-qbrobotics_SoftHand_A1B2-if00-port0"
    board_link = by_id / "usb-Arduino__www.arduino.cc__Uno_7593-if00"
    hand_link.symlink_to(dev / "ttyUSB0")
    board_link.symlink_to(dev / "ttyACM0")
    monkeypatch.setattr(rig_init, "BY_ID", by_id)
    monkeypatch.setattr(ports.list_ports, "comports", lambda: [
        _port(str(dev / "ttyUSB0"), 0x0403, "QB Robotics"),
        _port(str(dev / "ttyACM0"), 0x2341, "Arduino (www.arduino.cc)")])
    out = tmp_path / "rig.yaml"
    assert main(["rig", "init", "--out", str(out)]) == 0
    rig = load_rig(out)
    assert (rig.hand.port, rig.sensors.port) == (str(hand_link), str(board_link))
    assert rig.calibration["force_map"]["coefficients"] == [0.02, -2.86, 157.2]
    assert f"wrote {out}" in capsys.readouterr().out
    assert main(["rig", "init", "--out", str(out)]) == 2  # never over an existing profile
    assert "exists; pass --force" in capsys.readouterr().err


def test_rig_init_without_a_softhand_says_how_to_name_it(tmp_path, monkeypatch,
                                                         capsys) -> None:
    monkeypatch.setattr(ports.list_ports, "comports", lambda: [])
    assert main(["rig", "init", "--out", str(tmp_path / "rig.yaml")]) == 2
    assert capsys.readouterr().err.strip() == (
        "no SoftHand among the serial ports (`handshake ports` lists them); plug it in, or "
        "pass --hand PORT")


def test_rig_show_names_each_values_layer_and_source(capsys) -> None:
    assert main(["rig", "show", "user_study", "--rig", str(SIM), "--hand", "/dev/ttyUSB0",
                 "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    eff = shown["effective"]
    assert eff["hardware.hand.port"] == {"value": "/dev/ttyUSB0", "layer": "command line",
                                         "at": "--hand"}
    assert eff["calibration.force_map"]["layer"] == "rig"
    assert eff["calibration.force_map"]["at"] == f"{SIM}:28"
    assert eff["safety.f_max_n"]["layer"] == "protocol"
    assert main(["rig", "show", "--rig", str(SIM)]) == 0
    table = capsys.readouterr().out
    assert "calibration.sensor_model.cubic" in table and f"{SIM}:25" in table


def test_calibrate_fsr_into_the_rig_keeps_its_comments_and_the_old_fit_in_history(
        tmp_path, capsys) -> None:
    rig = tmp_path / "lab.yaml"
    rig.write_text(SIM.read_text())
    data = tmp_path / "cal.csv"
    write_fsr_calibration(data)
    assert main(["calibrate", "fsr", str(data), "--rig", str(rig), "--plot",
                 str(tmp_path / "fit.png")]) == 0
    assert f"written: {rig} calibration.sensor_model" in capsys.readouterr().out
    after = load_rig(rig)
    model = after.calibration["sensor_model"]
    assert model["cubic"] != [2.86e-9, -1.85e-5, 0.049]
    assert model["source"]["file"] == str(data) and len(model["source"]["sha256"]) == 64
    (old,) = after.history
    assert old["calibration"] == "sensor_model"
    assert old["fit"]["cubic"] == [2.86e-9, -1.85e-5, 0.049]
    assert old["fit"]["source"] == {"reference": "the thesis's FSR fit, eq. (2.6)"}
    text = rig.read_text()
    assert "# Earlier fits, newest last" in text and "# divider" not in text.split(
        "sensor_model:")[1].split("force_map:")[0]  # the fit's own lines are new
    assert "# the FSR chain: F_h from FSR1 + FSR2 in gram-force" in text  # its key line's
    assert "# q_ref - q0 = a3 F^3 + a2 F^2 + a1 F (4.6)" in text  # the other fits untouched


def test_calibrate_fsr_from_several_files_records_a_list_of_files_each_with_its_hash(
        tmp_path, capsys) -> None:
    import hashlib

    rig = tmp_path / "lab.yaml"
    rig.write_text(SIM.read_text())
    data = [tmp_path / "a.csv", tmp_path / "b.csv"]
    for f in data:
        write_fsr_calibration(f)
    assert main(["calibrate", "fsr", *map(str, data), "--rig", str(rig)]) == 0
    source = load_rig(rig).calibration["sensor_model"]["source"]  # the profile still validates
    assert source["file"] == [{"path": str(f), "sha256": hashlib.sha256(f.read_bytes())
                               .hexdigest()} for f in data]
    assert len(source["sha256"]) == 64  # all inputs together, as for one file


def test_a_first_force_map_goes_under_calibration_and_a_second_starts_the_history() -> None:
    from orchestrator.rigfile import parse_rig
    from orchestrator.rigfile.edit import with_fit

    text = ("name: lab  # our rig\ndevices:\n"
            "  hand: {driver: softhand, port: /dev/x}\n"
            "  sensors: {driver: fsr_board, port: /dev/y}\n"
            "calibration:\n  contact_threshold_n: 0.1   # palm contact\n")
    fit = {"coefficients": [0.03, -2.5, 150.0],
           "source": {"session": "s/P01/x", "date": "2026-12-21", "sha256": "c" * 64}}
    first = parse_rig(with_fit(parse_rig(text, "lab.yaml"), "force_map", fit, "2026-12-21"),
                      "lab.yaml")
    assert first.calibration["force_map"] == fit and first.history == []
    assert "# our rig" in first.text and "# palm contact" in first.text
    newer = {**fit, "coefficients": [0.02, -2.9, 160.0]}
    second = parse_rig(with_fit(first, "force_map", newer, "2026-12-22"), "lab.yaml")
    assert second.calibration["force_map"] == newer
    assert second.history == [{"calibration": "force_map", "replaced": "2026-12-22",
                               "fit": fit}]
