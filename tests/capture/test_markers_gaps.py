"""Marker gaps: the spline for short gaps and the rigid-body fill for long ones, against the
clean simulated markers (independent of the fill: the markers before the gaps were cut)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from armatura.anim.sample import sample
from armatura.app.units import read_bvh_in_meters
from armatura.capture.marker_set import place_markers
from armatura.capture.markers_gaps import fill_marker_gaps, rigid_donors
from armatura.capture.markers_sim import marker_positions
from armatura.errors import ValidationError

WALK = Path(__file__).parents[1] / "data" / "bvh" / "cmu_131_01_start_walk_stop.bvh"


@pytest.fixture(scope="module")
def clean():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data, _ = read_bvh_in_meters(WALK)
    pose = sample(data.clip, data.skeleton, np.arange(300) * data.frame_time)
    placed = place_markers(data.skeleton)
    return placed, marker_positions(data.skeleton, placed, pose), 1.0 / data.frame_time


def test_short_gap_spline(clean):
    _, truth, rate = clean
    cut = truth.copy()
    cut[100:106, 5] = np.nan  # 7 frames bridged, under 0.1 s
    fill = fill_marker_gaps(cut, rate)
    assert fill.spline[100:106, 5].all() and not fill.rigid.any()
    np.testing.assert_allclose(fill.positions[100:106, 5], truth[100:106, 5], atol=2e-3)


def test_long_gap_rigid_fill_on_one_segment(clean):
    placed, truth, rate = clean
    hips = [placed.labels.index(n) for n in ("LASI", "RASI", "LPSI", "RPSI")]
    cut = truth.copy()
    cut[50:200, hips[0]] = np.nan  # 1.25 s: too long for the spline
    assert set(rigid_donors(cut, hips[0])) == set(hips[1:])
    fill = fill_marker_gaps(cut, rate)
    assert fill.rigid[50:200, hips[0]].all() and not fill.missing.any()
    np.testing.assert_allclose(fill.positions[50:200, hips[0]], truth[50:200, hips[0]], atol=1e-9)


def test_gap_at_start_left_when_no_donors():
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(20, 2, 3))
    pos[:5, 0] = np.nan
    fill = fill_marker_gaps(pos, 60.0)
    assert fill.missing[:5, 0].all()


def test_fill_marker_gaps_bad_input():
    with pytest.raises(ValidationError, match="positions: expected shape"):
        fill_marker_gaps(np.zeros((4, 3)), 60.0)
    with pytest.raises(ValidationError, match="rate"):
        fill_marker_gaps(np.zeros((4, 2, 3)), 0.0)
