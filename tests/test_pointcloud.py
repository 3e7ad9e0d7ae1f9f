import numpy as np
import pytest
import trimesh

from actor_drake.errors import MeshError, PointCloudError
from actor_drake.pointcloud import (
    UnitCubeNormalization,
    as_points,
    read_ply,
    sample_surface,
    voxel_subsample,
    voxel_subsample_by_factor,
    voxel_subsample_to_count,
    write_ply,
)


def test_as_points_rejects_bad_clouds():
    with pytest.raises(PointCloudError, match="empty"):
        as_points(np.zeros((0, 3)))
    with pytest.raises(PointCloudError, match="empty"):
        as_points([])
    with pytest.raises(PointCloudError, match="NaN"):
        as_points([[0, 0, np.nan], [1, 2, 3]])
    with pytest.raises(PointCloudError, match="shape"):
        as_points(np.zeros((4, 2)))
    with pytest.raises(PointCloudError, match="at least 3"):
        as_points(np.zeros((2, 3)), min_points=3)


def test_sample_surface_is_uniform_on_a_box():
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.4))
    points, normals = sample_surface(box, 20000, seed=1, return_normals=True)
    assert points.shape == (20000, 3) and normals.shape == (20000, 3)
    # All samples on the surface: one coordinate at its half-extent.
    half = np.array([0.05, 0.1, 0.2])
    on_face = np.isclose(np.abs(points), half, atol=1e-9)
    assert np.all(on_face.any(axis=1))
    # Area-proportional: the two 0.2 x 0.4 faces hold 0.16 / 0.28 of the area.
    share = np.mean(on_face[:, 0])
    assert share == pytest.approx(0.16 / 0.28, abs=0.015)
    # Normals point outward and are unit length.
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", points, normals) > 0)


def test_sample_surface_is_seeded():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    assert np.array_equal(sample_surface(sphere, 100, seed=3), sample_surface(sphere, 100, seed=3))
    assert not np.array_equal(sample_surface(sphere, 100, seed=3), sample_surface(sphere, 100, seed=4))


def test_sample_surface_rejects_empty_mesh():
    with pytest.raises(MeshError):
        sample_surface(trimesh.Trimesh(), 10)


def test_unit_cube_normalisation_round_trip(rng):
    points = rng.normal(size=(500, 3)) * [0.03, 0.05, 0.12] + [0.4, -0.2, 0.1]
    norm = UnitCubeNormalization.fit(points)
    unit = norm.apply(points)
    assert unit.min() >= -1e-12 and unit.max() <= 1 + 1e-12
    assert np.max(unit.max(axis=0) - unit.min(axis=0)) == pytest.approx(1.0)
    assert np.allclose(norm.invert(unit), points)


def test_unit_cube_normalisation_can_reach_down_to_a_floor(rng):
    points = rng.random((200, 3)) * [0.05, 0.05, 0.1] + [0.0, 0.0, 0.04]
    norm = UnitCubeNormalization.fit(points, floor_z_m=0.0)
    unit = norm.apply(points)
    assert norm.apply([[0.0, 0.0, 0.0]])[0, 2] == pytest.approx(0.0)  # the floor is the box bottom
    assert unit[:, 2].min() > 0.2 and unit[:, 2].max() == pytest.approx(1.0)
    assert np.allclose(UnitCubeNormalization.fit(points, floor_z_m=0.5).center_m,
                       UnitCubeNormalization.fit(points).center_m)  # a floor above changes nothing
    with pytest.raises(PointCloudError, match="floor"):
        UnitCubeNormalization.fit(points, floor_z_m=float("nan"))


def test_unit_cube_normalisation_rejects_degenerate():
    with pytest.raises(PointCloudError, match="zero extent"):
        UnitCubeNormalization.fit(np.ones((5, 3)))


def test_voxel_subsample_keeps_one_point_per_voxel(rng):
    points = rng.random((3000, 3))
    kept = voxel_subsample(points, 0.25, rng=np.random.default_rng(0), reduce="centroid")
    assert len(kept) == 64  # 4 x 4 x 4 voxels, all occupied
    random_kept = voxel_subsample(points, 0.25, rng=np.random.default_rng(0))
    # Members of the original cloud, no two in the same voxel of some grid.
    assert len(random_kept) <= 125
    assert np.all((random_kept[:, None, :] == points[None]).all(-1).any(1))


