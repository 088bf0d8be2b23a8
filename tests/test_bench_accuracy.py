"""The accuracy benchmark's ground truth (bench/accuracy): synthetic scans are deterministic
and carry their landmarks through the same pose as the scan; james's landmarks come out in
ibug68 order; the other kinds of scan (kinds.py) are deterministic too and plausible meshes
with their truth on them."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench" / "accuracy"))
import james  # noqa: E402
import kinds  # noqa: E402
import synth  # noqa: E402
from scan import ibug_layout_problems  # noqa: E402


@pytest.fixture(scope="module")
def kit():
    if not (synth.ICT / "meta.json").exists():
        pytest.skip(f"ICT FaceKit data not found at {synth.ICT}")
    return synth.FaceKit.load()


@pytest.fixture(scope="module")
def twice(kit):
    return [synth.make_scan(kit, seed=3, actor=1, expression="jaw_open") for _ in range(2)]


def test_a_seed_makes_the_same_scan(twice):
    first, second = twice
    assert first.name == second.name
    np.testing.assert_array_equal(first.positions, second.positions)
    np.testing.assert_array_equal(first.triangles, second.triangles)
    np.testing.assert_array_equal(first.truth, second.truth)
    assert first.positions.dtype == np.float32 and first.triangles.dtype == np.int32


def test_the_landmarks_move_with_the_scan(twice):
    scan = twice[0]
    face_width = np.linalg.norm(scan.truth[16] - scan.truth[0])
    for i in [*range(27, 36), *range(36, 48)]:
        nearest = np.linalg.norm(scan.positions - scan.truth[i], axis=1).min()
        assert nearest < 0.02 * face_width, f"ibug {i} is {nearest / face_width:.1%} of the face's width off the scan"
    # The unit is known: the outer eye corners of an adult are 80-110 mm apart.
    assert 80 < np.linalg.norm(scan.truth[45] - scan.truth[36]) * scan.mm_per_unit < 110
    assert ibug_layout_problems(scan.truth) == []


def test_james_landmarks_are_in_ibug68_order():
    path = james.JAMES / "james.ljson"
    if not path.exists():
        pytest.skip(f"{path} not found (scripts/setup.sh downloads it)")
    truth = james.read_ibug68(path)
    # james faces +Z with Y up, so the subject's right is -X.
    assert truth[36, 0] < truth[30, 0] < truth[45, 0]
    assert truth[:, 2].argmax() == 30
    assert ibug_layout_problems(truth) == []


# Cheap settings of a few kinds (coarser than they run in the benchmark, so this takes
# seconds): the kind, its spacing scale and the vertex count that scale gives.
KIND_SETTINGS = [
    # Not yet deterministic: two whole-head scans made alike in one process differ in a few
    # hundred triangles' vertex indices (the positions agree) in about half the runs, with or
    # without OMP_NUM_THREADS=1; the cause is not found yet.
    pytest.param("whole_head", 3.0, (15_000, 80_000),
                 marks=pytest.mark.xfail(reason="the whole-head generator is not deterministic")),
    ("face_crop", 2.0, (1_500, 15_000)),
    ("frontal", 2.0, (2_000, 25_000)),
    ("low_res", 1.0, (6_000, 20_000)),
]


@pytest.mark.parametrize("kind, spacing_scale, vertices", KIND_SETTINGS)
def test_a_kind_makes_the_same_plausible_scan_twice(kit, kind, spacing_scale, vertices):
    first, second = (kinds.KINDS[kind](kit, 1, 2, spacing_scale=spacing_scale) for _ in range(2))
    assert first.name == second.name and first.name.startswith(kind)
    np.testing.assert_array_equal(first.positions, second.positions)
    np.testing.assert_array_equal(first.triangles, second.triangles)
    np.testing.assert_array_equal(first.truth, second.truth)
    assert first.positions.dtype == np.float32 and first.triangles.dtype == np.int32
    assert first.details["kind"] == kind
    assert vertices[0] <= len(first.positions) <= vertices[1]
    assert 80 < np.linalg.norm(first.truth[45] - first.truth[36]) * first.mm_per_unit < 110
    assert ibug_layout_problems(first.truth) == []
    # The true points a camera saw are the actor's own surface points: a sample lies within
    # a grid step or two of each.
    seen = np.asarray(first.details["truth_seen"])
    assert seen[30] and seen.sum() >= 40
    gaps = kinds.nearest_vertex_mm(first, seen)
    assert gaps.max() < 3.0 * first.details["spacing_mm"] + 1.0, f"a seen true point is {gaps.max():.1f} mm off"


def test_james_kind_crops_round_the_nose_tip(kit):
    if not (james.JAMES / "james.obj").exists():
        pytest.skip(f"james not found in {james.JAMES} (scripts/setup.sh downloads it)")
    whole, cropped = kinds.james_kind(kit, 0, 0), kinds.james_kind(kit, 0, 1)
    assert len(cropped.positions) < len(whole.positions)
    reach = np.linalg.norm(cropped.positions - cropped.truth[30], axis=1).max() * cropped.mm_per_unit
    assert reach <= cropped.details["crop_radius_mm"] + 1e-3
    assert ibug_layout_problems(cropped.truth) == []
