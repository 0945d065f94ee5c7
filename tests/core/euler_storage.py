# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender's Euler storage, written out for the tests (csrc/marey.h states it).

_marey stores Euler angles as Blender does: Tait-Bryan orders by axis, (x, y, z), whatever the
order; proper orders (an axis twice) as (first, middle, last). Oracles such as scipy's extrinsic
sequences, and reasoning about "the middle angle", take the angles in the order of the letters.
"""


def slot(order, k):
    """Index in a stored triple of the angle about the k-th letter of `order`."""
    return k if order[0] == order[2] else "XYZ".index(order[k])


def letters(stored, order):
    """A stored triple -> the angles of the first, middle and last letters."""
    return tuple(stored[slot(order, k)] for k in range(3))


def stored(in_letters, order):
    """The angles of the first, middle and last letters -> Blender's storage."""
    out = [0.0, 0.0, 0.0]
    for k in range(3):
        out[slot(order, k)] = in_letters[k]
    return tuple(out)
