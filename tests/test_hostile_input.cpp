// Hostile and careless input, end to end through the CLI: an output never replaces an input, a
// device, a FIFO or another output; extreme numbers are refused by name before any work; a
// volume is never measured or rendered against another scene; every refusal exits 1, leaves the
// inputs byte for byte as they were and leaves no output.
#include "cli_helpers.hpp"

#include <tprobe/image.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_file.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

using namespace tprobe_test;
namespace fs = std::filesystem;

namespace {

const std::string kCornell = source_path("scenes/cornell-box/cornell-box.json");
const std::string kCourtyard = source_path("scenes/sky-courtyard/sky-courtyard.json");
const std::string kTwoRooms = source_path("scenes/two-rooms/two-rooms.json");

// A quad under a point light: bakes in milliseconds.
std::string tiny_scene(const std::string& extra = "") {
    return R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1]}], "probes": {"spacing": 0.5},
               "lights": [{"type": "point", "position": [0.5, 1, 0.5], "intensity": 2}], "bake": {"rays": 8})" +
           (extra.empty() ? std::string() : ", " + extra) + "}";
}

// Runs `args`, which must be refused: exit status 1, the message holds every one of `names`, the
// files in `unchanged` hold the bytes they held before, and none of `absent` exists.
void expect_refused(const std::string& args, const std::vector<std::string>& names, const std::vector<std::string>& unchanged = {},
                    const std::vector<std::string>& absent = {}) {
    std::vector<std::string> before;
    for (const std::string& f : unchanged)
        before.push_back(read_bytes(f));
    const RunResult r = run_cli(args);
    INFO(args << "\n" << r.output);
    CHECK(r.status == 1);
    for (const std::string& n : names)
        CHECK(r.output.find(n) != std::string::npos);
    for (size_t i = 0; i < unchanged.size(); ++i) {
        INFO(unchanged[i]);
        CHECK(!before[i].empty());
        CHECK(read_bytes(unchanged[i]) == before[i]);
    }
    for (const std::string& f : absent) {
        INFO(f);
        CHECK_FALSE(fs::exists(f));
    }
}

// The files left in `dir` whose names start with "." (an output's temporary).
std::vector<std::string> temporaries(const std::string& dir) {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string()[0] == '.') out.push_back(e.path().string());
    return out;
}

// A baked tiny volume and its .nvdb in a fresh folder.
struct Fixture {
    std::string dir, scene, vdb, nvdb;
    explicit Fixture(const std::string& name) : dir(temp_dir(name)) {
        scene = dir + "/tiny.json", vdb = dir + "/tiny.vdb", nvdb = dir + "/tiny.nvdb";
        write_text(scene, tiny_scene());
        REQUIRE(run_cli("bake " + scene + " -o " + vdb + " --quiet").status == 0);
        REQUIRE(run_cli("export " + vdb + " -o " + nvdb + " --quiet").status == 0);
    }
};

} // namespace

