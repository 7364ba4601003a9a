"""3D clipmap (Panteleev 2014; the thesis's chapter 4.1.3): L levels of N^3 voxels centred on the camera,
level k's voxel twice level k-1's, so the levels nest and coarse levels reach far with the memory of L small
grids. One module per job:

* geometry.py -- level voxel sizes, window snapping, lattices, inner regions;
* plan.py -- update planning (exposed slabs, moving objects' boxes, inner-region exits, downsample and atlas
  boxes) and the per-level box resources passed between the passes;
* storage.py -- per-level toroidal storage, the sampling atlas, read-backs;
* update.py -- passes ``voxelize``, ``resolve``, ``inject``;
* filtering.py -- passes ``filter`` (level k-1 downsampled into level k's inner region) and ``borders`` (atlas);
* structure.py -- the structure: passes, sampler binding (shaders/structures/clipmap.glsl), statistics.

Update modes: ``full`` redoes every level every frame (the thesis); ``incremental`` re-voxelizes the slabs a
camera move exposes and each moving dynamic object's old and new box, and re-injects those boxes' shadow
volumes per voxel (plan.changed_region, vbct/structures/region.py).
"""

from vbct.structures.clipmap.geometry import default_coarsest_extent
from vbct.structures.clipmap.structure import ClipmapStructure

__all__ = ["ClipmapStructure", "default_coarsest_extent"]
