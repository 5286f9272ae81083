"""The report's sentences on a sweep's hardest point: what is pooled, what is flagged, what is
failed, and no interval where one flight gives none."""

import pyarrow as pa
import pytest

from quadmfc.studies import report


def table(rows):
    return pa.Table.from_pylist([{"controller": c, "k": 1.0, "rmse_3d": v, "status": s}
                                 for c, v, s in rows])


def test_oscillating_is_flagged_not_pooled_and_one_flight_has_no_interval():
    text = report.hardest(table([("pd", 0.1, "ok"), ("pd", 0.3, "oscillating"),
                                 ("ipd", 0.05, "ok"), ("ipd", 0.07, "ok"),
                                 ("indi", None, "diverged")]), "k", 1.0)
    assert "ipd has the lowest median RMSE" in text
    assert "ipd median 0.06 m (mean 95 % CI [" in text and "0 of 2 failed;" in text
    # pd's median is its ok flight's alone: 0.1, not the median of 0.1 and 0.3
    assert ("pd median 0.1 m (one flight: no interval), 0 of 2 failed, 1 flagged oscillating "
            "(not in the median)") in text
    assert "indi: no flight ok of 1 (1 of 1 failed)" in text


@pytest.mark.parametrize("status", ["no_takeoff", "controller_error", "crashed"])
def test_every_other_code_is_a_failure(status):
    text = report.hardest(table([("pd", 0.1, "ok"), ("pd", None, status)]), "k", 1.0)
    assert "pd median 0.1 m (one flight: no interval), 1 of 2 failed." in text
