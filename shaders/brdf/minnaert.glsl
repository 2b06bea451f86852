// Minnaert (1941) limb darkening: diffuse (N.L)^k (N.V)^(k-1); k = 1 is Lambert.
vec3 brdf(Surface s, vec3 N, vec3 L, vec3 V) {
    float nl = dot(N, L);
    if (nl <= 0.0) return vec3(0.0);
    float nv = max(dot(N, V), 1e-4);
    return s.albedo * pow(nl, s.minnaert_k) * pow(nv, s.minnaert_k - 1.0);
}
