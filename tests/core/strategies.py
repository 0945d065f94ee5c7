# SPDX-License-Identifier: GPL-3.0-or-later
"""Hypothesis strategies shared by the property tests of tests/core."""
import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

# Quaternion components before normalisation: bounded, so no overflow in the norm.
finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quats(draw):
    """Unit quaternions (w, x, y, z) as tuples. Draws with norm <= 0.1 are rejected so that
    normalising does not amplify the draw's rounding."""
    q = np.array([draw(finite) for _ in range(4)])
    n = np.linalg.norm(q)
    assume(n > 0.1)
    return tuple(q / n)
