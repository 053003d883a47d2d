"""One participant-id rule and the two seed derivations, with values frozen bit for bit."""

from __future__ import annotations

import pytest

from orchestrator.core.ids import PARTICIPANT_ID_RULE, is_participant_id
from orchestrator.core.seeds import schedule_seed, sim_participant_seed


@pytest.mark.parametrize("good", ["P01", "ref01", "a", "x" * 32, "S-1_b", "9z"])
def test_pseudonyms_are_accepted(good):
    assert is_participant_id(good)


@pytest.mark.parametrize("bad", ["", "-lead", "_x", "a b", "../x", "P/1", "P01\n", "x" * 33,
                                 "Pé"])
def test_ids_that_are_not_safe_folder_names_or_look_like_options_are_refused(bad):
    assert not is_participant_id(bad)


def test_the_rule_in_words_says_what_the_pattern_checks():
    assert PARTICIPANT_ID_RULE.startswith("1-32") and "starting with a letter or digit" in (
        PARTICIPANT_ID_RULE)


def test_schedule_seed_is_the_sha256_derivation_recorded_sessions_were_drawn_with():
    assert schedule_seed(0, "P01") == 8847033418888791412
    assert schedule_seed(0, "P01") != schedule_seed(1, "P01") != schedule_seed(1, "P02")
    assert 0 <= schedule_seed(123, "z") < 2**63


def test_sim_participant_seed_is_the_crc32_derivation_dry_runs_were_drawn_with():
    assert sim_participant_seed("ref01", 7) == 2332738271  # crc32("ref01") ^ 7
    assert sim_participant_seed("SOAK1", None) == sim_participant_seed("SOAK1", 0) == 1240300398
    assert sim_participant_seed("P01", 1) != sim_participant_seed("P01", 2)
