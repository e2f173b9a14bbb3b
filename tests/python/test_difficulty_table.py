"""scripts/difficulty_table.py reads a sample's crossing from its patch as the datagen's
CrossesTerrain reads it from the map."""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import difficulty_table as dt  # noqa: E402

RES = 0.04
ORIGIN = np.array([-3.98, -3.98])  # centre of cell (0, 0) of a generated 8 m map


def window(start, P=50, stride=2):
    """The patch's first map cell for `start` (FeatureWindowAt), and a map-to-patch index."""
    i0 = np.rint((start - ORIGIN) / RES)
    first = stride * np.ceil((i0 - (P - 1) / 2) / stride - 0.5)
    return first


def test_a_riser_between_start_and_goal_is_a_crossing_level_ground_is_not():
    start = np.array([0.1, -0.3, 0.0])
    first = window(start[:2])
    patch = np.zeros((50, 50), np.float32)
    # A 0.2 m step up at map x >= 0.5: patch rows whose cell centre lies there.
    rows = (ORIGIN[0] + (np.arange(50) + first[0]) * RES) >= 0.5
    patch[rows, :] = 0.2
    across = np.array([0.62, -0.2, 0.0])
    short = np.array([0.4, -0.2, 0.0])
    sideways = np.array([0.1, 0.2, 0.0])
    assert dt.crossing_segment(patch, start, across, ORIGIN, RES, 2)
    assert not dt.crossing_segment(patch, start, short, ORIGIN, RES, 2)
    assert not dt.crossing_segment(patch, start, sideways, ORIGIN, RES, 2)
    # Just onto the riser's first cell: bilinear heights see it, as HeightAt does.
    edge = ORIGIN[0] + (np.argmax(rows) + first[0]) * RES
    assert dt.crossing_segment(patch, start, np.array([edge - 0.01, -0.3, 0.0]), ORIGIN, RES, 2)
    # Unknown ground on the way counts.
    patch[:] = 0.0
    patch[30:, :] = np.nan
    assert dt.crossing_segment(patch, start, across, ORIGIN, RES, 2)


def test_rises_beyond_two_standard_errors_are_marked_within_them_not():
    row = [(0.9, 0.02, 1.0), (0.5, 0.05, 1.0), (0.6, 0.05, 1.0), (0.9, 0.05, 1.0), "spawn"]
    assert dt.rises(row) == [3]
    assert dt.rises([None, (0.5, 0.1, 1.0), (0.7, 0.1, 1.0)]) == []
