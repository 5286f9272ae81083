"""The report's verdict per airframe: never pooled across airframes, and whether the iPD's
advantage carries over said from the paired ratios of each."""

import pytest

from quadmfc.studies import report, verdict


def flown(pd: float, ipd: float) -> dict:
    """One scenario without randomness, two seeds: an exact ratio pd / ipd."""
    return {"pd": {"rmse": [pd, pd], "status": ["ok", "ok"]},
            "ipd": {"rmse": [ipd, ipd], "status": ["ok", "ok"]}}


RESULTS = {"crazyflie-a": flown(1.0, 2.0), "a": flown(2.0, 1.0), "b": flown(3.0, 1.0),
           "crazyflie-b": flown(2.0, 1.0)}
AIRFRAME = {"a": "hummingbird", "b": "hummingbird", "crazyflie-a": "crazyflie",
            "crazyflie-b": "crazyflie"}


def test_results_split_by_airframe_the_paper_s_first():
    by = verdict.per_airframe(RESULTS, AIRFRAME, ("hummingbird",))
    assert list(by) == ["hummingbird", "crazyflie"]
    assert list(by["hummingbird"]) == ["a", "b"]
    assert list(by["crazyflie"]) == ["crazyflie-a", "crazyflie-b"]
    # each airframe's verdict from its own scenarios alone
    assert "on 2 of 2 scenarios" in verdict.conclusion(by["hummingbird"])
    assert "on 1 of 2 scenarios and is reversed on 1" in verdict.conclusion(by["crazyflie"])


@pytest.mark.parametrize("cf, how", [
    ((flown(2.0, 1.0), flown(2.0, 1.0)), "the advantage carries over"),
    ((flown(1.0, 2.0), flown(2.0, 1.0)), "the advantage carries over in part"),
    ((flown(1.0, 2.0), flown(1.0, 1.0)), "the advantage does not carry over"),
])
def test_carry_over_is_said_from_the_ratios(cf, how):
    results = {"a": flown(2.0, 1.0), "b": flown(3.0, 1.0), "crazyflie-a": cf[0],
               "crazyflie-b": cf[1]}
    sentence = verdict.carry_over(verdict.per_airframe(results, AIRFRAME, ("hummingbird",)))
    assert sentence.startswith("Airframes: at the stated gains ipd has the lower RMSE than pd "
                               "on hummingbird 2 of 2, crazyflie ")
    assert sentence.endswith(f": {how}.")


def test_one_airframe_says_nothing_of_carrying_over():
    assert verdict.carry_over(verdict.per_airframe({"a": flown(2.0, 1.0)}, AIRFRAME)) == ""


def test_the_tuning_set_is_the_tuned_airframe_s():
    from quadmfc import scenario

    assert {scenario.load(n).vehicle for n in report.TUNING_SET} == {report.TUNED_AIRFRAME}
