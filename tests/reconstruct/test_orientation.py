import cv2
import numpy as np
import pytest

from lashgen.reconstruct.orientation import angle_difference, orientation_map


@pytest.mark.parametrize("angle", [0.0, 30.0, 75.0, 120.0, 165.0])
def test_orientation_of_a_line_within_one_degree(angle):
    a = np.radians(angle)
    img = np.zeros((121, 121), np.float32)
    p0 = np.array([60.0, 60.0]) - 50 * np.array([np.cos(a), np.sin(a)])
    p1 = np.array([60.0, 60.0]) + 50 * np.array([np.cos(a), np.sin(a)])
    cv2.line(img, tuple(np.round(p0 * 16).astype(int)), tuple(np.round(p1 * 16).astype(int)), 1.0, 2,
             cv2.LINE_AA, shift=4)
    theta, conf, resp = orientation_map(cv2.GaussianBlur(img, (0, 0), 1.0))
    drawn = np.arctan2(*(np.round(p1 * 16) - np.round(p0 * 16))[::-1])
    assert np.degrees(angle_difference(theta[60, 60], drawn)) < 1.0
    assert conf[60, 60] > 0.5 and resp[60, 60] > 0
    assert conf[5, 5] == 0  # nothing there


def test_angle_difference_is_unsigned_mod_pi():
    assert angle_difference(0.1, np.pi - 0.1) == pytest.approx(0.2)
    assert angle_difference(0.0, np.pi / 2) == pytest.approx(np.pi / 2)
