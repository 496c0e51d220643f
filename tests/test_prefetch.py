"""The prefetch intrinsic: a hint that becomes a prefetch instruction and changes nothing."""

import platform

import numpy as np
import pytest
from numba import njit

from patrol_cli.sim.prefetch import prefetch


@njit(cache=False, _nrt=False)
def _sum_with_prefetch(a):
    total = 0.0
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            prefetch(a, i, (j + 8) % a.shape[1])  # ahead of the read, as the learners do
            total += a[i, j]
    return total


@pytest.mark.parametrize("dtype", [np.float64, np.uint32])
def test_prefetch_changes_no_value(dtype):
    a = (np.arange(3 * 50) % 7).astype(dtype).reshape(3, 50)
    assert _sum_with_prefetch(a) == float(a.sum())
    b = np.asfortranarray(a)  # any layout: the element's address is computed from the strides
    assert _sum_with_prefetch(b) == float(a.sum())


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 instruction")
def test_prefetch_is_a_prefetch_instruction():
    _sum_with_prefetch(np.zeros((2, 16)))  # compiled here, whichever test ran first
    asm = _sum_with_prefetch.inspect_asm(_sum_with_prefetch.signatures[0])
    assert "prefetcht0" in asm


def test_prefetch_refuses_what_it_cannot_address():
    @njit
    def one_d(a):
        prefetch(a, 0, 0)

    with pytest.raises(Exception, match="prefetch"):
        one_d(np.zeros(4))
