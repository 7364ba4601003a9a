// The real area light (PointLight profile 'area', vbct/passes/area_shadow.py): a one-sided quad of uniform
// radiance. Irradiance is exact: Lambert's formula for a polygon, E = L/2 sum_i angle_i (N . unit(r_i x r_i+1)),
// on the quad clipped to the receiver's upper half-space (a block face sees part of the light behind its
// plane). Visibility: AREA_SHADOW_SAMPLES cube maps from points spread over the quad, one depth atlas, each
// sample's bilinear 2x2 compare weighted by what that point of the light delivers (cos cos / r^2), so the
// shadowed irradiance is E x (weighted fraction of the light visible). Needs cube_face() (common/lights.glsl).
#define AREA_GRID 4  // vbct/passes/area_shadow.py AREA_GRID
#define AREA_SHADOW_SAMPLES (AREA_GRID * AREA_GRID)

uniform vec4 u_area_corner[4];                    // quad corners, relative to the origin
uniform vec4 u_area_sample[AREA_SHADOW_SAMPLES];  // shadow sample points, relative to the origin
uniform mat4 u_area_face_matrix[6];               // sample-relative -> clip per cube face (+X -X +Y -Y +Z -Z)
uniform vec4 u_area_params;                       // x: texels per face
uniform sampler2DShadow u_area_shadow;            // the atlas: sample j's 3x2 faces at (j % GRID, j / GRID)

// Vector irradiance / radiance of the quad seen from P, clipped to dot(N, x - P) > 0, oriented so that its
// dot with N is the irradiance / radiance (>= 0).
vec3 area_vector_irradiance(vec3 P, vec3 N) {
    vec3 v[5];
    int n = 0;
    for (int i = 0; i < 4; ++i) {  // Sutherland-Hodgman against the receiver's plane: at most 5 corners
        vec3 a = u_area_corner[i].xyz - P, b = u_area_corner[(i + 1) % 4].xyz - P;
        float da = dot(a, N), db = dot(b, N);
        if (da > 0.0) v[n++] = a;
        if ((da > 0.0) != (db > 0.0)) v[n++] = a + (b - a) * (da / (da - db));
    }
    vec3 F = vec3(0.0);
    for (int i = 0; i < n; ++i) {
        vec3 a = normalize(v[i]), b = normalize(v[(i + 1) % n]);
        vec3 c = cross(a, b);
        float s = length(c);
        if (s > 1e-9) F += atan(s, dot(a, b)) * (c / s);  // atan2: accurate for small edge angles too
    }
    F *= 0.5;
    return dot(F, N) < 0.0 ? -F : F;  // the winding seen from P decides the sign
}

float area_sample_visibility(int j, vec3 P, vec3 N, float offset_texels) {
    float res = u_area_params.x;
    vec3 s = u_area_sample[j].xyz;
    vec3 to_s = s - P;
    vec3 p = P + to_s * (2.0 / res * offset_texels);  // offset towards the sample by offset_texels of its texels
    vec3 rel = p - s;
    int face = cube_face(rel);
    vec4 clip = u_area_face_matrix[face] * vec4(rel, 1.0);
    vec3 ndc = clip.xyz / clip.w;
    vec2 uv = clamp(ndc.xy * 0.5 + 0.5, vec2(0.5 / res), vec2(1.0 - 0.5 / res));  // stay inside the face
    vec2 tile = vec2(float((j % AREA_GRID) * 3 + face % 3), float((j / AREA_GRID) * 2 + face / 3));
    vec2 atlas = vec2(3.0 * float(AREA_GRID), 2.0 * float(AREA_GRID));
    return texture(u_area_shadow, vec3((tile + uv) / atlas, ndc.z * 0.5 + 0.5));
}

// Fraction of the light P sees, each sample weighted by cos(receiver) cos(light) / r^2.
float area_visibility(vec3 P, vec3 N, vec3 axis, float offset_texels) {
    float w_sum = 0.0, v_sum = 0.0;
    for (int j = 0; j < AREA_SHADOW_SAMPLES; ++j) {
        vec3 d = u_area_sample[j].xyz - P;
        float r2 = dot(d, d);
        float w = max(dot(N, d), 0.0) * max(dot(axis, -d), 0.0) / (r2 * r2);
        if (w <= 0.0) continue;
        w_sum += w;
        v_sum += w * area_sample_visibility(j, P, N, offset_texels);
    }
    return w_sum > 0.0 ? v_sum / w_sum : 1.0;  // only a sliver of the light between samples is above P
}

// The area light seen from P (normal N): direction L of its vector irradiance and E with E max(N.L, 0) the
// shadowed irradiance. ``radiance``: the light's radiance, ``axis``: the side it emits to.
void area_incident(vec3 P, vec3 N, vec3 centre, vec3 axis, vec3 radiance, float offset_texels,
                   out vec3 L, out vec3 E) {
    L = normalize(centre - P);
    E = vec3(0.0);
    if (dot(P - centre, axis) <= 0.0) return;  // behind the one-sided light
    vec3 F = area_vector_irradiance(P, N);
    float f = length(F);
    if (f <= 0.0) return;
    L = F / f;
    E = radiance * (f * area_visibility(P, N, axis, offset_texels));
}
