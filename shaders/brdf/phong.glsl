// Phong (1975): diffuse N.L + specular (R.V)^n, the specular only where N.L > 0.
vec3 brdf(Surface s, vec3 N, vec3 L, vec3 V) {
    float nl = dot(N, L);
    if (nl <= 0.0) return vec3(0.0);
    vec3 R = 2.0 * nl * N - L;
    return s.albedo * nl + s.specular * safe_pow(dot(R, V), s.shininess);
}
