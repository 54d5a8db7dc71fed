// The source tree is the architecture (CMakeLists.txt, top): each layer may include only the
// layers before it. These tests read every #include line and hold the tree to that rule:
//   include/tprobe/core/     standard C++ and other core headers
//   include/tprobe/runtime/  + core, NanoVDB.h and the SSE2 intrinsics header
//   include/tprobe/          + runtime and other public headers (no third-party headers)
//   include/tprobe/eval/     the measurement library: + the library's public headers
//   capi/                    the runtime's C API: the runtime only
//   cli/, examples/          public headers only (never src/)
// and CMakeLists.txt lists (so installs) exactly the headers that exist under include/tprobe.
#include "cli_helpers.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using tprobe_test::source_path;

namespace {

struct Include {
    std::string file; // relative to the source root
    int line = 0;
    bool angled = false;
    std::string path;
};

std::vector<Include> includes_of(const fs::path& dir, bool recursive) {
    static const std::regex rx(R"(^\s*#\s*include\s*([<"])([^>"]+)[>"])");
    std::vector<Include> out;
    auto scan = [&](const fs::path& p) {
        const std::string ext = p.extension().string();
        if (ext != ".hpp" && ext != ".cpp" && ext != ".glsl") return;
        std::ifstream f(p);
        std::string text;
        int n = 0;
        while (std::getline(f, text)) {
            ++n;
            std::smatch m;
            if (std::regex_search(text, m, rx)) out.push_back({fs::relative(p, source_path("")).string(), n, m[1] == "<", m[2].str()});
        }
    };
    if (recursive) {
        for (const auto& e : fs::recursive_directory_iterator(dir))
            if (e.is_regular_file()) scan(e.path());
    } else {
        for (const auto& e : fs::directory_iterator(dir))
            if (e.is_regular_file()) scan(e.path());
    }
    return out;
}

// <vector>, <cstdint>: a standard library header (no directory, no extension).
bool is_standard(const Include& i) {
    return i.angled && std::regex_match(i.path, std::regex("[a-z_]+"));
}
// The compilers' x86 intrinsics (SSE2 on every x86-64 target; the atlas's AVX2 lanes, chosen at load).
bool is_x86_intrinsics(const Include& i) {
    return i.angled && (i.path == "emmintrin.h" || i.path == "immintrin.h" || i.path == "cpuid.h");
}

std::string where(const Include& i) {
    return i.file + ":" + std::to_string(i.line) + " includes " + i.path;
}

bool exists_in(const std::string& dir_rel, const std::string& path) {
    return fs::is_regular_file(source_path(dir_rel) + "/" + path);
}

} // namespace

TEST_CASE("layout: core headers include only the standard library and each other", "[layout]") {
    const auto incs = includes_of(source_path("include/tprobe/core"), false);
    REQUIRE(incs.size() > 9);
    for (const Include& i : incs) {
        INFO(where(i));
        CHECK((is_standard(i) || (!i.angled && i.path.find('/') == std::string::npos && exists_in("include/tprobe/core", i.path))));
    }
}

TEST_CASE("layout: the runtime includes only core, NanoVDB.h and the standard library", "[layout]") {
    const auto incs = includes_of(source_path("include/tprobe/runtime"), false);
    REQUIRE(incs.size() > 5);
    for (const Include& i : incs) {
        INFO(where(i));
        const bool ok = is_standard(i) || (i.angled && (i.path == "nanovdb/NanoVDB.h" || is_x86_intrinsics(i))) ||
                        (!i.angled && i.path.rfind("../core/", 0) == 0 && exists_in("include/tprobe", i.path.substr(3))) ||
                        (!i.angled && i.path.find('/') == std::string::npos && exists_in("include/tprobe/runtime", i.path));
        CHECK(ok);
    }
}

