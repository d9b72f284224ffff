"""TUM and CSV trajectory files: 8 columns, the quaternion of the yaw, CSV equal to TUM."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formats.errors import OutputError
from formats.trajectory_files import TRAJECTORY_CSV_HEADER, write_trajectory_csv, write_tum

T = np.array([1.0, 1.5, 2.000000001, 3.25])
X = np.array([0.0, 0.1, 0.2, 1.0 / 3.0])
Y = np.array([0.0, -0.05, 0.0, 2.5e-7])
YAW = np.array([0.0, math.pi / 2, -math.pi, 3.0])


def test_tum_has_eight_space_separated_columns_and_the_yaw_quaternion(tmp_path):
    path = tmp_path / "run.nominal.tum"
    write_tum(path, T, X, Y, YAW)
    lines = path.read_text().splitlines()
    assert all(len(line.split(" ")) == 8 for line in lines)
    data = np.loadtxt(path)
    assert data.shape == (4, 8)
    np.testing.assert_allclose(data[:, 0], T, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(data[:, 1], X)
    np.testing.assert_array_equal(data[:, 2], Y)
    np.testing.assert_array_equal(data[:, 3:6], 0.0)
    # yaw pi/2 about z: (0, 0, sin(pi/4), cos(pi/4)); yaw -pi: (0, 0, -1, 0)
    np.testing.assert_allclose(data[1, 6:], [math.sqrt(0.5), math.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(data[2, 6:], [-1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.hypot(data[:, 6], data[:, 7]), 1.0, atol=1e-15)
    np.testing.assert_allclose(2.0 * np.arctan2(data[:, 6], data[:, 7]), YAW, atol=1e-14)


def test_csv_has_a_header_and_the_tum_columns_plus_the_yaw(tmp_path):
    write_tum(tmp_path / "a.tum", T, X, Y, YAW)
    write_trajectory_csv(tmp_path / "a.csv", T, X, Y, YAW)
    assert (tmp_path / "a.csv").read_text().splitlines()[0] == TRAJECTORY_CSV_HEADER
    table = np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, :8], np.loadtxt(tmp_path / "a.tum"))
    np.testing.assert_array_equal(table[:, 8], YAW)


def test_bad_arrays_are_refused_and_nothing_written(tmp_path):
    with pytest.raises(OutputError, match="one length"):
        write_tum(tmp_path / "a.tum", T, X[:2], Y, YAW)
    with pytest.raises(OutputError, match="non-finite"):
        write_trajectory_csv(tmp_path / "a.csv", T, X, Y, np.array([0, np.nan, 0, 0]))
    assert list(tmp_path.iterdir()) == []
