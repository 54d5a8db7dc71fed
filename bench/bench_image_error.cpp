// Mean relative error of luma of one image against another (tprobe render's --diff measures,
// error_heatmap): per pixel and of the means of BLOCK x BLOCK pixel blocks (default 16), and the
// ratio of the images' mean luma. For
// example a 32-ray probe-lit render against the same view lit by a converged bake, which leaves
// only what the probes' noise does to the image.
//   bench_image_error IMAGE.exr REFERENCE.exr [HEATMAP.png [BLOCK]]
#include <tprobe/eval/render.hpp>
#include <tprobe/image.hpp>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <stdexcept>
#include <string>

using namespace tprobe;

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: bench_image_error IMAGE.exr REFERENCE.exr [HEATMAP.png [BLOCK]]\n");
        return 2;
    }
    try {
        const Image a = load_image(argv[1]), b = load_image(argv[2]);
        if (a.width != b.width || a.height != b.height)
            throw std::runtime_error(std::string(argv[1]) + " and " + argv[2] + " differ in size");
        const int block = argc > 4 ? std::atoi(argv[4]) : kDefaultErrorBlock;
        if (block < 1) throw std::runtime_error(std::string("BLOCK must be a positive number of pixels, not ") + argv[4]);
        ErrorSummary s;
        const Image heat = error_heatmap(a, b, s, nullptr, block);
        if (argc > 3 && std::string(argv[3]) != "-") save_image(heat, argv[3]);
        double la = 0, lb = 0; // the images' mean luma: does one lose or add light overall?
        for (size_t i = 0; i < a.pixels.size(); ++i)
            la += luma(a.pixels[i]), lb += luma(b.pixels[i]);
        std::printf("%s against %s: mean relative error of luma %.4f per pixel, %.4f of %dx%d block means; mean luma ratio %.4f\n", argv[1],
                    argv[2], s.mean_rel_error, s.block_rel_error, s.block, s.block, lb > 0 ? la / lb : 0.0);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_image_error: %s\n", e.what());
        return 1;
    }
    return 0;
}
