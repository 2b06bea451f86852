// Shadow volumes write only stencil (colour and depth writes are off).
out vec4 frag_color;

void main() {
    frag_color = vec4(0.0);
}
