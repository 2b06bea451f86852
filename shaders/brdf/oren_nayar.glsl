// Oren-Nayar (1994), the qualitative model; sigma = roughness in radians.
vec3 brdf(Surface s, vec3 N, vec3 L, vec3 V) {
    float nl = dot(N, L);
    if (nl <= 0.0) return vec3(0.0);
    float nv = clamp(dot(N, V), 0.0, 1.0);
    float sigma2 = s.roughness * s.roughness;
    float A = 1.0 - 0.5 * sigma2 / (sigma2 + 0.33);
    float B = 0.45 * sigma2 / (sigma2 + 0.09);
    // cos(phi_i - phi_r): L and V projected onto the tangent plane.
    vec3 lt = L - N * nl;
    vec3 vt = V - N * nv;
    float lt2 = dot(lt, lt), vt2 = dot(vt, vt);
    float cos_phi = (lt2 > 1e-12 && vt2 > 1e-12) ? max(dot(lt, vt) * inversesqrt(lt2 * vt2), 0.0) : 0.0;
    float theta_i = acos(min(nl, 1.0));
    float theta_r = acos(nv);
    float alpha = max(theta_i, theta_r);
    float beta = min(theta_i, theta_r);
    // tan(beta) with beta <= alpha <= pi/2; beta = pi/2 only when both are grazing.
    float tan_beta = sin(beta) / max(cos(beta), 1e-4);
    return s.albedo * nl * (A + B * cos_phi * sin(alpha) * tan_beta);
}
