"""The report's verdict on made-up numbers: paired ratios with their interval, an exact ratio
said to be exact, wins and losses counted only beyond the interval, flagged and ended flights
marked in the results table and never ranked."""

import pytest

from quadmfc.studies import verdict


def flown(**per):
    """scenario -> controller -> (rmse per seed, status per seed)."""
    return {name: {c: {"rmse": list(r), "status": list(s)} for c, (r, s) in ctrl.items()}
            for name, ctrl in per.items()}


OK2 = ["ok", "ok"]
NUMBERS = flown(
    hover=dict(pd=([0.2, 0.2], OK2), ipd=([0.1, 0.1], OK2)),  # nothing random: exactly 2
    wind=dict(pd=([0.30, 0.33, 0.36, 0.31], ["ok"] * 4),
              ipd=([0.10, 0.10, 0.12, 0.10], ["ok"] * 4)),
    square=dict(pd=([0.01, 0.012, 0.011], ["ok"] * 3),
                ipd=([0.02, 0.011, None], ["ok", "oscillating", "crashed"])),
)


def test_an_exact_ratio_is_said_to_be_exact_and_a_measured_one_has_its_interval():
    rows = {r[0]: r[1] for r in verdict.ratio_table(NUMBERS, [("pd", "ipd")])[1:]}
    assert rows["hover"] == "2 (the same for all 2 seeds: nothing random)"
    assert rows["wind"].startswith("3.1 [95 % CI ")  # the mean of 3, 3.3, 3 and 3.1
    # square: the oscillating and the crashed seeds are left out, said so: the one left
    # decides, without an interval
    assert rows["square"] == ("0.5 (one seed: no interval), 2 seed(s) left out (a flight "
                              "flagged oscillating or ended early)")
    text = verdict.comparison(NUMBERS, "pd", "ipd", "At the paper's gains")
    assert "on 2 of 3 scenarios (hover, wind)" in text
    assert "a higher one on 1 (square)" in text


def test_wins_count_only_beyond_the_interval():
    rs = verdict.ratios(NUMBERS, "pd", "ipd")
    lo, hi = rs["wind"]["stats"]["ci_low"], rs["wind"]["stats"]["ci_high"]
    assert 1 < lo <= 3.1 <= hi
    assert rs["hover"]["exact"] and not rs["wind"]["exact"]
    assert rs["square"]["stats"]["n"] == 1  # the oscillating seed wins nothing


@pytest.mark.parametrize(("pd_ipd", "expected"), [
    ((0.2, 0.1), "Verdict: the claim holds."),
    ((0.1, 0.2), "Verdict: the claim does not hold."),
])
def test_the_conclusion_follows_the_numbers(pd_ipd, expected):
    a, b = pd_ipd
    numbers = flown(hover=dict(pd=([a, a], OK2), ipd=([b, b], OK2)))
    assert verdict.conclusion(numbers).startswith(expected)


def test_in_part_when_some_scenarios_go_the_other_way():
    numbers = flown(hover=dict(pd=([0.2, 0.2], OK2), ipd=([0.1, 0.1], OK2)),
                    square=dict(pd=([0.1, 0.1], OK2), ipd=([0.2, 0.2], OK2)))
    text = verdict.conclusion(numbers)
    assert text.startswith("Verdict: the claim holds in part.")
    assert "on 1 of 2 scenarios and is reversed on 1" in text


def test_the_table_marks_flagged_and_ended_flights():
    rows = verdict.table(NUMBERS)
    assert rows[0] == ["controller", "hover", "wind", "square"]
    ipd = dict(zip(rows[0], rows[2], strict=True))
    assert verdict.FLAG in ipd["square"] and "crashed 1/3" in ipd["square"]
    assert ipd["hover"] == "0.1"  # the same for every seed: no range
    assert ipd["wind"].startswith("0.105 (0.1-0.12)")


def test_the_best_is_never_one_that_did_not_fly_to_the_end():
    numbers = flown(hover=dict(pd=([None], ["crashed"]), ipd=([0.3], ["ok"])))
    assert "hover ipd (0.3 m)" in verdict.best_per_scenario(numbers)


def test_a_flight_flagged_oscillating_wins_nothing():
    # the iPD's lower RMSE comes from flights flagged oscillating: no scenario is won
    numbers = flown(payload=dict(pd=([0.9, 0.9], OK2), ipd=([0.1, 0.1], ["oscillating"] * 2)))
    text = verdict.comparison(numbers, "pd", "ipd", "At the paper's gains")
    assert "on 0 of 1 scenarios" in text and "cannot be told apart on 1 (payload)" in text
    assert verdict.conclusion(numbers).startswith(
        "Verdict: the claim cannot be decided from these flights.")