TEST_CASE("hostile: an output that is an input, or another output, is refused before any work and nothing changes", "[hostile][io]") {
    const Fixture f("hostile-same");
    const std::string& d = f.dir;
    expect_refused("bake " + f.scene + " -o " + f.scene, {"--output", "tiny.json", "an input"}, {f.scene});
    expect_refused("export " + f.vdb + " -o " + f.vdb, {"--output", "tiny.vdb"}, {f.vdb});
    expect_refused("export " + f.vdb + " --atlas " + f.vdb, {"--atlas", "tiny.vdb"}, {f.vdb});
    expect_refused("export " + f.vdb + " -o " + d + "/x --atlas " + d + "/x", {"--atlas", "--output", "same file"}, {f.vdb}, {d + "/x"});
    expect_refused("denoise " + f.vdb + " -o " + f.vdb, {"--output", "tiny.vdb"}, {f.vdb});
    // The same file under another name: a symbolic link, and a hard link.
    fs::create_symlink(f.scene, d + "/link.vdb");
    expect_refused("bake " + f.scene + " -o " + d + "/link.vdb", {"link.vdb", "an input"}, {f.scene});
    fs::create_hard_link(f.vdb, d + "/hard.vdb");
    expect_refused("denoise " + f.vdb + " -o " + d + "/hard.vdb", {"hard.vdb", "an input"}, {f.vdb});
    // A file the scene reads (its mesh).
    write_text(d + "/tri.obj", "v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n");
    write_text(d + "/mesh.json", R"({"objects": [{"type": "obj", "file": "tri.obj"}], "probes": {"spacing": 0.5}, "bake": {"rays": 4}})");
    expect_refused("bake " + d + "/mesh.json -o " + d + "/tri.obj", {"tri.obj", "a file the scene reads"}, {d + "/tri.obj"});
    // merge: a partial as the output.
    REQUIRE(run_cli("bake " + f.scene + " -o " + d + "/p0.tpart --shard 0/2 --quiet").status == 0);
    REQUIRE(run_cli("bake " + f.scene + " -o " + d + "/p1.tpart --shard 1/2 --quiet").status == 0);
    expect_refused("merge " + d + "/p0.tpart " + d + "/p1.tpart -o " + d + "/p0.tpart", {"--output", "p0.tpart", "a partial bake"},
                   {d + "/p0.tpart", d + "/p1.tpart"});
    // render: its derived outputs against its inputs (OUT.png is the .nvdb's name here).
    fs::copy_file(f.nvdb, d + "/img.png");
    expect_refused("render " + f.scene + " --volume " + d + "/img.png --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + d +
                       "/img.exr --width 4 --height 4",
                   {"--output's .png", "--volume"}, {d + "/img.png"}, {d + "/img.exr"});
    CHECK(temporaries(d).empty());
}

