"""The F/T low-pass: a 2nd-order Butterworth (unit DC gain, −3 dB at the cut-off), its reset at
steady state, and bit-for-bit the transposed direct form II written with numpy arrays."""

from __future__ import annotations

import numpy as np
import pytest

from tendtree.skills.errors import ConfigError
from tendtree.skills.filters import FT_CUTOFF_HZ, LowPass

DT = 0.002


def _reference(lp: LowPass, xs: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The same filter as numpy array expressions, state primed at rest on ``start``."""
    b0, b1, b2 = lp.b
    a1, a2 = float(lp.a[1]), float(lp.a[2])
    s2 = (b2 - lp.a[2]) * start
    s1 = (b1 - lp.a[1]) * start + s2
    out = []
    for x in xs:
        y = b0 * x + s1
        s1 = b1 * x - a1 * y + s2
        s2 = b2 * x - a2 * y
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("channels", [6, 3, 12])  # the wrench's unrolled step, and the loop
def test_output_is_bit_identical_to_the_array_form(channels):
    rng = np.random.default_rng(3)
    xs = rng.normal(0.0, 5.0, (3000, channels)) + np.linspace(0.0, 40.0, 3000)[:, None]
    lp = LowPass(FT_CUTOFF_HZ, DT, channels)
    ys = np.array([lp(x) for x in xs])
    assert np.array_equal(ys, _reference(lp, xs, xs[0]))


def test_unit_dc_gain_and_minus_3db_at_the_cutoff():
    lp = LowPass(FT_CUTOFF_HZ, DT, 2)
    lp.reset(np.zeros(2))
    step = np.array([lp(np.array([1.0, -2.0])) for _ in range(2000)])
    np.testing.assert_allclose(step[-1], [1.0, -2.0], atol=1e-9)
    assert step[:, 0].max() < 1.05  # Butterworth: about 4 % overshoot
    t = np.arange(20000) * DT
    lp.reset(np.zeros(2))
    y = np.array([lp(np.array([np.sin(2 * np.pi * FT_CUTOFF_HZ * ti), 0.0])) for ti in t])
    amplitude = np.abs(y[len(t) // 2 :, 0]).max()
    assert amplitude == pytest.approx(1 / np.sqrt(2.0), abs=0.01)


def test_reset_starts_at_rest_and_outputs_are_new_arrays():
    lp = LowPass(60.0, DT, 3)
    v = np.array([1.5, -0.5, 2.0])
    lp.reset(v)
    y1 = lp(v)
    np.testing.assert_allclose(y1, v, atol=1e-12)
    y1[:] = 0.0
    np.testing.assert_allclose(lp(v), v, atol=1e-12)  # the returned sample is not the state
    lp.reset()
    np.testing.assert_allclose(lp(v), v, atol=1e-12)  # an unprimed filter starts on its input


def test_cutoff_out_of_range_is_refused():
    with pytest.raises(ConfigError, match="cutoff"):
        LowPass(300.0, DT, 6)
    with pytest.raises(ConfigError, match="cutoff"):
        LowPass(0.0, DT, 6)


def test_step_on_floats_is_bit_identical_to_the_array_call():
    rng = np.random.default_rng(5)
    xs = rng.normal(0.0, 3.0, (500, 6))
    a, b = LowPass(FT_CUTOFF_HZ, DT, 6), LowPass(FT_CUTOFF_HZ, DT, 6)
    for x in xs:
        ya = a(x)
        yb = b.step(x.tolist())
        assert type(yb) is list and np.array_equal(ya, yb)


def test_a_sample_of_the_wrong_length_is_refused_and_leaves_the_state():
    lp = LowPass(FT_CUTOFF_HZ, DT, 3)
    lp.reset(np.ones(3))
    with pytest.raises(ValueError, match="3 channels, got 2"):
        lp.step([1.0, 2.0])
    with pytest.raises(ValueError, match="3 channels, got 4"):
        lp(np.zeros(4))
    np.testing.assert_allclose(lp(np.ones(3)), np.ones(3), atol=1e-12)  # still at rest on 1
