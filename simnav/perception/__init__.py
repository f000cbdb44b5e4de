"""Perception backends: stereo pair -> camera-frame occupancy pyramid plus a compute record.

Torch is imported only inside this package. `simnav.perception.stereovoxelnet` holds the network
(StereoVoxelNet: MobileStereoNet features, voxel cost volume, 2D encoder, octree decoder with dense and sparse
modes and early exit), its MAC/parameter counters and its checkpoints.
"""
