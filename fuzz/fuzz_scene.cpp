// libFuzzer target: the scene parser (JSON text -> Scene, including the mesh and image files it
// names) on arbitrary input. Built by scripts/fuzz.sh (clang, -DTPROBE_FUZZ=ON); starting corpus in
// fuzz/corpus/scene. Anything but a tprobe::Error escaping parse_scene is a finding: the library
// has one error model.
#include <tprobe/error.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <string>
#include <unistd.h>

namespace {

// A sandbox folder with one small file of each kind a scene can name, so mutations that keep a
// file name reach the loaders.
std::string sandbox() {
    static const std::string dir = [] {
        char tmpl[] = "/tmp/tprobe-fuzz-scene-XXXXXX";
        const char* d = mkdtemp(tmpl);
        if (!d) std::abort();
        const std::string s = d;
        std::ofstream(s + "/tri.obj") << "mtllib tri.mtl\nv 0 0 0\nv 1 0 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n";
        std::ofstream(s + "/tri.mtl") << "newmtl m\nKd 0.5 0.5 0.5\nKe 0 0 0\nmap_Kd tex.png\n";
        tprobe::Image img;
        img.width = 4, img.height = 2;
        img.pixels.assign(8, tprobe::Vec3f{0.5f, 0.25f, 1.0f});
        tprobe::save_image(img, s + "/tex.png");
        tprobe::save_image(img, s + "/env.exr");
        std::ofstream(s + "/env.hdr", std::ios::binary) << "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 4\n" << std::string(32, '\x80');
        return s;
    }();
    return dir;
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string dir = sandbox();
    const std::string text(reinterpret_cast<const char*>(data), size);
    try {
        const tprobe::Scene s = tprobe::parse_scene(text, dir + "/fuzz.json", dir);
        (void)s.triangle_count();
    } catch (const tprobe::Error&) {
        // the expected outcome for almost every input
    }
    return 0;
}