// The brick-atlas sampler and the lookup parts it shares compile without NanoVDB.
TEST_CASE("layout: the atlas sampler includes only core, runtime_common.hpp and the standard library", "[layout]") {
    int checked = 0;
    for (const Include& i : includes_of(source_path("include/tprobe/runtime"), false)) {
        if (i.file.find("runtime_atlas") == std::string::npos && i.file.find("runtime_common.hpp") == std::string::npos) continue;
        if (i.file.find(".glsl") != std::string::npos) continue;
        INFO(where(i));
        CHECK((is_standard(i) || (i.angled && is_x86_intrinsics(i)) ||
               (!i.angled && (i.path == "runtime_common.hpp" || i.path == "runtime_atlas.hpp" || i.path == "runtime_atlas_lanes.hpp" ||
                              i.path == "runtime_atlas_lanes_body.hpp" || i.path == "runtime_atlas_filtered.hpp")) ||
               (!i.angled && i.path.rfind("../core/", 0) == 0 && exists_in("include/tprobe", i.path.substr(3)))));
        ++checked;
    }
    CHECK(checked > 8);
}

TEST_CASE("layout: public headers include only core, runtime, each other and the standard library", "[layout]") {
    const auto incs = includes_of(source_path("include/tprobe"), false);
    REQUIRE(incs.size() > 20);
    for (const Include& i : incs) {
        INFO(where(i));
        CHECK((is_standard(i) || (!i.angled && exists_in("include/tprobe", i.path))));
        CHECK(i.path.rfind("eval/", 0) != 0); // the library never needs the measurements
    }
}

TEST_CASE("layout: the measurement library's headers include the library's public headers, each other and the standard library",
          "[layout]") {
    const auto incs = includes_of(source_path("include/tprobe/eval"), false);
    REQUIRE(incs.size() > 10);
    for (const Include& i : incs) {
        INFO(where(i));
        CHECK((is_standard(i) || (!i.angled && exists_in("include/tprobe/eval", i.path))));
    }
}

TEST_CASE("layout: the C API (capi/) is built on the runtime alone", "[layout]") {
    const auto incs = includes_of(source_path("capi"), false);
    REQUIRE(incs.size() >= 4);
    for (const Include& i : incs) {
        INFO(where(i));
        CHECK((is_standard(i) || (i.angled && i.path.rfind("tprobe/runtime/", 0) == 0 && exists_in("include", i.path))));
    }
}

TEST_CASE("layout: the CLI and the examples use the public API only", "[layout]") {
    for (const char* dir : {"cli", "examples"}) {
        const auto incs = includes_of(source_path(dir), true);
        REQUIRE(!incs.empty());
        for (const Include& i : incs) {
            INFO(where(i));
            if (is_standard(i)) continue;
            if (i.angled && i.path.rfind("tprobe/", 0) == 0) {
                CHECK(exists_in("include", i.path));
            } else if (!i.angled) {
                // A quoted include is the tool's own file, next to the includer.
                CHECK(fs::is_regular_file(source_path(fs::path(i.file).parent_path().string()) + "/" + i.path));
            } else {
                // Third-party and POSIX headers the tools themselves use (the library's
                // dependencies, OpenVDB, TBB, Embree, stay behind the public API; MPI is
                // tprobe-mpi's alone; the sockets are `tprobe view`'s server's).
                CHECK(std::regex_match(i.path, std::regex("(CLI|nlohmann)/.*|unistd\\.h|signal\\.h|mpi\\.h|"
                                                          "arpa/inet\\.h|netinet/in\\.h|poll\\.h|sys/socket\\.h")));
            }
        }
    }
}

TEST_CASE("layout: CMakeLists.txt lists every header under include/tprobe, and only those", "[layout]") {
    std::ifstream f(source_path("CMakeLists.txt"));
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string cmake = ss.str();
    std::set<std::string> listed, on_disk;
    const std::regex rx(R"(include/tprobe/[A-Za-z0-9_/]+\.(hpp|hlsl|glsl|h)\b)");
    for (auto it = std::sregex_iterator(cmake.begin(), cmake.end(), rx); it != std::sregex_iterator(); ++it)
        listed.insert(it->str());
    for (const auto& e : fs::recursive_directory_iterator(source_path("include/tprobe")))
        if (e.is_regular_file()) on_disk.insert(fs::relative(e.path(), source_path("")).string());
    REQUIRE(on_disk.size() > 20);
    for (const std::string& h : on_disk) {
        INFO(h << " is not listed in CMakeLists.txt (it would not be installed)");
        CHECK(listed.count(h) == 1);
    }
    for (const std::string& h : listed) {
        INFO(h << " is listed in CMakeLists.txt but does not exist");
        CHECK(on_disk.count(h) == 1);
    }
}

