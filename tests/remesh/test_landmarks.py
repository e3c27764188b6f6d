"""remesh.landmarks and the pinned relaxation: landmarks land exactly, nothing flips, rotations are recovered."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from filters.sphere_relax import sphere_relax
from remesh.landmarks import check_pairs, map_relaxation, match_landmarks, pair_names, parse_pairs, read_pairs, smooth_field
from toolkit.errors import FilterRuntimeError, ParamError
from toolkit.shapes import ellipsoid, icosphere
from toolkit.triangles import flipped_faces, unit

LANDMARKS = np.array([0, 7, 30, 41, 100, 150])


def sphere_map(level=3):
    """The icosphere mapped to itself: the energy's minimiser, unique up to a rotation."""
    s = icosphere(level)
    return unit(s.vertices), s.faces


def relax_on(V, F):
    def relax(S, fixed):
        return sphere_relax(V, F, S, fixed=fixed)[0]

    return relax


def angles_deg(a, b):
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b)))


def rotation(deg, axis):
    return Rotation.from_rotvec(np.radians(deg) * unit(np.asarray(axis, float))).as_matrix()


def test_pinned_vertices_stay_and_the_rest_follows_their_rotation():
    """Pins moved by a small rotation: the constrained minimiser is the whole sphere rotated (an isometry)."""
    S, F = sphere_map()
    R = rotation(3.0, [0.3, -1.0, 0.2])
    X = S.copy()
    X[LANDMARKS] = S[LANDMARKS] @ R.T
    fixed = np.zeros(len(S), bool)
    fixed[LANDMARKS] = True
    Y, rep = sphere_relax(S, F, X, fixed=fixed, iterations=100, tol=1e-9)
    assert np.abs(Y[LANDMARKS] - X[LANDMARKS]).max() <= 1e-15
    assert angles_deg(Y, S @ R.T).max() < 0.01  # every vertex went where the rotation takes it
    assert rep["energy_after"] < rep["energy_before"] and not flipped_faces(Y, F).any()
    # without the pins the same start relaxes elsewhere (the pins are what holds the landmarks)
    free, _ = sphere_relax(S, F, X, iterations=100, tol=1e-9)
    assert angles_deg(free[LANDMARKS], X[LANDMARKS]).max() > 0.1


def test_no_pins_is_the_unpinned_relaxation():
    V, F = ellipsoid((1.8, 1.0, 0.6), level=3).vertices, ellipsoid((1.8, 1.0, 0.6), level=3).faces
    S0 = unit(V)
    a, _ = sphere_relax(V, F, S0)
    b, _ = sphere_relax(V, F, S0, fixed=np.zeros(len(V), bool))
    assert np.array_equal(a, b)
    with pytest.raises(ParamError, match="fixed"):
        sphere_relax(V, F, S0, fixed=np.zeros(len(V) - 1, bool))


@pytest.mark.parametrize("level", [2, 3])
@pytest.mark.parametrize("smooth", [True, False])
def test_landmarks_consistent_with_a_rotation_recover_the_rotated_map(level, smooth):
    """The smooth field reproduces a rotation at once; the drag-and-relax rounds reach it too."""
    S, F = sphere_map(level)
    R = rotation(25.0, [1.0, 2.0, -0.5])
    out, rep = match_landmarks(S, F, LANDMARKS, S[LANDMARKS] @ R.T, relax_on(S, F), smooth=smooth)
    assert np.linalg.norm(out[LANDMARKS] - S[LANDMARKS] @ R.T, axis=1).max() <= 1e-9
    assert rep["residual"] <= 1e-9 and rep["flipped"] == 0 and not flipped_faces(out, F).any()
    assert rep["arc_degrees"] > 20.0 and (rep["rounds"] == 0 if smooth else rep["rounds"] >= 2)
    assert angles_deg(out, S @ R.T).max() < (1e-9 if smooth else 0.01)


def test_the_smooth_field_interpolates_and_reproduces_affine_fields():
    rng = np.random.default_rng(1)
    P, X = unit(rng.normal(size=(7, 3))), unit(rng.normal(size=(500, 3)))
    moves = rng.normal(size=(7, 3))
    assert np.allclose(smooth_field(P, moves, P), moves, atol=1e-10)
    A, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    assert np.allclose(smooth_field(P, P @ A.T + b, X), X @ A.T + b, atol=1e-9)
    # two points: still through both
    assert np.allclose(smooth_field(P[:2], moves[:2], P[:2]), moves[:2], atol=1e-10)


def test_the_default_relaxation_keeps_the_map_it_starts_from():
    """Against the map itself, an unpinned relaxation has nothing to do: the start is its minimiser."""
    e = ellipsoid((1.6, 1.0, 0.7), level=2)
    S0 = unit(e.vertices)
    relax = map_relaxation(S0, e.faces)
    assert np.abs(relax(S0, np.zeros(len(S0), bool)) - S0).max() < 1e-12


