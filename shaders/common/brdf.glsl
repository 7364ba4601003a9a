// The one shading model (see vbct/scene/model.py): Lambert + constant-weight GGX with separable Smith G,
// alpha = roughness^2 -- Mitsuba's diffuse + roughconductor(material='none') in the reference.
const float PI = 3.14159265358979;

float ggx_distribution(float n_dot_h, float alpha) {
    float a2 = alpha * alpha;
    float d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

float smith_g1(float n_dot_v, float alpha) {
    float a2 = alpha * alpha;
    return 2.0 * n_dot_v / (n_dot_v + sqrt(a2 + (1.0 - a2) * n_dot_v * n_dot_v));
}

// f(wi, wo); the caller multiplies by cos(theta_i) and the incident radiance/irradiance.
vec3 brdf_eval(vec3 albedo, float specular, float roughness, vec3 N, vec3 L, vec3 V) {
    vec3 f = albedo / PI;
    float n_dot_l = dot(N, L), n_dot_v = dot(N, V);
    if (specular > 0.0 && n_dot_l > 0.0 && n_dot_v > 0.0) {
        float alpha = max(roughness * roughness, 1e-3);
        vec3 H = normalize(L + V);
        float g = smith_g1(n_dot_l, alpha) * smith_g1(n_dot_v, alpha);
        f += vec3(specular * ggx_distribution(max(dot(N, H), 0.0), alpha) * g / (4.0 * n_dot_l * n_dot_v));
    }
    return f;
}
