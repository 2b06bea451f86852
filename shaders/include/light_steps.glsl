// LIGHT_STEP(i) for i = 0 .. LIGHT_COUNT - 1, each with a constant index: the includer
// (lighting.frag up to 16 lights; the masked pass without masks, deferred_light.frag)
// defines LIGHT_STEP and includes this file inside a function. On llvmpipe Mesa keeps `for (int i = 0; i < LIGHT_COUNT; ++i)` a loop
// whose uniform reads are indexed: 15-20% of a one-light deferred pass; the statements
// with constant indices are not. (Unrolled, the adds of a multi-light sum also fuse
// otherwise than in the loop: a pass that must round as lighting.frag's loop keeps it.)
// Lights from 16 on are a loop.
LIGHT_STEP(0)
#if LIGHT_COUNT > 1
LIGHT_STEP(1)
#endif
#if LIGHT_COUNT > 2
LIGHT_STEP(2)
#endif
#if LIGHT_COUNT > 3
LIGHT_STEP(3)
#endif
#if LIGHT_COUNT > 4
LIGHT_STEP(4)
#endif
#if LIGHT_COUNT > 5
LIGHT_STEP(5)
#endif
#if LIGHT_COUNT > 6
LIGHT_STEP(6)
#endif
#if LIGHT_COUNT > 7
LIGHT_STEP(7)
#endif
#if LIGHT_COUNT > 8
LIGHT_STEP(8)
#endif
#if LIGHT_COUNT > 9
LIGHT_STEP(9)
#endif
#if LIGHT_COUNT > 10
LIGHT_STEP(10)
#endif
#if LIGHT_COUNT > 11
LIGHT_STEP(11)
#endif
#if LIGHT_COUNT > 12
LIGHT_STEP(12)
#endif
#if LIGHT_COUNT > 13
LIGHT_STEP(13)
#endif
#if LIGHT_COUNT > 14
LIGHT_STEP(14)
#endif
#if LIGHT_COUNT > 15
LIGHT_STEP(15)
#endif
#if LIGHT_COUNT > 16
for (int light_step = 16; light_step < LIGHT_COUNT; ++light_step)
    LIGHT_STEP(light_step)
#endif