@pytest.mark.parametrize("smooth, surface", [(True, False), (False, False), (False, True)])
def test_landmarks_moved_independently_land_exactly_without_flips(smooth, surface):
    e = ellipsoid((1.6, 1.0, 0.7), level=3)
    S0, _ = sphere_relax(e.vertices, e.faces, unit(e.vertices))
    rng = np.random.default_rng(3)
    axes = unit(np.cross(S0[LANDMARKS], rng.normal(size=(len(LANDMARKS), 3))))
    targets = Rotation.from_rotvec(np.radians(20.0) * axes).apply(S0[LANDMARKS])
    relax = relax_on(e.vertices, e.faces) if surface else None
    out, rep = match_landmarks(S0, e.faces, LANDMARKS, targets, relax, smooth=smooth)
    assert smooth or rep["rounds"] >= 1
    assert np.linalg.norm(out[LANDMARKS] - targets, axis=1).max() <= 1e-9
    assert not flipped_faces(out, e.faces).any()
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0)


def test_landmarks_already_on_their_targets_leave_the_map_alone():
    S, F = sphere_map(2)
    out, rep = match_landmarks(S, F, LANDMARKS, S[LANDMARKS], relax_on(S, F))
    assert np.array_equal(out, S) and rep["rounds"] == 0


def test_two_neighbours_that_must_swap_places_are_an_error_naming_the_pair():
    S, F = sphere_map(2)
    u, v = F[0, 0], F[0, 1]
    with pytest.raises(FilterRuntimeError, match=r"pair [12] cannot come closer to its target without flipping"):
        match_landmarks(S, F, np.array([u, v]), S[[v, u]], relax_on(S, F))


def test_pairs_are_parsed_with_an_optional_header_and_comments():
    pairs, lines = parse_pairs("a_vertex, b_vertex\n# a comment\n\n3, 4\n10;20\n 7 8 \n")
    assert pairs.tolist() == [[3, 4], [10, 20], [7, 8]] and lines.tolist() == [4, 5, 6]
    assert pair_names(pairs, lines)[1] == "line 5 (A vertex 10, B vertex 20)"


@pytest.mark.parametrize(
    "text, message",
    [
        ("3, 4\n1.5, 2\n", r"line 2: '1.5, 2' is not two vertex indices"),
        ("a,b\nc,d\n", r"line 2: 'c,d' is not two vertex indices"),
        ("3, 4, 5\n", r"line 1: '3, 4, 5'"),
        ("-1, 4\n", r"line 1"),
        ("# only a comment\n", r"no landmark pairs"),
    ],
)
def test_lines_that_are_not_pairs_are_errors_naming_the_line(text, message):
    with pytest.raises(ParamError, match=message):
        parse_pairs(text, "pairs.csv")


def test_file_errors(tmp_path):
    (tmp_path / "latin.csv").write_bytes(b"1,2\n\xe9\n")
    with pytest.raises(ParamError, match="not UTF-8"):
        read_pairs(tmp_path / "latin.csv")
    with pytest.raises(ParamError, match="not found"):
        read_pairs(tmp_path / "missing.csv")
    (tmp_path / "bom.csv").write_bytes("\ufeffa,b\n1,2\n".encode())
    assert read_pairs(tmp_path / "bom.csv")[0].tolist() == [[1, 2]]


@pytest.mark.parametrize(
    "pairs, message",
    [
        (
            [[0, 1], [6, 9], [2, 10]],
            r"2 of 3 landmark pairs have a vertex index out of range \(A has 6 vertices, B 10\); first: line 2",
        ),
        ([[0, 1], [2, 1]], r"B vertex 1 is in 2 pairs \(two landmarks on one vertex\): line 1 and line 2"),
        ([[0, 1], [0, 2]], r"A vertex 0 is in 2 pairs \(two landmarks on one vertex\)"),
        ([[0, 1], [0, 1]], r"B vertex 1 is in 2 pairs \(the same pair twice\)"),
    ],
)
def test_pairs_out_of_range_or_on_one_vertex_are_errors_with_the_count(pairs, message):
    P = np.array(pairs)
    with pytest.raises(ParamError, match=message):
        check_pairs(P, 6, 10, "pairs.csv", np.arange(1, len(P) + 1))


def test_bad_landmark_arrays_are_refused():
    S, F = sphere_map(1)
    with pytest.raises(ParamError, match="distinct vertices"):
        match_landmarks(S, F, [0, 0], S[[1, 2]])
    with pytest.raises(ParamError, match="distinct vertices"):
        match_landmarks(S, F, [0, len(S)], S[[1, 2]])
    with pytest.raises(ParamError, match="same target"):
        match_landmarks(S, F, [0, 1], S[[2, 2]])
    with pytest.raises(ParamError, match="as many"):
        match_landmarks(S, F, [0, 1], S[[2]])
    out, rep = match_landmarks(S, F, [], [])
    assert np.array_equal(out, S) and rep["rounds"] == 0
