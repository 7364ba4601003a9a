"""Sparse voxel octree (thesis ch. 3-4, Crassin-style) built entirely on the GPU, traced by the shared cone
tracer. One module per stage, each beside its shaders:

* fragments.py -- ``svo_voxel_list``: fragment lists from the shared voxelizer (x slabs past one binding);
* nodes.py -- ``svo_octree``: flag / allocate / initialise (svo_flag.comp, svo_scan.comp), parents
  (svo_parent.comp), the exactly sized pool (pool.py: layout and ``PoolUpdate``);
* leaves.py -- the leaves' exact sums and resolve (svo_leaf_accumulate.comp, svo_leaf_resolve.comp; also in
  ``svo_octree``) and ``svo_inject`` (svo_inject.comp);
* neighbours.py -- ``svo_neighbours`` (svo_neighbours.comp);
* bricks.py -- ``svo_radiance_filter`` and ``svo_mipmap_filter`` (svo_brick.comp);
* mipmap.py -- ``svo_mipmap_insert`` (svo_mipmap_insert.comp);
* structure.py -- the structure: passes, sampler binding (shaders/structures/svo.glsl), statistics.

svo_probe.comp (one cone's samples in order) and svo_leaf_values.comp (hand-set leaf values) serve the tests
(tests/svo_tools.py).

The NumPy contract every array is checked against index by index is vbct/structures/svo_reference.py.
"""

from vbct.structures.svo.structure import THESIS_PASSES, SvoStructure

__all__ = ["THESIS_PASSES", "SvoStructure"]
