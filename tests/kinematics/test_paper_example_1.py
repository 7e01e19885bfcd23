import numpy as np

import poecal


def test_elbow_home_matches_example_1():
    m = poecal.robots.load("elbow3r")
    T = poecal.forward_kinematics(m, np.zeros(3))
    np.testing.assert_allclose(T[:3, 3], [2.0, 0.0, 0.0], atol=1e-15)
