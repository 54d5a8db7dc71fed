// Bake a scene in-process with the installed library, export the runtime volume, and sample it
// with the runtime header: the whole pipeline from a program of one's own.
//   bake_and_sample SCENE.json OUT.nvdb X Y Z
#include <tprobe/bake.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/scene.hpp>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>

int main(int argc, char** argv) {
    if (argc != 6) {
        std::fprintf(stderr, "usage: bake_and_sample SCENE.json OUT.nvdb X Y Z\n");
        return 2;
    }
    try {
        const tprobe::Scene scene = tprobe::load_scene(argv[1]);
        tprobe::BakeOptions opt;
        opt.rays = 64; // a quick bake
        tprobe::BakeStats stats;
        const tprobe::ProbeVolume vol = tprobe::bake(scene, opt, stats);
        tprobe::ExportOptions eo;
        tprobe::ExportStats es;
        const std::string bytes = tprobe::export_nanovdb_bytes(vol, eo, es);
        std::ofstream(argv[2], std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));

        const tprobe::rt::AlignedBytes data(bytes.data(), bytes.size());
        tprobe::rt::Volume rv;
        const tprobe::rt::Status st = rv.load(data.data(), data.size());
        if (st != tprobe::rt::Status::ok) {
            std::fprintf(stderr, "bake_and_sample: %s\n", tprobe::rt::status_text(st));
            return 1;
        }
        const float p[3] = {float(std::atof(argv[3])), float(std::atof(argv[4])), float(std::atof(argv[5]))}, n[3] = {0, 1, 0};
        float rgb[3];
        if (!rv.sample(p, n, rgb)) {
            std::fprintf(stderr, "bake_and_sample: no valid probe around the point\n");
            return 1;
        }
        std::printf("%u probes baked; irradiance %g %g %g W m^-2\n", rv.probe_count(), rgb[0], rgb[1], rgb[2]);
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bake_and_sample: %s\n", e.what());
        return 1;
    }
}
