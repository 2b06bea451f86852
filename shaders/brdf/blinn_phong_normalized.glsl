// Energy-conserving Blinn-Phong: the lobe is scaled by (n + 8) / 8 (the (n+8)/(8 pi)
// normalisation with the 1/pi folded into the light units) and weighted by N.L.
vec3 brdf(Surface s, vec3 N, vec3 L, vec3 V) {
    float nl = dot(N, L);
    if (nl <= 0.0) return vec3(0.0);
    vec3 H = safe_normalize(L + V, N);
    float lobe = (s.shininess + 8.0) / 8.0 * safe_pow(dot(N, H), s.shininess);
    return (s.albedo + s.specular * lobe) * nl;
}
