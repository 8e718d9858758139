"""A flood of refused messages is counted in full but reported once per topic and kind of
reason every few seconds (tac.runtime.refusal_log), naming how many were held."""

from __future__ import annotations

from tac.runtime.refusal_log import RefusalLog, reason_kind


def test_a_flood_is_one_report_per_topic_and_kind_per_period():
    log = RefusalLog(period_s=5.0)
    said = [log.offer("/ibr/dc6/status", "unsigned DcStatus (no signature)", 0.01 * i)
            for i in range(100)]
    assert said[0] == "refused message on /ibr/dc6/status: unsigned DcStatus (no signature)"
    assert said[1:] == [None] * 99 and log.total == 100 and log.held("/ibr/dc6/status") == 99
    # another kind, another topic: reported at once
    assert "bad signature" in log.offer("/ibr/dc6/status", "bad signature (forged)", 1.0)
    assert log.offer("/ibr/dc7/status", "unsigned DcStatus (no signature)", 1.0) is not None
    # after the period, with what was held
    text = log.offer("/ibr/dc6/status", "unsigned DcStatus (no signature)", 5.5)
    assert text.endswith("(99 more unsigned since the last report)")
    assert log.held("/ibr/dc6/status") == 0 and log.total == 103


def test_kinds_are_bounded_whatever_the_attacker_varies():
    assert reason_kind("wrong key id 'deadbeef00000000' (dc6's key is 'x')") == "wrong key id"
    assert reason_kind("wrong key id 'feedface00000000' (dc6's key is 'x')") == "wrong key id"
    assert reason_kind("stale stamp: t=0.000 s ...") == "stale"
    assert reason_kind("something else") == "other"
