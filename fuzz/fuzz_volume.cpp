// libFuzzer target: the .vdb volume loader (read_volume) on arbitrary bytes. Built by
// scripts/fuzz.sh; starting corpus in fuzz/corpus/volume. Anything but a tprobe::Error escaping, or a
// successful read holding a non-finite value, is a finding.
//
// Two depths:
//  - default (what CI runs): the bytes exactly as a user's file would be, so read_volume's own
//    checks (the checksum trailer, then OpenVDB, then our grid conversion) stand guard;
//  - TPROBE_FUZZ_RESEAL=1: every input is sealed with a valid trailer first, so mutations reach
//    OpenVDB's parser. That finds problems inside OpenVDB 10 we cannot fix from here (a forged
//    metadata length makes it allocate 1.8 GB from a 735 KB file; a node leaks when a read throws
//    midway), which is why .vdb files carry a checksum and why files from untrusted sources should
//    go through the .nvdb runtime loader (include/tprobe/runtime/runtime.hpp), whose checks are our own.
#include <tprobe/error.hpp>
#include <tprobe/volume_io.hpp>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <string>
#include <unistd.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const std::string path = "/tmp/tprobe-fuzz-volume-" + std::to_string(::getpid()) + ".vdb";
    static const bool reseal = std::getenv("TPROBE_FUZZ_RESEAL") != nullptr;
    {
        std::ofstream f(path, std::ios::binary | std::ios::trunc);
        f.write(reinterpret_cast<const char*>(data), std::streamsize(size));
        if (reseal) {
            const std::string t = tprobe::volume_checksum_trailer(reinterpret_cast<const char*>(data), size);
            f.write(t.data(), std::streamsize(t.size()));
        }
    }
    try {
        const tprobe::ProbeVolume v = tprobe::read_volume(path);
        for (const auto& p : v.probes)
            if (!std::isfinite(p.t.Y) || !std::isfinite(p.t.v.x) || !std::isfinite(p.var_luma))
                std::abort(); // a non-finite value got through
    } catch (const tprobe::Error&) {
    }
    return 0;
}
