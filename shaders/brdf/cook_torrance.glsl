// Cook-Torrance microfacet model: GGX (Walter et al. 2007) or Beckmann D,
// Schlick Fresnel, separable Smith-GGX G. Scaled by pi so that the diffuse
// part matches Lambert's units (docs/lighting.md).
float ct_distribution(float nh, float a2) {
#ifdef DISTRIBUTION_BECKMANN
    float nh2 = max(nh * nh, 1e-8);
    return exp((nh2 - 1.0) / (a2 * nh2)) / (PI * a2 * nh2 * nh2);
#else
    float k = nh * nh * (a2 - 1.0) + 1.0;
    return a2 / (PI * k * k);
#endif
}

float ct_smith_g1(float x, float a2) {
    return 2.0 * x / (x + sqrt(a2 + (1.0 - a2) * x * x));
}

vec3 brdf(Surface s, vec3 N, vec3 L, vec3 V) {
    float nl = dot(N, L);
    if (nl <= 0.0) return vec3(0.0);
    float nv = max(dot(N, V), 1e-4);          // guard: normals facing away from the eye
    float alpha = max(s.roughness, 0.02);     // guard: roughness 0 keeps D finite
    alpha *= alpha;
    float a2 = alpha * alpha;
    vec3 H = safe_normalize(L + V, N);
    float nh = clamp(dot(N, H), 0.0, 1.0);
    float vh = clamp(dot(V, H), 0.0, 1.0);
    // mix(0.08 specular, albedo, metallic) in the one form Mesa's flrp lowering picks here,
    // written out: the lowering chooses by context, which an unrolled light loop changes.
    vec3 dielectric = 0.08 * s.specular;
    vec3 f0 = dielectric + s.metallic * (s.albedo - dielectric);
    vec3 F = f0 + (1.0 - f0) * pow(1.0 - vh, 5.0);
    float G = ct_smith_g1(nl, a2) * ct_smith_g1(nv, a2);
    vec3 specular = PI * ct_distribution(nh, a2) * F * G / (4.0 * nl * nv);
    vec3 diffuse = (1.0 - F) * (1.0 - s.metallic) * s.albedo;
    return (diffuse + specular) * nl;
}
