// Depth-only pass of a shadow map: no colour, the rasterised depth (plus the
// polygon offset of the slope-scaled bias) is all that is written.
#ifdef ALPHA_MASK
#include "include/material.glsl"
#include "include/surface_maps.glsl"
#endif

void main() {
#ifdef ALPHA_MASK
  #ifdef HAS_UV
    alpha_test(v_uv);
  #else
    alpha_test(vec2(0.0));
  #endif
#endif
}
