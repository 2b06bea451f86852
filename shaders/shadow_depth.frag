// Depth-only pass of a shadow map: no colour, the rasterised depth (plus the
// polygon offset of the slope-scaled bias) is all that is written.
void main() {
}
