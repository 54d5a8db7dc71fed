// The runtime header alone, as an engine uses it: load a .nvdb and sample it.
//   runtime_only VOLUME.nvdb X Y Z
#include <tprobe/runtime.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 5) {
        std::fprintf(stderr, "usage: runtime_only VOLUME.nvdb X Y Z\n");
        return 2;
    }
    std::ifstream f(argv[1], std::ios::binary);
    const std::vector<char> file((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const tprobe::rt::AlignedBytes data(file.data(), file.size());
    tprobe::rt::Volume vol;
    const tprobe::rt::Status st = vol.load(data.data(), data.size());
    if (st != tprobe::rt::Status::ok) {
        std::fprintf(stderr, "runtime_only: %s: %s\n", argv[1], tprobe::rt::status_text(st));
        return 1;
    }
    const float p[3] = {float(std::atof(argv[2])), float(std::atof(argv[3])), float(std::atof(argv[4]))}, n[3] = {0, 1, 0};
    float rgb[3];
    if (!vol.sample(p, n, rgb)) {
        std::fprintf(stderr, "runtime_only: no valid probe around the point\n");
        return 1;
    }
    std::printf("irradiance %g %g %g W m^-2\n", rgb[0], rgb[1], rgb[2]);
    return 0;
}
