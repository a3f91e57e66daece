"""The instructed teacher (groove): the level it sets follows what it sees, after its delay,
with the visual noise it is given, and its reactive co-contraction only where no contact
is expected. Driven by prescribed percepts, not by a simulation."""

from __future__ import annotations

import numpy as np
import pytest

import vistiff
from vistiff.errors import InvalidArgumentError
from vistiff.tasks.groove import FLOOR_TOP, WALL_TOP
from vistiff.teach import (
    HUMAN,
    LEVELS,
    InstructedTeacher,
    Instruction,
    StiffnessInterface,
    groove_instructions,
    groove_strategy,
)

K_MAX = 2000.0


def _teacher(reactive: bool = True, seed: int = 0, params=HUMAN) -> tuple:
    task = vistiff.make("groove", seed=0)
    rng = np.random.default_rng(seed)
    teacher = InstructedTeacher(groove_strategy(task), StiffnessInterface(), rng,
                                groove_instructions(task, rng, params), params=params,
                                reactive=reactive)
    return task, teacher


def _hold(teacher, tip, seconds: float, t0: float = 0.0, error=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Show the teacher the tip at ``tip`` with the robot ``error`` behind its target for
    ``seconds``; its stiffness command at every 1 ms read."""
    k = []
    dt = 0.001
    for i in range(int(round(seconds / dt))):
        teacher.read(t0 + i * dt, dt)
        teacher.observe(np.asarray(tip), np.asarray(tip) + error)
        k.append(teacher.stiffness_command)
    return np.array(k)


def _points(task) -> dict:
    b = task.base_pos()
    return {"air": b + [0.015, 0.08, WALL_TOP + 0.06],
            "insertion": b + [0.015, 0.0, WALL_TOP + 0.03],
            "groove": b + [0.06, 0.0, FLOOR_TOP + 0.002]}


@pytest.mark.parametrize("segment", ["air", "insertion", "groove"])
def test_the_commanded_level_is_the_instructed_one_for_what_it_sees(segment) -> None:
    """Zero error (nothing reactive): after settling, the mean command is the level of the
    segment where the tip is, as a fraction of the range, within the motor noise."""
    task, teacher = _teacher()
    tip = _points(task)[segment]
    teacher.reset(tip)
    k = _hold(teacher, tip, 3.0)
    level = {"air": "high", "insertion": "medium", "groove": "low"}[segment]
    assert teacher.segment == segment
    assert k[-1500:].mean() == pytest.approx(LEVELS[level] * K_MAX, rel=0.1)


def test_the_level_changes_after_the_reaction_delay_with_the_finger_lag() -> None:
    task, teacher = _teacher(seed=1)
    p = _points(task)
    teacher.reset(p["air"])
    _hold(teacher, p["air"], 2.0)
    k = _hold(teacher, p["groove"], 2.0, t0=2.0)
    change = next(t for t, seg in teacher.segment_log if seg == "groove")
    assert HUMAN.reaction_delay <= change - 2.0 < HUMAN.reaction_delay + 0.01
    # A quarter-second lag: one time constant after the change, 63 % of the way down
    # (the noise is 10 % of the command).
    i = int(round((change - 2.0 + HUMAN.finger_time) / 0.001))
    expected = LEVELS["low"] * K_MAX + np.exp(-1) * (LEVELS["high"] - LEVELS["low"]) * K_MAX
    assert k[i - 20:i + 20].mean() == pytest.approx(expected, rel=0.15)


def test_reactive_co_contraction_adds_only_where_no_contact_is_expected() -> None:
    """A held 3 mm error: in the air it stiffens the arm beyond the instructed level (and
    not with reactive=False); in the groove the teacher knows why the robot lags."""
    err = (0.003, 0.0, 0.0)
    for segment, more in (("air", True), ("groove", False)):
        for reactive in (True, False):
            task, teacher = _teacher(reactive=reactive, seed=2)
            tip = _points(task)[segment]
            teacher.reset(tip)
            k = _hold(teacher, tip, 1.5, error=err)[-500:].mean()
            level = LEVELS["high" if segment == "air" else "low"] * K_MAX
            if more and reactive:
                assert k > level * 1.05
            else:
                assert k == pytest.approx(level, rel=0.1)


def test_what_it_sees_carries_the_visual_noise_it_is_given() -> None:
    """The seen tip differs from the true one with the standard deviation of
    HumanModelParams.visual_noise (an OU process: over 40 correlation times)."""
    _, teacher = _teacher(seed=3)
    tip = np.array([0.4, 0.1, 0.2])
    teacher.reset(tip)
    seen = []
    for i in range(20000):
        teacher.read(i * 0.001, 0.001)
        teacher.observe(tip, tip)
        seen.append(teacher._percept(i * 0.001).tip - tip)
    seen = np.array(seen[1000:])
    assert seen.std(axis=0) == pytest.approx(np.full(3, HUMAN.visual_noise), rel=0.35)


def test_bad_strategies_and_levels_are_refused() -> None:
    task = vistiff.make("groove", seed=0)
    with pytest.raises(InvalidArgumentError, match="strategy"):
        InstructedTeacher(groove_strategy(task), StiffnessInterface(),
                          np.random.default_rng(0), strategy="stiff")
    with pytest.raises(InvalidArgumentError, match="level"):
        Instruction("very high", False, "air")
    with pytest.raises(ValueError, match="visual_noise"):
        type(HUMAN)(visual_noise=float("nan"))


def test_the_screw_teacher_waits_once_per_cycle_for_the_seat_it_sees() -> None:
    """Peternel's screw segments: off to seat, high to turn (after waiting until the blade is
    seen seated, or the timeout), off to withdraw, high back in the air; a wait ends for
    good within its cycle."""
    from vistiff.teach.instructed import SEAT_TIMEOUT, Percept, screw_instructions

    task = vistiff.make("screw", seed=0)
    params = type(HUMAN)(visual_noise=0.0)  # the seen head exactly where it is
    strategy = screw_instructions(task, np.random.default_rng(0), params)
    top = task.head_top()
    on_head, in_slot = top + [0, 0, 0.0], top - [0, 0, 0.006]
    press = np.array([0.0, 0.0, -12.0])

    def at(segment, tip, waited=0.0, felt=press):
        return strategy(Percept(0.0, tip, felt, segment, waited))

    assert at(0, on_head).level == at(1, on_head).level == "off"
    first = at(2, on_head)
    assert first.hold and first.level == "off"
    assert at(2, on_head, waited=SEAT_TIMEOUT - 0.01).hold
    late = at(2, on_head, waited=SEAT_TIMEOUT)
    assert not late.hold and late.level == "high"
    assert not at(2, on_head).hold  # released for this cycle: no second wait
    assert at(3, on_head).level == "off" and at(4, on_head + [0, 0, 0.01]).level == "high"
    assert at(2, on_head).hold  # a new cycle waits again
    seated = at(2, in_slot)
    assert not seated.hold and seated.level == "high"
    assert at(3, in_slot).level == "off"
    assert not at(2, on_head, felt=np.zeros(3)).hold  # not pressing: nothing to wait for


def test_the_cut_teacher_relaxes_in_free_motion_braces_on_the_bar_and_lets_go_once_through():
    """Xia's cutting: off above the bar (its compliant lag expected), high from the moment
    the blade is seen on the bar, off once the bar is seen severed (after the reaction
    delay), and it does not relax while the blade bounces above the bar mid-cut."""
    from types import SimpleNamespace

    from vistiff.tasks.cut import BOARD_TOP
    from vistiff.teach import cut_instructions
    from vistiff.teach.instructed import ON_THE_BAR, Percept

    task = SimpleNamespace(thickness=0.03, severed_at=float("nan"))
    params = type(HUMAN)(visual_noise=0.0)
    strategy = cut_instructions(task, np.random.default_rng(0), params)
    top = BOARD_TOP + 0.03

    def at(t, z):
        return strategy(Percept(t, np.array([0.5, 0.0, z]), np.zeros(3)))

    free = at(0.0, top + 0.05)
    assert (free.level, free.contact_expected, free.lag_expected) == ("off", False, True)
    assert at(0.1, top + ON_THE_BAR + 0.001).level == "off"
    on = at(0.2, top + ON_THE_BAR - 0.001)
    assert (on.level, on.contact_expected, on.segment) == ("high", True, "cutting")
    assert at(0.3, top + 0.02).level == "high"  # bounced up: still cutting
    task.severed_at = 1.0
    assert at(1.0 + params.reaction_delay - 0.01, BOARD_TOP).level == "high"
    through = at(1.0 + params.reaction_delay, BOARD_TOP)
    assert (through.level, through.segment) == ("off", "through")


def test_a_compliance_the_teacher_chose_does_not_make_it_co_contract() -> None:
    """The same 1 cm lag in free motion: with ``lag_expected`` the command stays at the
    instructed level; without it the reactive co-contraction stiffens the arm."""
    from vistiff.teach.instructed import Instruction as Instr

    for expected in (True, False):
        def strategy(p, expected=expected):
            return Instr("low", False, "free motion", lag_expected=expected)

        teacher = InstructedTeacher(groove_strategy(vistiff.make("groove", seed=0)),
                                    StiffnessInterface(), np.random.default_rng(4), strategy)
        tip = np.array([0.4, 0.0, 0.3])
        teacher.reset(tip)
        k = _hold(teacher, tip, 1.5, error=(0.01, 0.0, 0.0))[-500:].mean()
        if expected:
            assert k == pytest.approx(LEVELS["low"] * K_MAX, rel=0.1)
        else:
            assert k > 2 * LEVELS["low"] * K_MAX
