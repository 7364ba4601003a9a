"""Sparse voxel octree (thesis ch. 3-4, Crassin-style) built entirely on the GPU, traced by the shared cone
tracer. One module per stage, each beside its shaders:

* fragments.py -- ``svo_voxel_list``: fragment lists from the shared voxelizer (x slabs past one binding;
  directional voxels: face records, voxelize.frag FACE_RECORDS); fold.py folds directional voxels' static
  lists into one record per static leaf (svo_aggregate.comp);
* nodes.py -- ``svo_octree``: flag / allocate / initialise (svo_flag.comp, svo_scan.comp), parents
  (svo_parent.comp), the exactly sized pool (pool.py: layout and ``PoolUpdate``);
* leaves.py -- the leaves' exact sums and resolve (svo_leaf_accumulate.comp, svo_leaf_resolve.comp; also in
  ``svo_octree``) and ``svo_inject`` (svo_inject.comp);
* neighbours.py -- ``svo_neighbours`` (svo_neighbours.comp);
* bricks.py -- ``svo_radiance_filter`` and ``svo_mipmap_filter`` (svo_brick.comp);
* mipmap.py -- ``svo_mipmap_insert`` (svo_mipmap_insert.comp);
* segregation.py -- directional voxels with dynamic objects: the static/dynamic segregation (a kept static
  pool, the dynamic fragments inserted into a reserved region each frame: svo_dynamic_insert.comp)
  and affected.py, the affected nodes per depth (svo_select.comp) that inject, filter and mipmap then work on
  (SVO_NODE_LIST);
* structure.py -- the structure: passes, sampler binding (shaders/structures/svo.glsl), statistics.

``--voxel-model directional`` (the default; SvoSettings) gives every node six faces (SVO_FACES in the shaders
of kernels.py FACE_SHADERS and the sampler): per-face leaf sums equal to the dense grid's, per-face injection,
the dense grid's front-to-back face mips, node values in an rgba16f image and 2x2x2 texels per face in six face
blocks of the brick pool (shaders/structures/svo.glsl).

svo_probe.comp (one cone's samples in order) and svo_leaf_values.comp (hand-set leaf values) serve the tests
(tests/svo_tools.py).

The NumPy contract every array is checked against index by index is vbct/structures/svo_reference.py.
"""

from vbct.structures.svo.structure import THESIS_PASSES, SvoStructure

__all__ = ["THESIS_PASSES", "SvoStructure"]