namespace {
// The library's areas in order (CMakeLists.txt's TPROBE_SOURCES): each may include its own and
// earlier areas' private headers (src/<area>/...) and the public headers they implement. File
// helpers and the volume formats (io) come first, the scene, the tracer, the bake, and the
// measurements that bake, trace and read volumes (eval) last.
const std::vector<std::string> kAreas = {"io", "scene", "trace", "bake", "eval"};
// The public headers each area implements; the rest (core, runtime, errors, limits, the probe
// volume's data model) any area may include.
const std::vector<std::pair<std::string, std::string>> kPublicOwner = {{"volume_io.hpp", "io"},
                                                                       {"export.hpp", "io"},
                                                                       {"image.hpp", "io"},
                                                                       {"output_paths.hpp", "io"},
                                                                       {"version.hpp", "io"},
                                                                       {"scene.hpp", "scene"},
                                                                       {"reference.hpp", "trace"},
                                                                       {"bake.hpp", "bake"},
                                                                       {"denoise.hpp", "bake"},
                                                                       {"threads.hpp", "bake"},
                                                                       {"layers.hpp", "bake"},
                                                                       {"eval/query.hpp", "eval"},
                                                                       {"eval/compare.hpp", "eval"},
                                                                       {"eval/compare_env.hpp", "eval"},
                                                                       {"eval/render.hpp", "eval"},
                                                                       {"eval/sweep.hpp", "eval"},
                                                                       {"scene_gltf.hpp", "scene"},
                                                                       {"eval/viewer.hpp", "eval"},
                                                                       {"eval/engine_grids.hpp", "eval"}};
int area_rank(const std::string& area) {
    for (std::size_t k = 0; k < kAreas.size(); ++k)
        if (kAreas[k] == area) return int(k);
    return -1;
}
// The area an include belongs to (-1: any area may include it), or -2 for an unknown header.
int include_rank(const std::string& path) {
    const std::size_t slash = path.find('/');
    if (slash == std::string::npos) return -2;
    const std::string head = path.substr(0, slash), rest = path.substr(slash + 1);
    if (head != "tprobe") return area_rank(head) >= 0 ? area_rank(head) : -2;
    for (const auto& [header, owner] : kPublicOwner)
        if (rest == header) return area_rank(owner);
    return -1;
}
// Why `i` (in src/<area>/) breaks the order, or "" when it keeps it.
std::string area_violation(const Include& i) {
    const std::string area = fs::path(i.file).parent_path().filename().string();
    const int own = area_rank(area);
    if (own < 0) return "unknown area " + area;
    if (i.path.find('/') == std::string::npos && exists_in("src/" + area, i.path)) return ""; // beside the includer
    const int to = include_rank(i.path);
    if (to == -2) return "not a tprobe header";
    if (to > own) return area + " may not include " + kAreas[std::size_t(to)] + "'s " + i.path;
    return "";
}
} // namespace

TEST_CASE("layout: each area of the library includes only its own and earlier areas (io, scene, trace, bake, eval)", "[layout]") {
    int checked = 0;
    for (const std::string& area : kAreas) {
        for (const Include& i : includes_of(source_path("src/" + area), false)) {
            if (i.angled) continue; // the standard library and the dependencies
            INFO(where(i));
            CHECK(area_violation(i) == "");
            ++checked;
        }
    }
    CHECK(checked > 60);
    // The rule catches a planted wrong-way include: io or trace reaching into bake or eval.
    CHECK(area_violation({"src/io/export.cpp", 1, false, "tprobe/bake.hpp"}) != "");
    CHECK(area_violation({"src/io/export.cpp", 1, false, "bake/probe_grid.hpp"}) != "");
    CHECK(area_violation({"src/trace/reference.cpp", 1, false, "tprobe/eval/query.hpp"}) != "");
    CHECK(area_violation({"src/trace/tracer.cpp", 1, false, "eval/chart.hpp"}) != "");
    CHECK(area_violation({"src/eval/query.cpp", 1, false, "tprobe/bake.hpp"}) == "");
    CHECK(area_violation({"src/bake/bake.cpp", 1, false, "io/output_file.hpp"}) == "");
}
