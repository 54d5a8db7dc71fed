// Minimal use of the runtime header: load a .nvdb exported by `tprobe export` and print the
// irradiance at a point. Build: c++ -std=c++17 -I include sample_volume.cpp (NanoVDB.h on the path).
//   sample_volume VOLUME.nvdb X Y Z [NX NY NZ]
#include <tprobe/runtime/runtime_file.hpp>

#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
    if (argc < 5) {
        std::fprintf(stderr, "usage: sample_volume VOLUME.nvdb X Y Z [NX NY NZ]\n");
        return 2;
    }
    tprobe::rt::AlignedBytes data; // NanoVDB grids must be 32-byte aligned
    if (!tprobe::rt::read_file(argv[1], data)) {
        std::fprintf(stderr, "sample_volume: cannot read %s\n", argv[1]);
        return 1;
    }
    tprobe::rt::Volume vol;
    const tprobe::rt::Status s = vol.load(data.data(), data.size());
    if (s != tprobe::rt::Status::ok) {
        std::fprintf(stderr, "sample_volume: %s: %s\n", argv[1], tprobe::rt::status_text(s));
        return 1;
    }
    const float p[3] = {float(std::atof(argv[2])), float(std::atof(argv[3])), float(std::atof(argv[4]))};
    const float n[3] = {argc > 7 ? float(std::atof(argv[5])) : 0.0f, argc > 7 ? float(std::atof(argv[6])) : 1.0f,
                        argc > 7 ? float(std::atof(argv[7])) : 0.0f};
    float rgb[3];
    if (!vol.sample(p, n, rgb)) {
        std::printf("no valid probe around the point\n");
        return 0;
    }
    std::printf("%u probes, spacing %g; irradiance %g %g %g W m^-2\n", vol.probe_count(), vol.spacing(), rgb[0], rgb[1], rgb[2]);
    return 0;
}