TEST_CASE("hostile: devices, FIFOs and folders at an output path are refused, and a link to a file is written through", "[hostile][io]") {
    const Fixture f("hostile-special");
    const std::string& d = f.dir;
    for (const char* dev : {"/dev/null", "/dev/full"}) {
        struct stat before {};
        REQUIRE(::stat(dev, &before) == 0);
        expect_refused(std::string("export ") + f.vdb + " -o " + dev, {dev, "character device"}, {f.vdb});
        struct stat after {};
        REQUIRE(::lstat(dev, &after) == 0);
        CHECK(S_ISCHR(after.st_mode)); // still the device, not a file renamed over it
    }
    REQUIRE(::mkfifo((d + "/fifo").c_str(), 0600) == 0);
    expect_refused("export " + f.vdb + " -o " + d + "/fifo", {"fifo", "FIFO"}, {f.vdb});
    struct stat st {};
    REQUIRE(::lstat((d + "/fifo").c_str(), &st) == 0);
    CHECK(S_ISFIFO(st.st_mode));
    fs::create_directory(d + "/folder");
    expect_refused("bake " + f.scene + " -o " + d + "/folder", {"folder", "a folder"}, {f.scene});
    CHECK(fs::is_directory(d + "/folder"));
    // A link to a device is the device.
    fs::create_symlink("/dev/null", d + "/null-link");
    expect_refused("export " + f.vdb + " -o " + d + "/null-link", {"null-link", "character device"}, {f.vdb});
    // A link to a regular file: the file is replaced, the link stays a link, its mode is kept.
    write_text(d + "/target.nvdb", "old");
    ::chmod((d + "/target.nvdb").c_str(), 0640);
    fs::create_symlink("target.nvdb", d + "/out-link.nvdb");
    const RunResult r = run_cli("export " + f.vdb + " -o " + d + "/out-link.nvdb --quiet");
    INFO(r.output);
    REQUIRE(r.status == 0);
    CHECK(fs::is_symlink(d + "/out-link.nvdb"));
    CHECK(read_bytes(d + "/target.nvdb") == read_bytes(f.nvdb));
    REQUIRE(::stat((d + "/target.nvdb").c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0640);
    CHECK(temporaries(d).empty());
}

TEST_CASE("hostile: an output folder that is missing or takes no files is refused before the tracing", "[hostile][io]") {
    const Fixture f("hostile-folder");
    // --rays 16777216 on the Cornell box would trace for hours: these end at once or time out.
    expect_refused("bake " + kCornell + " -o " + f.dir + "/missing/x.vdb --rays 16777216", {"--output", "missing", "does not exist"});
    expect_refused("bake " + kCornell + " -o /proc/tprobe-x.vdb --rays 16777216", {"--output", "/proc", "cannot create a file"});
    expect_refused("sweep " + kCornell + " --rays 16777216 --denoise off --points 2 --normals 1 --ref-samples 8 -o /proc/tprobe-sweep",
                   {"-o", "/proc"});
    write_text(f.dir + "/plain", "x");
    expect_refused("sweep " + kCornell + " --rays 16777216 --denoise off -o " + f.dir + "/plain", {"plain", "not a folder"});
    expect_refused("bake " + kCornell + " -o " + f.dir + "/a.vdb --rays 16777216 --denoise --sigma-l nan", {"--sigma-l"});
    expect_refused("bake " + kCornell + " -o " + f.dir + "/a.vdb --rays 16777216 --checkpoint " + f.dir + "/plain",
                   {"--checkpoint", "plain"});
    expect_refused("render " + kCornell + " --camera front -o /proc/tprobe-render.exr --spp 65536", {"/proc"});
}

TEST_CASE("hostile: huge, non-finite and negative numbers in a scene are refused by key, never a crash", "[hostile][scene]") {
    const std::string dir = temp_dir("hostile-scene");
    struct Case {
        std::string json, key;
    };
    const Case cases[] = {
        {tiny_scene(R"("environment": {"type": "constant", "radiance": 1, "rotation_deg": 1e100})"), "environment.rotation_deg"},
        {tiny_scene(R"("environment": {"type": "constant", "radiance": 1, "rotation_deg": 1e300})"), "environment.rotation_deg"},
        {tiny_scene(R"("environment": {"type": "constant", "radiance": 1, "rotation_deg": -1e300})"), "environment.rotation_deg"},
        {tiny_scene(R"("environment": {"type": "constant", "radiance": 1e30})"), "environment.radiance"},
        {tiny_scene(R"("environment": {"type": "constant", "radiance": 1e300})"), "environment.radiance"},
        {tiny_scene(R"("environment": {"type": "constant", "radiance": 1e6, "scale": 1e7})"), "environment.scale"},
        {tiny_scene(R"("materials": {"e": {"emission": 1e30}})"), "materials.e.emission"},
        {R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1]}], "lights": [{"type": "point", "position": [0.5, 1, 0.5], "intensity": 1e39}]})",
         "lights[0].intensity"},
        {R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1]}], "lights": [{"type": "point", "position": [1e30, 1, 0.5], "intensity": 1}]})",
         "lights[0].position[0]"},
        {tiny_scene(R"("cameras": {"c": {"from": [1e20, 0, 0], "at": [0, 0, 0]}})"), "cameras.c.from[0]"},
        {R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1], "transform": {"rotate_deg": [1e300, 0, 0]}}]})",
         "transform.rotate_deg[0]"},
        {R"({"objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1e300}]})", "objects[0].radius"},
    };
    int n = 0;
    for (const Case& c : cases) {
        const std::string scene = dir + "/s" + std::to_string(n) + ".json", out = dir + "/s" + std::to_string(n++) + ".vdb";
        write_text(scene, c.json);
        for (const std::string& cmd :
             {"bake " + scene + " -o " + out, "reference " + scene + " --at 0.5,0.5,0.5 --samples 16",
              "render " + scene + " --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + dir + "/img.exr --width 4 --height 4 --spp 1"})
            expect_refused(cmd, {scene, c.key}, {scene}, {out, dir + "/img.exr"});
    }
    // A rotation of many turns, in range, bakes as the same rotation reduced.
    write_text(dir + "/turns.json", tiny_scene(R"("environment": {"type": "sky", "rotation_deg": 720000090})"));
    write_text(dir + "/quarter.json", tiny_scene(R"("environment": {"type": "sky", "rotation_deg": 90})"));
    CHECK(run_cli("bake " + dir + "/turns.json -o " + dir + "/turns.vdb --quiet").status == 0);
    CHECK(run_cli("bake " + dir + "/quarter.json -o " + dir + "/quarter.vdb --quiet").status == 0);
}

TEST_CASE("hostile: points beyond what a ray accepts, and zero normals, are refused by option", "[hostile][cli]") {
    const Fixture f("hostile-points");
    expect_refused("reference " + kCornell + " --at 1e30,0,0", {"--at", "1e30"});
    expect_refused("reference " + kCornell + " --at 1e19,0,0 --samples 16", {"--at"});
    expect_refused("reference " + kCornell + " --at 278,274,280 --normal 0,0,0", {"--normal"});
    expect_refused("render " + kCornell + " --look-from 1e30,0,0 --look-at 0,0,0 -o " + f.dir + "/x.exr --width 4 --height 4",
                   {"--look-from"}, {}, {f.dir + "/x.exr"});
    expect_refused("query " + f.vdb + " --at 0.5,0.5,0.5 --normal 0,0,0", {"--normal"});
    expect_refused("query " + f.vdb + " --at 0.5,0.5,0.5 --normal-bias nan", {"--normal-bias"});
    expect_refused("query " + f.vdb + " --at nan,0,0", {"--at"});
}

TEST_CASE("hostile: work and memory beyond the stated bounds are refused by option, before any work", "[hostile][cli]") {
    const Fixture f("hostile-limits");
    expect_refused("compare " + f.scene + " --volume " + f.vdb + " --ref-samples 1000000000000", {"--ref-samples"});
    expect_refused("compare " + f.scene + " --volume " + f.vdb + " --ref-samples 4294967296", {"--ref-samples"});
    expect_refused("compare " + f.scene + " --volume " + f.vdb + " --ref-samples 1073741824", {"--ref-samples", "reference paths"});
    expect_refused("compare " + f.scene + " --volume " + f.vdb + " --ref-samples 0", {"--ref-samples"});
    expect_refused("compare " + f.scene + " --volume " + f.vdb + " --ref-samples -1", {"--ref-samples"});
    expect_refused("compare " + f.scene + " --volume " + f.vdb + " --points 100000 --normals 1024", {"--points", "--normals", "lookups"});
    expect_refused("reference " + f.scene + " --at 0.5,0.5,0.5 --samples 1000000000000", {"--samples"});
    expect_refused("render " + f.scene + " --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + f.dir +
                       "/r.exr --width 8192 --height 8192 --spp 4096",
                   {"--spp", "reference paths"}, {}, {f.dir + "/r.exr"});
    // A reference of more samples than one block chunk holds keeps its memory (it streams).
    const RunResult r = run_cli("reference " + f.scene + " --at 0.5,0.5,0.5 --samples 5000000 --json");
    INFO(r.output);
    CHECK(r.status == 0);
    // An EXR wider than any side tprobe reads (written by tprobe's own writer, which has no limit).
    {
        tprobe::Image wide;
        wide.width = 70000, wide.height = 1;
        wide.pixels.assign(70000, tprobe::Vec3f{1, 1, 1});
        tprobe::save_image(wide, f.dir + "/wide.exr");
        expect_refused("compare-env " + f.dir + "/wide.exr", {"wide.exr", "70000 x 1", "beyond the largest tprobe reads"});
    }
    // Images declaring more pixels than tprobe reads, refused from their header.
    write_text(f.dir + "/huge.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 10000 +X 20000\n");
    write_text(f.dir + "/vast.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n");
    for (const char* name : {"huge.hdr", "vast.hdr"}) {
        expect_refused("compare-env " + f.dir + "/" + name, {name, "beyond the largest tprobe reads"});
        write_text(f.dir + "/map.json", tiny_scene(std::string(R"("environment": {"type": "map", "file": ")") + name + "\"}"));
        expect_refused("bake " + f.dir + "/map.json -o " + f.dir + "/map.vdb", {"map.json", name, "beyond the largest"}, {},
                       {f.dir + "/map.vdb"});
    }
}

TEST_CASE("hostile: a volume is measured and rendered only against its own scene, unless asked", "[hostile][cli]") {
    const Fixture f("hostile-scene-hash");
    const std::string other = f.dir + "/other.json", other_vdb = f.dir + "/other.vdb", other_nvdb = f.dir + "/other.nvdb";
    write_text(other, tiny_scene(R"("environment": {"type": "constant", "radiance": 3})"));
    REQUIRE(run_cli("bake " + other + " -o " + other_vdb + " --quiet").status == 0);
    REQUIRE(run_cli("export " + other_vdb + " -o " + other_nvdb + " --quiet").status == 0);
    const std::string small = " --points 4 --normals 2 --ref-samples 16";
    expect_refused("compare " + f.scene + " --volume " + other_vdb + small, {"other.vdb", "another scene", "--any-scene"});
    expect_refused("compare " + f.scene + " --volume " + f.vdb + " --denoised " + other_vdb + small, {"other.vdb", "another scene"});
    expect_refused("render " + f.scene + " --volume " + other_nvdb + " --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + f.dir +
                       "/x.exr --width 4 --height 4",
                   {"other.nvdb", "another scene"}, {}, {f.dir + "/x.exr", f.dir + "/x.png"});
    // Asked for: it runs and says so.
    const RunResult c = run_cli("compare " + f.scene + " --volume " + other_vdb + small + " --any-scene");
    INFO(c.output);
    CHECK(c.status == 0);
    CHECK(c.output.find("warning") != std::string::npos);
    CHECK(c.output.find("--any-scene") != std::string::npos);
    const RunResult r = run_cli("render " + f.scene + " --volume " + other_nvdb + " --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + f.dir +
                                "/x.exr --width 4 --height 4 --any-scene");
    INFO(r.output);
    CHECK(r.status == 0);
    CHECK(r.output.find("warning") != std::string::npos);
    // Its own scene: no warning.
    const RunResult own = run_cli("compare " + f.scene + " --volume " + f.vdb + small);
    CHECK(own.status == 0);
    CHECK(own.output.find("warning") == std::string::npos);
}

TEST_CASE("hostile: option values are read strictly, and bad ones exit 1 with readable ranges", "[hostile][cli]") {
    const Fixture f("hostile-values");
    const std::string look = " --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + f.dir + "/x.exr --width 4 --height 4";
    expect_refused("compare-env " + source_path("scenes/sky-courtyard/sky-courtyard.json") + " --rotation nan", {"--rotation"});
    expect_refused("render " + f.scene + " --volume " + f.nvdb + look + " --fov nan", {"--fov"});
    expect_refused("bake " + f.scene + " -o " + f.dir + "/a.vdb --seed -1", {"--seed"}, {}, {f.dir + "/a.vdb"});
    expect_refused("bake " + f.scene + " -o " + f.dir + "/a.vdb --seed 18446744073709551615", {"--seed"}, {}, {f.dir + "/a.vdb"});
    expect_refused("bake " + f.scene + " -o " + f.dir + "/a.vdb --target-error nan", {"--target-error"}, {}, {f.dir + "/a.vdb"});
    expect_refused("bake " + f.scene + " -o " + f.dir + "/a.vdb --rays 0x10", {"--rays"}, {}, {f.dir + "/a.vdb"});
    expect_refused("render " + f.scene + " --camera c" + look, {"--camera", "--look-from"});
    // Ranges print as people write them, not as 309-digit numbers, and the status is 1, as docs/cli.md says.
    const RunResult r = run_cli("bake " + f.scene + " -o " + f.dir + "/a.vdb --spacing -1");
    INFO(r.output);
    CHECK(r.status == 1);
    CHECK(r.output.find("(0, 1e+12]") != std::string::npos);
    CHECK_FALSE(std::regex_search(r.output, std::regex("[0-9]{25}")));
    // A seed given is that seed, even where it equals no default.
    const RunResult s = run_cli("bake " + f.scene + " -o " + f.dir + "/s.vdb --seed 18446744073709551614");
    INFO(s.output);
    CHECK(s.status == 0);
    CHECK(s.output.find("seed 18446744073709551614") != std::string::npos);
}

TEST_CASE("hostile: maps and lights beyond float storage are refused, so no volume holds an infinity", "[hostile][image]") {
    const Fixture f("hostile-radiance");
    // RGBE with exponent 255 (2^119 x mantissa): 1.3e38, beyond any radiance a probe stores.
    std::string hdr = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 8 +X 16\n";
    for (int i = 0; i < 16 * 8; ++i)
        hdr += std::string("\xc8\xc8\xc8\xff", 4);
    write_text(f.dir + "/e255.hdr", hdr);
    expect_refused("compare-env " + f.dir + "/e255.hdr --format csv", {"e255.hdr", "pixel (0, 0)"});
    write_text(f.dir + "/map.json", tiny_scene(R"("environment": {"type": "map", "file": "e255.hdr"})"));
    expect_refused("bake " + f.dir + "/map.json -o " + f.dir + "/map.vdb", {"e255.hdr", "1e12"}, {}, {f.dir + "/map.vdb"});
    // compare-env's scale times the map's brightest pixel must stay in range too.
    std::string bright = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 8 +X 16\n";
    for (int i = 0; i < 16 * 8; ++i)
        bright += std::string("\x80\x80\x80\xa8", 4); // 0.5 x 2^40 = 5.5e11
    write_text(f.dir + "/bright.hdr", bright);
    expect_refused("compare-env " + f.dir + "/bright.hdr --scale 1000", {"--scale"});
    const RunResult ok = run_cli("compare-env " + f.dir + "/bright.hdr --format csv --normals 16");
    INFO(ok.output);
    CHECK(ok.status == 0);
    CHECK(all_finite(ok.output));
}

TEST_CASE("hostile: what silently went wrong now says so", "[hostile][cli]") {
    const Fixture f("hostile-silent");
    // --resume with nothing to resume from.
    expect_refused("bake " + f.scene + " -o " + f.dir + "/r.vdb --checkpoint " + f.dir + "/ck --resume", {"--resume", "no checkpoint"}, {},
                   {f.dir + "/r.vdb"});
    // A missing material library.
    write_text(f.dir + "/nomtl.obj", "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 0 1\nusemtl m\nf 1 2 3\n");
    write_text(f.dir + "/nomtl.json", R"({"objects": [{"type": "obj", "file": "nomtl.obj"}], "probes": {"spacing": 0.5}})");
    expect_refused("bake " + f.dir + "/nomtl.json -o " + f.dir + "/m.vdb", {"nomtl.obj", "gone.mtl"}, {}, {f.dir + "/m.vdb"});
    // A shard with no tile of its own says so (its partial is still written: merge needs every shard).
    const RunResult s = run_cli("bake " + f.scene + " -o " + f.dir + "/p1.tpart --shard 1/2");
    INFO(s.output);
    CHECK(s.status == 0);
    CHECK(s.output.find("shard 1 of 2 holds no tiles") != std::string::npos);
    // The sparse count never exceeds the dense grid it is compared with.
    for (const std::string& scene : {kCornell, kTwoRooms, f.scene}) {
        const RunResult b = run_cli("bake " + scene + " -o " + f.dir + "/sp.vdb --rays 1");
        INFO(b.output);
        REQUIRE(b.status == 0);
        std::smatch m;
        const std::string out = b.output;
        REQUIRE(std::regex_search(
            out, m,
            std::regex(R"(sparsity +([0-9]+) probes at spacing [0-9.e+]+ where a dense grid over the same region holds ([0-9]+))")));
        CHECK(std::stoull(m[1].str()) <= std::stoull(m[2].str()));
    }
}

TEST_CASE("hostile: the runtime checks every header word and answers no lookup with a zero normal", "[hostile][runtime]") {
    const Fixture f("hostile-runtime");
    tprobe::rt::AlignedBytes bytes;
    REQUIRE(tprobe::rt::read_file(f.nvdb, bytes));
    tprobe::rt::Volume vol;
    REQUIRE(vol.load(bytes.data(), bytes.size()) == tprobe::rt::Status::ok);
    CHECK(vol.scene_hash() != 0);
    const float p[3] = {0.5f, 0.25f, 0.5f}, up[3] = {0, 1, 0}, zero[3] = {0, 0, 0}, nan[3] = {NAN, 1, 0};
    float rgb[3];
    CHECK(vol.sample(p, up, rgb));
    CHECK_FALSE(vol.sample(p, zero, rgb));
    CHECK(rgb[0] == 0.0f);
    CHECK_FALSE(vol.sample(p, nan, rgb));
    // One bit flipped in each word of the header outside the checksum.
    for (std::size_t word : {offsetof(tprobe::rt::FileHeader, nanovdb_version), offsetof(tprobe::rt::FileHeader, reserved)}) {
        tprobe::rt::AlignedBytes b;
        REQUIRE(tprobe::rt::read_file(f.nvdb, b));
        b.data()[word] ^= 0x04;
        tprobe::rt::Volume v;
        CHECK(v.load(b.data(), b.size()) == tprobe::rt::Status::bad_header);
        const std::string flipped = f.dir + "/flip.nvdb";
        std::ofstream(flipped, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
        expect_refused("render " + f.scene + " --volume " + flipped + " --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + f.dir +
                           "/x.exr --width 4 --height 4",
                       {"flip.nvdb", "header"}, {}, {f.dir + "/x.exr"});
    }
}

TEST_CASE("hostile: compare's relative RMSE on three point sets agrees within the printed intervals", "[hostile][compare]") {
    // The Cornell box, where a few points next to the light carry most of the squared error: the
    // stratified point sets of three seeds must give figures whose 95% intervals agree.
    const std::string dir = temp_dir("hostile-seeds");
    REQUIRE(run_cli("bake " + kCornell + " -o " + dir + "/cb.vdb --rays 64 --quiet").status == 0);
    struct Figure {
        double value, lo, hi;
    };
    std::vector<Figure> tz;
    for (int seed = 1; seed <= 3; ++seed) {
        const RunResult r = run_cli("compare " + kCornell + " --volume " + dir +
                                    "/cb.vdb --points 512 --ref-samples 512 --format csv --seed " + std::to_string(seed));
        INFO(r.output);
        REQUIRE(r.status == 0);
        std::string header;
        for (const std::string& row : csv_rows(r.output, header)) {
            if (row.rfind("raw,tz,", 0) != 0) continue;
            std::vector<std::string> cells;
            std::stringstream ss(row);
            for (std::string c; std::getline(ss, c, ',');)
                cells.push_back(c);
            REQUIRE(cells.size() == 16);
            tz.push_back({std::stod(cells[6]), std::stod(cells[14]), std::stod(cells[15])});
        }
    }
    REQUIRE(tz.size() == 3);
    // Each interval holds its own figure, and every two overlap (two independent estimates need
    // not each fall inside the other's 95% interval, but their intervals must meet).
    for (const Figure& a : tz) {
        CHECK(a.lo < a.value);
        CHECK(a.value < a.hi);
        for (const Figure& b : tz) {
            INFO(a.value << " [" << a.lo << ", " << a.hi << "] against " << b.value << " [" << b.lo << ", " << b.hi << "]");
            CHECK(a.lo <= b.hi);
            CHECK(b.lo <= a.hi);
        }
    }
}
