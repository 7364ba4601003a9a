// A lattice's changed region (the dense grid's, a clipmap level's: vbct/structures/region.py): with REGION_MASK
// and u_use_region_mask, only lattice voxels whose mask texel is set are injected (or, clipmap_downsample.comp,
// filtered); the rest keep the radiance they have (a moved object's shadow did not reach them).
// Without the define, or with u_use_region_mask = 0, every voxel is.
#ifdef REGION_MASK
layout(r8ui, binding = 6) uniform readonly uimage3D u_region_mask;
uniform int u_use_region_mask;
bool outside_region(ivec3 v) { return u_use_region_mask != 0 && imageLoad(u_region_mask, v).r == 0u; }
#else
bool outside_region(ivec3 v) { return false; }
#endif
