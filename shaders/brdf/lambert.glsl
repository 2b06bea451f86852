// Lambert: diffuse * max(N.L, 0), no 1/pi (OpenGL lighting equation).
vec3 brdf(Surface s, vec3 N, vec3 L, vec3 V) {
    return s.albedo * max(dot(N, L), 0.0);
}
