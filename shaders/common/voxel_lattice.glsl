// A voxel lattice: origin, voxel size, dimensions -- a dense grid, one clipmap level or an SVO's finest
// level. Storage addressing is toroidal when u_wrap is non-zero (clipmap levels): the image texel of world
// voxel v is ((v + u_wrap_origin) mod u_storage_dims) + u_storage_offset.
uniform vec3 u_lattice_origin;     // world position of voxel (0,0,0)'s min corner
uniform float u_voxel_size;        // world units per voxel
uniform ivec3 u_lattice_dims;      // voxels per axis
uniform ivec3 u_storage_dims;      // size of the storage window (== dims unless toroidal)
uniform ivec3 u_wrap_origin;       // lattice voxel -> storage voxel shift before the modulo
uniform ivec3 u_storage_offset;    // storage window placement inside a shared image

ivec3 storage_texel(ivec3 v) {
    ivec3 w = (v + u_wrap_origin) % u_storage_dims;
    w += ivec3(lessThan(w, ivec3(0))) * u_storage_dims;  // GLSL % keeps the sign of the dividend
    return w + u_storage_offset;
}
