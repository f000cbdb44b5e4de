import numpy as np
import pytest

from simnav.voxels import OccupancyPyramid, VoxelGridSpec, backproject_depth, max_pool, voxelize_points


def test_paper_preset_bounds():
    spec = VoxelGridSpec()
    np.testing.assert_allclose(spec.min_m, [-3.2, -6.3, 0.0])
    np.testing.assert_allclose(spec.max_m, [3.2, 0.1, 6.4])
    assert [spec.level_size(level) for level in (1, 2, 3, 4)] == [8, 16, 32, 64]
    assert spec.level_voxel_size_m(1) == pytest.approx(0.8)


def test_voxelize_puts_points_in_the_right_cells():
    spec = VoxelGridSpec(n_voxels=8, voxel_size_m=1.0, x_min_m=-4.0, y_min_m=-4.0, z_min_m=0.0)
    points = np.array([[3.5, -3.9, 0.1], [-4.0, 0.0, 7.99], [10.0, 0.0, 1.0], [0.0, 0.0, -0.1]])
    grid = voxelize_points(points, spec)
    assert grid.sum() == 2
    assert grid[7, 0, 0] and grid[0, 4, 7]


def test_pyramid_is_max_pool_of_finest():
    rng = np.random.default_rng(0)
    spec = VoxelGridSpec(n_voxels=16, voxel_size_m=0.1)
    finest = rng.random((16, 16, 16)) > 0.97
    pyramid = OccupancyPyramid.from_finest(finest, spec)
    assert [p.shape[0] for p in pyramid.probabilities] == [2, 4, 8, 16]
    for level in (1, 2, 3):
        coarse = pyramid.binary(level)
        finer = pyramid.binary(level + 1)
        np.testing.assert_array_equal(coarse, max_pool(finer, 2))
        # a coarse voxel is occupied exactly when one of its eight children is
        assert coarse.sum() <= finer.sum()
    np.testing.assert_array_equal(pyramid.binary(4), finest)


@pytest.mark.parametrize("factor", [2, 3, 4])
def test_max_pool_takes_the_maximum_of_every_block(factor):
    rng = np.random.default_rng(factor)
    grid = rng.random((12, 12, 12)).astype(np.float32)
    c = 12 // factor
    expected = np.array([[[grid[i * factor:(i + 1) * factor, j * factor:(j + 1) * factor,
                                k * factor:(k + 1) * factor].max() for k in range(c)] for j in range(c)]
                         for i in range(c)])
    np.testing.assert_array_equal(max_pool(grid, factor), expected)
    with pytest.raises(ValueError, match="not divisible"):
        max_pool(grid, 5)


def test_backproject_inverts_projection():
    K = np.array([[100.0, 0, 30.0], [0, 120.0, 20.0], [0, 0, 1]])
    depth = np.full((40, 64), 2.0)
    depth[0, 0] = np.nan
    depth[1, 1] = 50.0
    points = backproject_depth(depth, K, max_depth_m=10.0)
    assert len(points) == 40 * 64 - 2
    uv = points @ K.T
    uv = uv[:, :2] / uv[:, 2:]
    assert np.all(uv >= -1e-9) and np.all(uv[:, 0] <= 63 + 1e-9)
