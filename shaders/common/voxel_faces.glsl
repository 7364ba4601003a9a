// Directional voxels (VXGI / Panteleev 2014): face f in {+x, -x, +y, -y, +z, -z} = {0..5} holds the radiance
// that leaves the voxel towards e_f, so a cone travelling along d sees faces -sign(d_x) x, -sign(d_y) y and
// -sign(d_z) z. All six faces of a structure live in one atlas of 3 x 2 face blocks (x: f % 3, y: f / 3):
// at mip level k, face f's texel v is atlas texel v + face_block(f) * (N >> k). One texture, one sampler:
// a sample picks its faces by a coordinate offset, never by choosing a sampler (llvmpipe fetches both).
const vec2 FACE_ATLAS_BLOCKS = vec2(3.0, 2.0);

ivec3 face_block(int f) { return ivec3(f % 3, f / 3, 0); }

int face_axis(int f) { return f >> 1; }

float face_sign(int f) { return (f & 1) == 0 ? 1.0 : -1.0; }

// The face a cone travelling along d sees on `axis`: the one whose outward normal opposes d.
int face_seen(int axis, float d) { return 2 * axis + (d >= 0.0 ? 1 : 0); }
