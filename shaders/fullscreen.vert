// One triangle covering the viewport; no vertex buffer. AT_FAR_PLANE puts it at
// window depth 1, so that depth test GREATER passes exactly where a surface is.
out vec2 v_uv;

void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    v_uv = p;
#ifdef AT_FAR_PLANE
    gl_Position = vec4(p * 2.0 - 1.0, 1.0, 1.0);
#else
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
#endif
}
