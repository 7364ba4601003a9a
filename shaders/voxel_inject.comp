// Radiance injection over the box u_box_min..u_box_max (common/inject.glsl), into the structure's radiance
// image: premultiplied radiance * u_radiance_scale and opacity.
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/sun_inject.glsl"
#include "common/voxel_lattice.glsl"
#include "common/inject.glsl"
#include "common/region_mask.glsl"
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(rgba8, binding = 2) uniform readonly image3D u_albedo_in;
layout(rgba8, binding = 3) uniform readonly image3D u_normal_in;
#ifdef HAS_EMISSION
layout(rgba16f, binding = 4) uniform readonly image3D u_emission_in;
#endif
layout(rgba16f, binding = 5) uniform writeonly image3D u_radiance_out;
layout(std430, binding = 1) coherent buffer Counters { uint counters[]; };  // [6] voxels injected
uniform ivec3 u_box_min;
uniform ivec3 u_box_max;
uniform ivec3 u_out_offset;      // where storage texel t lands in the radiance image (t + offset)
uniform float u_radiance_scale;
uniform vec3 u_emission_scale;
uniform float u_bias_voxels;     // shadow lookup offset along the normal, in voxels

void main() {
    ivec3 v = u_box_min + ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, u_box_max)) || outside_region(v)) return;
    ivec3 t = storage_texel(v);
    vec4 albedo = imageLoad(u_albedo_in, t);
    atomicAdd(counters[6], 1u);
    if (albedo.a == 0.0) { imageStore(u_radiance_out, t + u_out_offset, vec4(0.0)); return; }
    vec3 P = voxel_centre(v);
    vec3 emission = vec3(0.0);
#ifdef HAS_EMISSION
    emission = imageLoad(u_emission_in, t).rgb * u_emission_scale;
#endif
    imageStore(u_radiance_out, t + u_out_offset,
               inject_voxel(P, albedo, imageLoad(u_normal_in, t), emission, u_voxel_size, u_bias_voxels,
                            u_radiance_scale));
}
