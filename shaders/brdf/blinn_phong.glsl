// Blinn-Phong (1977): diffuse N.L + specular (N.H)^n, the specular only where N.L > 0.
vec3 brdf(Surface s, vec3 N, vec3 L, vec3 V) {
    float nl = dot(N, L);
    if (nl <= 0.0) return vec3(0.0);
    vec3 H = safe_normalize(L + V, N);
    return s.albedo * nl + s.specular * safe_pow(dot(N, H), s.shininess);
}
