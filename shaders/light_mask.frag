// A light's mask (glrender/shadow_masks.py): drawn with the stencil test of the light's
// deferred pass, blended ONE + ONE into an RGBA8 target, it adds the light's bit,
// 2^(bit % 8) / 255 in channel bit / 8, where the light reaches the surface.
uniform vec4 u_mask_bit;
out vec4 frag_color;

void main() {
    frag_color = u_mask_bit;
}