@pytest.mark.parametrize("target", [40, 77, 120])
def test_voxel_subsample_to_count_hits_target(rng, target):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    points = sample_surface(sphere, 2048, seed=0)
    kept = voxel_subsample_to_count(points, target, rng=rng)
    assert kept.shape == (target, 3)
    # Spread over the surface, not a clump: covers most of the sphere's extent.
    assert np.all(kept.max(axis=0) - kept.min(axis=0) > 1.5)


def test_voxel_subsample_by_factor_count(rng):
    points = rng.random((2048, 3))
    assert len(voxel_subsample_by_factor(points, 20, rng=rng)) == int(np.ceil(2048 / 20))
    with pytest.raises(PointCloudError):
        voxel_subsample_by_factor(points, 0.5)


def test_ply_round_trip(tmp_path, rng):
    points = rng.normal(size=(50, 3))
    normals = rng.normal(size=(50, 3))
    write_ply(tmp_path / "a.ply", points, normals)
    back, back_normals = read_ply(tmp_path / "a.ply", with_normals=True)
    assert np.allclose(back, points, atol=1e-6) and np.allclose(back_normals, normals, atol=1e-6)
    write_ply(tmp_path / "b.ply", points)
    assert read_ply(tmp_path / "b.ply", with_normals=True)[1] is None


def test_ply_reads_ascii_and_meshes(tmp_path):
    (tmp_path / "a.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    )
    assert np.allclose(read_ply(tmp_path / "a.ply"), [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    box = trimesh.creation.box()
    write_ply(tmp_path / "box.ply", box.vertices, faces=box.faces)
    loaded = trimesh.load(tmp_path / "box.ply")
    assert len(loaded.faces) == 12 and np.allclose(read_ply(tmp_path / "box.ply"), box.vertices)


def test_ply_rejects_garbage(tmp_path):
    (tmp_path / "bad.ply").write_text("hello")
    with pytest.raises(PointCloudError, match="not a PLY"):
        read_ply(tmp_path / "bad.ply")


def test_an_empty_ply_is_named_as_empty(tmp_path):
    from actor_drake.pointcloud import read_ply

    path = tmp_path / "empty.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                    "property float z\nend_header\n")
    with pytest.raises(PointCloudError, match="empty point cloud"):
        read_ply(path)


def test_farthest_point_indices_spread_and_ignore_order_shift_and_scale():
    from actor_drake.pointcloud import farthest_point_indices

    rng = np.random.default_rng(1)
    cloud = rng.normal(size=(300, 3))
    chosen = farthest_point_indices(cloud, 40)
    assert len(np.unique(chosen)) == 40
    order = rng.permutation(300)
    np.testing.assert_array_equal(np.sort(order[farthest_point_indices(cloud[order], 40)]), chosen)
    np.testing.assert_array_equal(farthest_point_indices(3.0 * cloud + [1.0, 2.0, 3.0], 40), chosen)
    # Spread: the chosen points are farther apart than a random subset of the same size.
    def nearest_gap(points):
        d = np.linalg.norm(points[:, None] - points[None], axis=2) + np.eye(len(points)) * 1e9
        return d.min(axis=1).mean()
    assert nearest_gap(cloud[chosen]) > nearest_gap(cloud[rng.choice(300, 40, replace=False)])
    np.testing.assert_array_equal(farthest_point_indices(cloud[:5], 40), np.arange(5))


def test_ply_keeps_coordinates_far_from_the_origin_as_float64(tmp_path):
    """float32 spacing is 6 cm at a million metres: such a cloud is written as float64
    (and read back exactly), while one near the origin stays float32 (issue 47)."""
    from actor_drake.pointcloud.ply import FLOAT32_TOLERANCE_M

    points = np.random.default_rng(0).uniform(-0.1, 0.1, (500, 3))
    write_ply(tmp_path / "near.ply", points, normals=points / np.linalg.norm(points, axis=1, keepdims=True))
    assert b"property float x" in (tmp_path / "near.ply").read_bytes()[:300]
    assert np.abs(read_ply(tmp_path / "near.ply") - points).max() <= FLOAT32_TOLERANCE_M
    for offset in (40.0, 1e6):
        far = points + offset
        write_ply(tmp_path / "far.ply", far, faces=[[0, 1, 2]])
        header = (tmp_path / "far.ply").read_bytes()[:300]
        assert b"property double x" in header and b"element face 1" in header
        np.testing.assert_array_equal(read_ply(tmp_path / "far.ply"), far)
    # below 32 m float32 moves a coordinate by at most 0.95 um: still float32, within the tolerance
    write_ply(tmp_path / "edge.ply", points * 1e-3 + 30.0)
    assert b"property float x" in (tmp_path / "edge.ply").read_bytes()[:300]
