// runtime_atlas.glsl's resources in WebGL2 (GLSL ES 3.00): the page compiles this file, then
// runtime_atlas.glsl itself, then its own main (shading.js). WebGL2 has neither storage buffers
// nor `precise` nor ldexp: the indirection and visibility words are R32UI 2D textures of
// TPROBE_WEBGL_ROW words a row (probes.js), `precise` is dropped (the driver may fuse a * b + c,
// a rounding difference well below the 8-bit output's), and ldexp is built from the bits of
// 2^e, exact for the exponents the lookup uses (|e| <= 126), as runtime_glsl_names.hlsl does.
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp sampler3D;
precision highp usampler2D;
precision highp usampler3D;

#define precise
#define TPROBE_WEBGL_ROW 4096u
#define TPROBE_ATLAS_RESOURCES_DECLARED
uniform uvec4 tprobe_atlas_header[32]; // the atlas header's 512 bytes
uniform sampler3D tprobe_atlas_irradiance0; // (v.xyz, Y)
uniform sampler3D tprobe_atlas_irradiance1; // (Co, Cg, Z, 0)
uniform usampler3D tprobe_atlas_probes;
uniform usampler2D tprobe_atlas_indirection_words;
uniform usampler2D tprobe_atlas_visibility_words;
#ifdef TPROBE_ATLAS_SH1
uniform sampler3D tprobe_atlas_sh0;
uniform sampler3D tprobe_atlas_sh1;
uniform sampler3D tprobe_atlas_sh2;
#endif
#ifdef TPROBE_ATLAS_TL2
uniform usampler3D tprobe_atlas_tl2a;
uniform usampler3D tprobe_atlas_tl2b;
#endif

uint tprobe_webgl_word(usampler2D words, uint i) {
    return texelFetch(words, ivec2(int(i % TPROBE_WEBGL_ROW), int(i / TPROBE_WEBGL_ROW)), 0).x;
}
#define TPROBE_ATLAS_INDIRECTION(i) tprobe_webgl_word(tprobe_atlas_indirection_words, (i))
#define TPROBE_ATLAS_VISIBILITY(i) tprobe_webgl_word(tprobe_atlas_visibility_words, (i))
float tprobe_webgl_ldexp(float x, int e) {
    return x * uintBitsToFloat(uint(e + 127) << 23);
}
#define ldexp tprobe_webgl_ldexp
