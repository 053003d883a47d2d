# ruff: noqa: E501 -- a table of literal protocol texts reads better unwrapped
"""Writes the bad-protocol corpus: one fault per file, first line ``# expect L:C: fragment``.

Each case is a protocol text with ``@@`` where the problem must be reported; the script strips
the marker, prepends the header and writes ``<case>.yaml``. Regenerate with
``python tests/data/bad_protocols/make_corpus.py``; the files are committed, the test reads them.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent

OK_STEP = "name: bad\nphases:\n  - kind: step\n"

CASES: dict[str, tuple[str, str]] = {
    # --- YAML syntax -------------------------------------------------------------------------
    "syntax_unclosed_flow": ("expected ',' or ']'", "name: bad\nphases: [{kind: step}\n@@"),
    "syntax_tab_indent": ("never tabs", "name: bad\nphases:\n@@\t- kind: step\n"),
    "syntax_tab_after_colon": ("never tabs", "name:@@\tbad\nphases:\n  - kind: step\n"),
    "syntax_bad_indent": ("expected <block end>",
                          "name: bad\nphases:\n  - kind: step\n    levels: [1]\n   @@hold_s: 3\n"),
    "syntax_unclosed_quote": ("end of stream", 'name: "bad\nphases:\n  - kind: step\n@@'),
    "syntax_two_documents": ("one YAML document per file",
                             "name: bad\nphases: [{kind: step}]\n@@---\nname: other\n"),
    "syntax_python_tag": ("no tags", "name: @@!!python/object:os.system bad\nphases: []\n"),
    "syntax_undefined_alias": ("undefined alias",
                               "name: bad\ndescription: @@*nowhere\nphases:\n  - kind: step\n"),
    "syntax_alias_cycle": ("refers to itself",
                           "name: bad\ndescription: @@&d [*d]\nphases:\n  - kind: step\n"),
    "syntax_root_list": ("allowed: a mapping", "@@- kind: step\n- kind: pseudorandom\n"),
    "syntax_root_scalar": ("allowed: a mapping", "@@just some text\n"),
    "syntax_unhashable_key": ("plain names as keys",
                              "name: bad\n? @@[a, b]\n: 1\nphases: [{kind: step}]\n"),
    # --- duplicate keys (PyYAML would silently keep the last) ---------------------------------
    "duplicate_top_key": ("duplicate key 'name'", "name: bad\n@@name: worse\nphases:\n  - kind: step\n"),
    "duplicate_phase_key": ("duplicate key 'hold_s'",
                            "name: bad\nphases:\n  - kind: step\n    hold_s: 3\n    @@hold_s: 4\n"),
    "duplicate_safety_key": ("duplicate key 'q_max'",
                             OK_STEP + "safety:\n  q_max: 19000\n  f_max_n: 40\n  @@q_max: 15000\n"),
    "duplicate_controller": ("duplicate key 'C1'",
                             OK_STEP + "controllers:\n  C1: {preset: C1}\n  @@C1: {preset: C2}\n"),
    "duplicate_flow_key": ("duplicate key 'url'",
                           OK_STEP + 'hardware:\n  hand: {url: "a", id: 1, @@url: "b"}\n'),
    "duplicate_hand_size": ("duplicate key '2'",
                            OK_STEP + "calibration:\n  q0_by_hand_size: {1: 8500, 2: 9000, @@2: 9500}\n"),
    # --- unknown keys at each level ------------------------------------------------------------
    "unknown_top_key": ("unknown key 'phase'", OK_STEP + "@@phase: step\n"),
    "unknown_hardware_key": ("unknown key 'arm'", OK_STEP + "hardware:\n  @@arm: {url: x}\n"),
    "unknown_hand_key": ("unknown key 'port' in hardware.hand",
                         OK_STEP + 'hardware:\n  hand: {url: "qbsim://rig", @@port: 3}\n'),
    "unknown_sensors_key": ("unknown key 'rate' in hardware.sensors",
                            OK_STEP + "hardware:\n  sensors:\n    @@rate: 100\n"),
    "unknown_calibration_key": ("unknown key 'threshold'",
                                OK_STEP + "calibration:\n  @@threshold: 0.1\n"),
    "unknown_fsr_key": ("unknown key 'rm' in calibration.fsr",
                        OK_STEP + "calibration:\n  fsr:\n    @@rm: 3300\n"),
    "unknown_safety_key": ("unknown key 'q_maximum'", OK_STEP + "safety:\n  @@q_maximum: 19000\n"),
    "unknown_controller_key": ("unknown key 'gain' in controllers.C1",
                               OK_STEP + "controllers:\n  C1: {preset: C1, @@gain: 2}\n"),
    "unknown_step_key": ("unknown key 'hold' in phases[0]",
                         "name: bad\nphases:\n  - kind: step\n    @@hold: 3\n"),
    "unknown_pseudorandom_key": ("unknown key 'n' in phases[0]",
                                 "name: bad\nphases:\n  - {kind: pseudorandom, seed: 1, @@n: 44}\n"),
    "unknown_user_study_key": ("unknown key 'blocks'",
                               "name: bad\nphases:\n  - kind: user_study\n    @@blocks: 3\n"),
    "unknown_question_key": ("unknown key 'label' in phases[0].questions[0]",
                             "name: bad\nphases:\n  - kind: user_study\n    questions:\n"
                             "      - {id: Q1, text: t, low: l, high: h, @@label: x}\n"),
    "unknown_load_cell_key": ("unknown key 'scale' in phases[0].load_cell",
                              "name: bad\nphases:\n  - kind: fsr_calibration\n    load_cell:\n"
                              "      channel: 3\n      @@scale: 2\n"
                              "hardware:\n  sensors: {channels: 4}\n"),
    "unknown_calibrate_key": ("unknown key 'step' in phases[0]",
                              "name: bad\nphases:\n  - kind: calibrate_q0\n    @@step: 100\n"),
    "unknown_delay_key": ("unknown key 'range' in phases[0]",
                          "name: bad\nphases:\n  - kind: delay_preference\n    @@range: [0, 1]\n"),
    # --- wrong types ---------------------------------------------------------------------------
    "type_name_number": ("name is an integer", "name: @@12\nphases:\n  - kind: step\n"),
    "type_hold_text": ("hold_s is a string", "name: bad\nphases:\n  - kind: step\n    hold_s: @@three\n"),
    "type_repeats_float": ("allowed: a whole number",
                           "name: bad\nphases:\n  - kind: step\n    repeats: @@2.5\n"),
    "type_levels_scalar": ("levels is an integer",
                           "name: bad\nphases:\n  - kind: step\n    levels: @@8000\n"),
    "type_rate_bool": ("rate_hz is a boolean", OK_STEP + "rate_hz: @@yes\n"),
    "type_controllers_list": ("controllers is a list", OK_STEP + "controllers: @@[C1, C2]\n"),
    "type_phases_mapping": ("phases is a mapping", "name: bad\nphases:\n  @@kind: step\n"),
    "type_question_text": ("questions[0] is a string",
                           "name: bad\nphases:\n  - kind: user_study\n    questions:\n"
                           "      - @@How was it?\n"),
    "type_seed_text": ("seed is a string",
                       "name: bad\nphases:\n  - {kind: pseudorandom, seed: @@\"44\"}\n"),
    "type_delay_nan": ("not a finite number", OK_STEP + "delay_s: @@.nan\n"),
    "type_url_null": ("url is empty", OK_STEP + "hardware:\n  hand:\n    url:@@ \n"
                      "  sensors: {url: fsrsim://rig}\n"),
    "type_force_map_short": ("allowed: at least 3", OK_STEP + "calibration:\n  force_map: @@[0.02, -2.86]\n"),
    "type_force_map_long": ("allowed: exactly 3",
                            OK_STEP + "calibration:\n  force_map: @@[0.02, -2.86, 157.2, 1]\n"),
    "type_hand_size_key": ("key 'small' in calibration.q0_by_hand_size",
                           OK_STEP + "calibration:\n  q0_by_hand_size: {@@small: 8500}\n"),
    "type_seed_date": ("seed is a date",
                       "name: bad\nphases:\n  - kind: pseudorandom\n    seed: @@2020-01-01\n"),
    "type_order_number": ("allowed: blocks, shuffled, fixed",
                          "name: bad\nphases:\n  - {kind: user_study, order: @@3}\n"),
    # --- out of range --------------------------------------------------------------------------
    "range_safety_q_max": ("allowed: 0 to 19000", OK_STEP + "safety:\n  q_max: @@20000\n"),
    "range_step_level_high": ("allowed: 0 to 19000",
                              "name: bad\nphases:\n  - kind: step\n    levels: [8000, @@19500]\n"),
    "range_step_level_negative": ("allowed: 0 to 19000",
                                  "name: bad\nphases:\n  - kind: step\n    levels: [@@-5, 8000]\n"),
    "range_pseudorandom_q_max": ("allowed: 0 to 19000",
                                 "name: bad\nphases:\n  - {kind: pseudorandom, seed: 1, "
                                 "q_max: @@25000}\n"),
    "range_level_above_safety": ("above safety.q_max",
                                 "name: bad\nsafety: {q_max: 15000}\nphases:\n  - kind: step\n"
                                 "    levels: [8000, @@16000]\n"),
    "range_f_max_negative": ("f_max_n is -5", OK_STEP + "safety:\n  f_max_n: @@-5\n"),
    "range_trip_zero": ("allowed: more than 0", OK_STEP + "safety:\n  f_h_trip_n: @@0\n"),
    "range_hold_zero": ("hold_s is 0", "name: bad\nphases:\n  - kind: step\n    hold_s: @@0\n"),
    "range_hold_negative": ("hold_s is -1",
                            "name: bad\nphases:\n  - {kind: pseudorandom, seed: 4, hold_s: @@-1}\n"),
    "range_f_int_negative": ("F_int is -3", OK_STEP + "controllers:\n  X: {w: 0.5, F_int: @@-3}\n"),
    "range_w_above_one": ("allowed: 0 to 1", OK_STEP + "controllers:\n  X: {w: @@1.5, F_int: 3}\n"),
    "range_contact_negative": ("contact_threshold_n is -0.1",
                               OK_STEP + "calibration:\n  contact_threshold_n: @@-0.1\n"),
    "range_hand_id_zero": ("allowed: 1 to 128", OK_STEP + "hardware:\n  hand: {id: @@0}\n"),
    "range_baudrate": ("allowed: 2000000, 460800", OK_STEP + "hardware:\n  hand: {baudrate: @@9600}\n"),
    "range_rate_zero": ("allowed: 1 to 5000", OK_STEP + "rate_hz: @@0\n"),
    "range_scale_one": ("allowed: 2 to 11", "name: bad\nphases:\n  - {kind: user_study, scale: @@1}\n"),
    "range_repetitions_zero": ("repetitions is 0",
                               "name: bad\nphases:\n  - {kind: user_study, repetitions: @@0}\n"),
    "range_q0_value": ("allowed: 0 to 19000", OK_STEP + "calibration:\n  q0_by_hand_size: {1: @@25000}\n"),
    "range_q0_above_safety": ("above safety.q_max",
                              OK_STEP + "safety: {q_max: 11000}\ncalibration:\n"
                              "  q0_by_hand_size: {1: 8500, 2: @@12000}\n"),
    "range_q_limit_above_safety": ("above safety.q_max",
                                   "name: bad\nsafety: {q_max: 12000}\nphases:\n"
                                   "  - kind: calibrate_q0\n    q_limit: @@15000\n"),
    # --- semantic ------------------------------------------------------------------------------
    "sem_undefined_controller_study": ("'C9', which is not defined",
                                       "name: bad\ncontrollers: {C1: {preset: C1}}\nphases:\n"
                                       "  - kind: user_study\n    controllers: [C1, @@C9]\n"),
    "sem_undefined_controller_delay": ("'C4', which is not defined",
                                       "name: bad\ncontrollers: {C1: {preset: C1}}\nphases:\n"
                                       "  - kind: delay_preference\n    controller: @@C4\n"),
    "sem_missing_seed_pseudorandom": ("has no seed",
                                      "name: bad\nphases:\n  - @@kind: pseudorandom\n    count: 44\n"),
    "sem_missing_seed_shuffled": ("order: shuffled but no seed",
                                  "name: bad\nphases:\n  - kind: user_study\n    order: @@shuffled\n"),
    "sem_q_min_not_below_q_max": ("is not below q_max",
                                  "name: bad\nphases:\n  - {kind: pseudorandom, seed: 1, q_min: 9000, "
                                  "q_max: @@9000}\n"),
    "sem_count_exceeds_levels": ("exceeds the 21 distinct levels",
                                 "name: bad\nphases:\n  - {kind: pseudorandom, seed: 1, q_min: 100, "
                                 "q_max: 120, count: @@44}\n"),
    "sem_force_map_not_increasing": ("force_map is not increasing",
                                     OK_STEP + "calibration:\n  force_map: @@[0.02, -5.0, 10.0]\n"),
    "sem_fsr_cubic_negative_slope": ("fsr.cubic is not increasing",
                                     OK_STEP + "calibration:\n  fsr: {cubic: @@[0, 0, -0.049]}\n"),
    "sem_fsr_cubic_turns_early": ("it turns at F_h",
                                  OK_STEP + "calibration:\n  fsr:\n    cubic: @@[-1.0e-6, 0, 0.049]\n"),
    "sem_empty_phases": ("phases is empty", "name: bad\nphases: @@[]\n"),
    "sem_missing_phases": ("lacks the key 'phases'", "@@name: bad\ndescription: nothing to do\n"),
    "sem_missing_name": ("lacks the key 'name'", "@@phases:\n  - kind: step\n"),
    "sem_missing_kind": ("lacks the key 'kind'", "name: bad\nphases:\n  - @@hold_s: 3\n"),
    "sem_unknown_kind": ("allowed: calibrate_q0, step", "name: bad\nphases:\n  - kind: @@squeeze\n"),
    "sem_duplicate_phase_names": ("named 'step' like phases[0]",
                                  "name: bad\nphases:\n  - kind: step\n  - @@kind: step\n"),
    "sem_controller_two_shapes": ("allowed: {preset: P|C1..C5}, {w, F_int} or {k}",
                                  OK_STEP + "controllers:\n  C1: @@{preset: C1, w: 0.5}\n"),
    "sem_controller_w_only": ("controller X has w;", OK_STEP + "controllers:\n  X: @@{w: 0.5}\n"),
    "sem_controller_unknown_preset": ("allowed: P, C1, C2, C3, C4, C5",
                                      OK_STEP + "controllers:\n  X: {preset: @@C7}\n"),
    "sem_f_int_above_f_max": ("above safety.f_max_n",
                              OK_STEP + "safety: {f_max_n: 30}\ncontrollers:\n  C3: {preset: @@C3}\n"),
    "sem_load_cell_on_fsr": ("is an FSR",
                             "name: bad\nphases:\n  - kind: fsr_calibration\n    load_cell: "
                             "{channel: @@1}\n"),
    "sem_load_cell_not_streamed": ("is not streamed",
                                   "name: bad\nphases:\n  - kind: fsr_calibration\n"
                                   "    load_cell: {channel: @@3}\n"),
    "sem_load_cell_two_sources": ("needs exactly one source",
                                  "name: bad\nhardware: {sensors: {channels: 4}}\nphases:\n"
                                  "  - kind: fsr_calibration\n    load_cell: @@{channel: 3, "
                                  "file: palm.csv}\n"),
    "sem_delay_start_outside": ("start_s 0.8 is outside",
                                "name: bad\nphases:\n  - {kind: delay_preference, max_s: 0.5, "
                                "start_s: @@0.8}\n"),
    "sem_delay_min_not_below_max": ("is not above min_s",
                                    "name: bad\nphases:\n  - {kind: delay_preference, min_s: 0.3, "
                                    "max_s: @@0.2}\n"),
    "sem_hand_size_unknown": ("hand size 7 is not in",
                              "name: bad\nphases:\n  - {kind: calibrate_q0, mode: hand_size, "
                              "hand_size: @@7}\n"),
    "sem_study_controller_twice": ("listed twice",
                                   "name: bad\nphases:\n  - kind: user_study\n"
                                   "    controllers: [C1, C2, @@C1]\n"),
    "sem_question_ids_repeat": ("question id 'Q1' is used twice",
                                "name: bad\nphases:\n  - kind: user_study\n    questions:\n"
                                "      - {id: Q1, text: a, low: l, high: h}\n"
                                "      - {id: @@Q1, text: b, low: l, high: h}\n"),
    "sem_start_q_not_below_limit": ("is not above start_q",
                                    "name: bad\nphases:\n  - {kind: calibrate_q0, start_q: 9000, "
                                    "q_limit: @@8000}\n"),
    "sem_no_controllers": ("controllers is empty", OK_STEP + "controllers: @@{}\n"),
    "sem_name_pattern": ("allowed: text matching", "name: @@My Study\nphases:\n  - kind: step\n"),
    "encoding_not_utf8": ("not UTF-8", "name: bad\ndescription: caf@@\xe9\nphases:\n  - kind: step\n"),
}


def main() -> None:
    for old in HERE.glob("*.yaml"):
        old.unlink()
    for case, (fragment, body) in CASES.items():
        assert body.count("@@") == 1, case
        text = "#\n" + body  # placeholder header line, replaced below
        offset = text.index("@@")
        before = text[:offset]
        line = before.count("\n") + 1
        col = offset - (before.rfind("\n") + 1) + 1
        header = f"# expect {line}:{col}: {fragment}"
        out = header + "\n" + body.replace("@@", "")
        encoding = "latin-1" if case.startswith("encoding_") else "utf-8"
        (HERE / f"{case}.yaml").write_bytes(out.encode(encoding))
    print(f"{len(CASES)} bad protocols written to {HERE}")


if __name__ == "__main__":
    main()
