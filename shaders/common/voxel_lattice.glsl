// A voxel lattice: origin, voxel size, dimensions -- a dense grid, one clipmap level or an SVO's finest
// level. Storage addressing is toroidal when u_wrap is non-zero (clipmap levels): the image texel of world
// voxel v is ((v + u_wrap_origin) mod u_storage_dims) + u_storage_offset.
uniform vec3 u_lattice_origin;     // world position of voxel (0,0,0)'s min corner
uniform float u_voxel_size;        // world units per voxel
uniform ivec3 u_lattice_dims;      // voxels per axis
uniform ivec3 u_storage_dims;      // size of the storage window (== dims unless toroidal)
uniform ivec3 u_wrap_origin;       // lattice voxel -> storage voxel shift before the modulo
uniform ivec3 u_storage_offset;    // storage window placement inside a shared image
// Injection's frame shift (clipmap levels): lattice voxel v is voxel v + u_voxel_shift of a fixed reference
// lattice whose voxel 0 sits at u_lattice_origin, so a voxel's centre is computed from its global index alone,
// the same wherever the moving window is (0 for the dense grid: its own lattice).
uniform ivec3 u_voxel_shift;

vec3 voxel_centre(ivec3 v) { return u_lattice_origin + (vec3(v + u_voxel_shift) + 0.5) * u_voxel_size; }

ivec3 storage_texel(ivec3 v) {
    ivec3 w = (v + u_wrap_origin) % u_storage_dims;
    w += ivec3(lessThan(w, ivec3(0))) * u_storage_dims;  // GLSL % keeps the sign of the dividend
    return w + u_storage_offset;
}
