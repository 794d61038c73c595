"""ops.Inlined: a lane-form function is inlined by numba before typing and stays a plain
function in Python."""

from __future__ import annotations

import pickle

import cloudpickle
import numpy as np
from numba import njit

from pamid.models import vmath
from pamid.models.ops import Inlined, inlined, maximum, where


@inlined
def _ramp(x, w):
    return maximum(x[w], 0.0)


@inlined
def _twice_ramp(x, w):
    return 2.0 * _ramp(x, w) + where(x[w] > 1.0, 1.0, 0.0)


def _make(fn):
    @njit
    def total(x):
        s = 0.0
        for w in range(x.shape[0]):
            s += fn(x, w)  # a free variable, as the simulator's kernels capture the model's functions
        return s

    return total


def test_an_inlined_function_compiles_nested_and_as_a_free_variable():
    x = np.array([-1.0, 0.5, 2.0, 3.0])
    by_hand = 2.0 * (0.0 + 0.5 + 2.0 + 3.0) + 2.0
    assert _make(_twice_ramp)(x) == by_hand
    assert njit(lambda x: _twice_ramp(x, 2))(x) == 5.0


def test_from_python_it_is_the_plain_function_on_rows():
    x = np.array([[-1.0, 0.5, 2.0]])
    np.testing.assert_array_equal(_twice_ramp(x, slice(None)), [[0.0, 1.0, 5.0]])
    assert _twice_ramp.__name__ == "_twice_ramp" and _twice_ramp.__code__ is _twice_ramp.py_func.__code__
    assert isinstance(vmath.vlog, Inlined)
    assert abs(vmath.vlog(np.e) - 1.0) < 1e-15


def test_pickles_by_reference_where_importable_and_by_value_otherwise():
    # numba keys its on-disk cache with the pickled closure of a kernel
    assert pickle.loads(pickle.dumps(vmath.vexp)) is vmath.vexp
    local = Inlined(lambda a: a + 1.0)
    back = cloudpickle.loads(cloudpickle.dumps(local))
    assert isinstance(back, Inlined) and back(1.0) == 2.0
