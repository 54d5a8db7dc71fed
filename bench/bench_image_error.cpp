// Mean relative error of luma of one image against another (tprobe render's --diff measure,
// error_heatmap): for example a 32-ray probe-lit render against the same view lit by a converged
// bake, which leaves only what the probes' noise does to the image.
//   bench_image_error IMAGE.exr REFERENCE.exr [HEATMAP.png]
#include <tprobe/image.hpp>
#include <tprobe/render.hpp>

#include <cstdio>
#include <exception>
#include <stdexcept>

using namespace tprobe;

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: bench_image_error IMAGE.exr REFERENCE.exr [HEATMAP.png]\n");
        return 2;
    }
    try {
        const Image a = load_image(argv[1]), b = load_image(argv[2]);
        if (a.width != b.width || a.height != b.height)
            throw std::runtime_error(std::string(argv[1]) + " and " + argv[2] + " differ in size");
        ErrorSummary s;
        const Image heat = error_heatmap(a, b, s);
        if (argc > 3) save_image(heat, argv[3]);
        std::printf("%s against %s: mean relative error of luma %.4f\n", argv[1], argv[2], s.mean_rel_error);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_image_error: %s\n", e.what());
        return 1;
    }
    return 0;
}
