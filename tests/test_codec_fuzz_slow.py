"""Both frame codecs at 10 000 hypothesis examples per property (issue 7 item 4): the same
properties as tests/test_qb_codec_fuzz.py and tests/test_fsr_codec.py, run long. Marked slow;
``HANDSHAKE_CI_SCALE=ci`` (set by .ci/run) runs 1 000 each. No crash but FrameError, and no
corrupt frame accepted."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests import test_fsr_codec as fsr
from tests import test_qb_codec_fuzz as qb

SLOW_EXAMPLES = 1000 if os.environ.get("HANDSHAKE_CI_SCALE") == "ci" else 10_000
SLOW = settings(max_examples=SLOW_EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _inner(test):
    return test.hypothesis.inner_test  # the property itself, without its fast settings


@pytest.mark.slow
@SLOW
@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=8))
def test_qb_random_bytes_yield_only_checksummed_frames_10k(data, cuts):
    _inner(qb.test_random_bytes_yield_only_checksummed_frames)(data, cuts)


@pytest.mark.slow
@SLOW
@given(qb.good_frames(), st.integers(0, 1000), st.integers(0, 7))
def test_qb_a_bit_flip_yields_no_frame_10k(frame, pos, bit):
    _inner(qb.test_a_bit_flip_in_command_payload_or_checksum_yields_no_frame)(frame, pos, bit)


@pytest.mark.slow
@SLOW
@given(st.lists(st.tuples(qb.good_frames(), st.binary(max_size=12), st.booleans()), max_size=10))
def test_qb_interleaved_good_and_damaged_frames_never_pass_a_bad_checksum_10k(parts):
    _inner(qb.test_interleaved_good_and_damaged_frames_never_pass_a_bad_checksum)(parts)


@pytest.mark.slow
@SLOW
@given(st.binary(max_size=700))
def test_qb_param_list_parser_raises_only_frame_error_10k(data):
    _inner(qb.test_param_list_parser_raises_only_frame_error)(data)


@pytest.mark.slow
@SLOW
@given(st.binary(max_size=600))
def test_fsr_random_bytes_yield_only_frames_present_in_them_10k(noise):
    _inner(fsr.test_random_bytes_never_raise_and_yield_only_frames_present_in_them)(noise)


@pytest.mark.slow
@SLOW
@given(fsr.damaged_streams(), st.integers(1, 64))
def test_fsr_damaged_streams_yield_no_corrupt_sample_10k(case, chunk):
    _inner(fsr.test_damaged_streams_yield_no_corrupt_sample_and_resync_on_the_next_good_frame)(
        case, chunk)


@pytest.mark.slow
@SLOW
@given(fsr.data_frames, st.data())
def test_fsr_a_single_bit_flip_anywhere_is_always_caught_10k(frame, data):
    _inner(fsr.test_a_single_bit_flip_anywhere_is_always_caught)(frame, data)
