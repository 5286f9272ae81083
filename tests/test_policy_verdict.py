"""The sentence on what the learned policy buys against the iPD (the README's and the report's),
on made-up numbers: counted from the paired ratios, an ended flight said, nothing when the policy
was not flown."""

import pytest

from quadmfc.studies import verdict

WHAT = "the PD plus a correction learned by PPO"


def flown(**per):
    """scenario -> controller -> (rmse per seed, status per seed)."""
    return {name: {c: {"rmse": list(r), "status": list(s)} for c, (r, s) in ctrl.items()}
            for name, ctrl in per.items()}


OK = ["ok"]
NUMBERS = flown(
    square=dict(pd=([0.08], OK), ipd=([0.01], OK), ars=([0.04], OK)),
    wind=dict(pd=([0.4], OK), ipd=([0.01], OK), ars=([0.2], OK)),
    payload=dict(pd=([1.0], OK), ipd=([0.4], OK), ars=([None], ["crashed"])),
    hover=dict(pd=([0.2], OK), ipd=([0.3], OK), ars=([0.1], OK)),
)


def test_the_sentence_is_counted_from_the_numbers():
    text = verdict.learned(NUMBERS, "ars", WHAT)
    assert text.startswith(f"Learned against algebraic model-free control: `ars` ({WHAT})")
    # lower than the iPD on hover only (named), of the 3 scenarios where both flew to the end
    assert "lower RMSE than the ipd on 1 of 4 scenarios (hover) and than the pd on 3 of 4" in text
    assert "it did not fly payload to the end" in text
    assert text.endswith("on square its RMSE is 4 times the ipd's and 0.5 times the pd's.")
    assert "\n" not in text


@pytest.mark.parametrize("status", ["oscillating", "crashed"])
def test_a_flagged_or_ended_flight_wins_nothing(status):
    numbers = flown(square=dict(pd=([0.08], OK), ipd=([0.01], OK), ars=([0.001], [status])))
    text = verdict.learned(numbers, "ars", WHAT)
    assert "on 0 of 1 scenarios and than the pd on 0 of 1" in text
    assert "its RMSE is" not in text  # no clean number on the square to divide
    assert ("did not fly square to the end" in text) == (status == "crashed")


def test_nothing_is_said_of_a_policy_not_flown():
    assert verdict.learned(flown(square=dict(pd=([0.08], OK), ipd=([0.01], OK))), "ars",
                           WHAT) == ""
