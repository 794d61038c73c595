"""The assumed theta2 axis: the paper's PID gains give a stable, well-damped step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pamid.control import laws
from pamid.control.loop import run_loop
from pamid.control.plants.arm import TwoAxisInputs
from pamid.control.plants.two_axis import RAxis, TwoAxisPlant
from pamid.control.references import step
from pamid.models.arm import ARM_PARAMS, ArmModel


def theta2_step(start_deg, end_deg, duration=8.0, ts=0.01):
    plant = TwoAxisPlant()
    th = ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :]
    c, _ = plant.pack(th, active=True)
    ch, _ = ArmModel().pack(th)
    t = np.arange(int(duration / ts) + 1) * ts
    ref1 = np.zeros((t.size, 4))
    ref2 = step(t, [1.0], [math.radians(end_deg)], initial=math.radians(start_deg)).T.copy()
    x0 = np.array([0.0, 0.0, 300e3, 300e3, math.radians(start_deg), 0.0, RAxis().pressure_for(math.radians(start_deg))])
    inp = TwoAxisInputs(
        ref1=ref1,
        ref2=ref2,
        x0=x0,
        c_plant=c[:, 0],
        c_ctrl=ch[:, 0],
        g2=np.array([3.0, 0.12, 0.04, 0.01, 180 / math.pi, (x0[6] - 101_300) / 1e5]),
        ts=ts,
        substeps=10,
    )
    r = run_loop(laws.hosmc, np.array([[17.6953], [384.302], [776.93]]), inp, record=True)
    return t, np.degrees(r.traces[:, 1, 0]), r


@pytest.mark.parametrize(
    "start, end, max_rise", [(60.0, 90.0, 1.5), (90.0, 120.0, 1.5), (70.0, 110.0, 1.5), (100.0, 70.0, 5.0)]
)
def test_paper_pid_gives_a_well_damped_theta2_step(start, end, max_rise):
    t, th2, r = theta2_step(start, end)
    assert r.status[0] == 0
    size = end - start
    progress = (th2 - start) / size  # 0 before the step, 1 at the target
    after = t >= 1.0
    assert progress[after].max() < 1.06  # overshoot within 6 % of the step (about 5 % measured)
    rise = t[after][np.argmax(progress[after] >= 0.9)] - 1.0
    assert 0.1 < rise < max_rise  # s; downward steps vent and wait for the small integral
    assert abs(th2[-1] - end) < 0.02 * abs(size)  # settled within 2 %
    # well damped: after the first overshoot and return, every later swing is below 2 % of
    # the step and at most half the one before
    x = th2[after]
    turn = np.flatnonzero(np.diff(np.sign(np.diff(x))) != 0) + 1
    swings = np.abs(np.diff(x[turn]))
    assert np.all(swings[1:] < 0.02 * abs(size))
    assert np.all(swings[2:] <= 0.5 * swings[1:-1])


def test_holding_pressure_balances_the_spring():
    ra = RAxis()
    p = ra.pressure_for(math.radians(90))
    assert 1e5 < p - 101_300 < 10e5  # within the regulator's 0-10 bar
    t, th2, r = theta2_step(90.0, 90.0, duration=2.0)
    assert np.max(np.abs(th2 - 90.0)) < 0.05  # deg: at rest on its holding pressure
