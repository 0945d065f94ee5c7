# SPDX-License-Identifier: GPL-3.0-or-later
"""The sanity of the numpy oracle (skeleton_oracle.py), so that a wrong oracle cannot pass every
C test."""
import numpy as np

from skeleton_oracle import FULL, NONE, chain, fk, identity_pose, random_tree, tails


def test_oracle_rest_pose_gives_rest_matrices_for_every_mode():
    rng = np.random.default_rng(1)
    parents, rest, lengths = random_tree(rng, 8)
    for mode in range(6):
        for hinge in (False, True):
            m = fk(parents, rest, identity_pose(8), inherit_rotation=[not hinge] * 8,
                   inherit_scale=[mode] * 8, local_location=[hinge] * 8)
            assert np.allclose(m, rest, atol=1e-12)


def test_oracle_chain_rotation_about_z_moves_tail_in_xy_plane():
    # Rotating the root of a straight +Y chain by 90 degrees about Z points it along -X.
    parents, rest, lengths = chain(3)
    pose = identity_pose(3)
    pose[0, 3:7] = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    t = tails(fk(parents, rest, pose), lengths)
    assert np.allclose(t[2], [-3, 0, 0], atol=1e-12)


def test_oracle_full_scale_is_inherited_and_none_is_not():
    parents, rest, lengths = chain(2)
    pose = identity_pose(2)
    pose[0, 7:10] = 2.0
    m_full = fk(parents, rest, pose, inherit_scale=[FULL, FULL])
    m_none = fk(parents, rest, pose, inherit_scale=[FULL, NONE])
    assert np.allclose(np.linalg.norm(m_full[1][:3, :3], axis=0), 2.0)
    assert np.allclose(np.linalg.norm(m_none[1][:3, :3], axis=0), 1.0)
    assert np.allclose(m_full[1][:3, 3], [0, 2, 0]) and np.allclose(m_none[1][:3, 3], [0, 2, 0])
