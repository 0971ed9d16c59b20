"""Fault plans parsed from URL options, and reproducible wire faults."""

from __future__ import annotations

import pytest

from firmware_sim.faults import FaultInjector, FaultPlan, TimedFault, parse_faults


def fates(plan: FaultPlan, n: int = 400) -> list[str | None]:
    injector = FaultInjector(plan)
    frame = bytes(range(20))
    out = []
    for _ in range(n):
        fate = injector.on_reply(frame)
        assert fate.frame is None or len(fate.frame) == len(frame)
        out.append(fate.note)
    return out


def test_same_seed_same_faults_other_seed_other_faults() -> None:
    plan = FaultPlan(drop=0.2, corrupt=0.1, seed=7)
    assert fates(plan) == fates(plan)
    assert fates(plan) != fates(FaultPlan(drop=0.2, corrupt=0.1, seed=8))


def test_rates_follow_the_probabilities() -> None:
    notes = fates(FaultPlan(drop=0.25, corrupt=0.5, seed=1), n=4000)
    drops, corrupts = notes.count("drop") / 4000, notes.count("corrupt") / 4000
    assert drops == pytest.approx(0.25, abs=0.03)
    assert corrupts == pytest.approx(0.75 * 0.5, abs=0.03)  # drawn among frames not dropped


def test_corrupt_flips_exactly_one_byte() -> None:
    injector = FaultInjector(FaultPlan(corrupt=1.0, seed=3))
    frame = bytes(range(50))
    for _ in range(50):
        out = injector.on_reply(frame).frame
        assert out is not None
        assert sum(a != b for a, b in zip(out, frame, strict=True)) == 1


def test_parse_all_options() -> None:
    options = {"drop": ["0.1"], "corrupt": ["0.05"], "delay_ms": ["40"], "seed": ["9"],
               "vanish": ["2@1.5-3"], "fault": ["1:overload@2,3:voltage@0.5"], "log": ["x"]}
    plan = parse_faults(options)
    assert options == {"log": ["x"]}  # only its own keys are taken
    assert (plan.drop, plan.corrupt, plan.delay_s, plan.seed) == (0.1, 0.05, 0.04, 9)
    assert sorted(plan.timed, key=lambda f: f.at) == [
        TimedFault(0.5, 3, "voltage"), TimedFault(1.5, 2, "vanish", until=3.0),
        TimedFault(2.0, 1, "overload"), TimedFault(3.0, 2, "return")]


@pytest.mark.parametrize(("key", "value"), [
    ("drop", "1.5"), ("drop", "lots"), ("corrupt", "-0.1"), ("delay_ms", "-1"), ("seed", "x"),
    ("vanish", "2@3-1"), ("vanish", "2"), ("vanish", "300@1-2"), ("fault", "1:melt@1"),
    ("fault", "1:overload"), ("fault", "1:overload@-2"),
])
def test_bad_values_name_the_option(key: str, value: str) -> None:
    with pytest.raises(ValueError, match=key):
        parse_faults({key: [value]})


def test_due_returns_each_fault_once_in_time_order() -> None:
    injector = FaultInjector(FaultPlan(timed=(TimedFault(2.0, 1, "shock"),
                                              TimedFault(1.0, 2, "encoder"))))
    assert injector.due(0.5) == []
    assert injector.due(2.5) == [TimedFault(1.0, 2, "encoder"), TimedFault(2.0, 1, "shock")]
    assert injector.due(9.0) == []
