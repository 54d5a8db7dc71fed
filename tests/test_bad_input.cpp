// Bad input, end to end through the CLI: every case exits non-zero with a message naming the file
// (and line or key where there is one), and leaves no output file, or the previous one untouched.
#include "cli_helpers.hpp"

#include <tprobe/image.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

using namespace tprobe_test;

namespace {

struct Expect {
    std::string name, body; // file written next to the scene
    std::string scene;      // scene JSON (refers to the file)
    std::string message;    // must appear in the output
};

std::string quad_scene(const std::string& extra) {
    return R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1]}], "probes": {"spacing": 0.5}, "bake": {"rays": 8})" +
           std::string(extra.empty() ? "" : "") + (extra.empty() ? "}" : ", " + extra + "}");
}
std::string obj_scene(const std::string& file) {
    return R"({"objects": [{"type": "obj", "file": ")" + file + R"("}], "probes": {"spacing": 0.5}, "bake": {"rays": 8}})";
}

void expect_refused(const std::string& dir, const Expect& e, int& n) {
    if (!e.name.empty()) write_text(dir + "/" + e.name, e.body);
    const std::string scene = dir + "/case" + std::to_string(n) + ".json", out = dir + "/case" + std::to_string(n) + ".vdb";
    ++n;
    write_text(scene, e.scene);
    const auto r = run_cli("bake " + scene + " -o " + out);
    INFO(e.scene << "\n" << r.output);
    CHECK(r.status == 1);
    CHECK(r.output.find(e.message) != std::string::npos);
    if (!e.name.empty()) CHECK(r.output.find(e.name) != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(out));
}

} // namespace

TEST_CASE("bad meshes: NaN, Inf, garbage and huge coordinates, truncated and empty files, degenerate triangles", "[errors][scene]") {
    const std::string dir = temp_dir("bad-mesh");
    int n = 0;
    const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 0 1\n";
    const Expect cases[] = {
        {"nan.obj", tri + "v nan 0 0\nf 1 2 3\nf 1 2 4\n", obj_scene("nan.obj"), "nan.obj:4: vertex coordinate 1 is 'nan'"},
        {"inf.obj", tri + "v 0 -inf 0\nf 1 2 4\n", obj_scene("inf.obj"), "inf.obj:4: vertex coordinate 2 is '-inf'"},
        {"junk.obj", "v 0 0 0\nv 1 zero 0\n", obj_scene("junk.obj"), "junk.obj:2: vertex coordinate 2 is 'zero'"},
        {"short.obj", "v 0 0\n", obj_scene("short.obj"), "short.obj:1: vertex coordinate 3"},
        {"huge.obj", tri + "v 1e30 0 0\nf 1 2 4\n", obj_scene("huge.obj"), "beyond +-1e12"},
        {"cut.obj", tri + "f 1 2", obj_scene("cut.obj"), "has no faces"},
        {"badref.obj", tri + "f 1 2 7\n", obj_scene("badref.obj"), "refers to a missing vertex"},
        {"empty.obj", "", obj_scene("empty.obj"), "has no faces"},
        {"flat.obj", tri + "v 2 0 0\nf 1 2 4\nf 3 3 3\n", obj_scene("flat.obj"), "has zero area (degenerate)"},
        {"cut.gltf", R"({"asset": {"version": "2.0"}, "buffers": [{"byteLength": 12)",
         R"({"objects": [{"type": "gltf", "file": "cut.gltf"}], "probes": {"spacing": 0.5}})", "cannot read glTF"},
        {"nomesh.glb", "glTF\x02\0\0\0", R"({"objects": [{"type": "gltf", "file": "nomesh.glb"}], "probes": {"spacing": 0.5}})",
         "nomesh.glb"},
        {"", "", R"({"objects": [{"type": "obj", "file": "absent.obj"}], "probes": {"spacing": 0.5}})", "absent.obj"},
    };
    for (const Expect& e : cases)
        expect_refused(dir, e, n);
    // Some degenerate triangles among good ones: dropped, counted and reported, the bake goes on.
    write_text(dir + "/mixed.obj", tri + "v 2 0 0\nf 1 2 3\nf 1 2 4\nf 2 2 2\n");
    write_text(dir + "/mixed.json", obj_scene("mixed.obj"));
    const auto r = run_cli("bake " + dir + "/mixed.json -o " + dir + "/mixed.vdb");
    INFO(r.output);
    CHECK(r.status == 0);
    CHECK(r.output.find("2 zero-area (degenerate) triangles were dropped") != std::string::npos);
    CHECK(r.output.find("(1 triangles") != std::string::npos);
}

TEST_CASE("bad images: truncated EXR, HDR and PNG, missing textures", "[errors][scene][image]") {
    const std::string dir = temp_dir("bad-image");
    // Valid files written by our own writer, then cut short.
    tprobe::Image img;
    img.width = 64, img.height = 32;
    img.pixels.assign(64 * 32, tprobe::Vec3f{1, 0.5f, 0.25f});
    tprobe::save_image(img, dir + "/full.exr");
    tprobe::save_image(img, dir + "/full.png");
    const std::string exr = read_bytes(dir + "/full.exr"), png = read_bytes(dir + "/full.png");
    REQUIRE(exr.size() > 400);
    REQUIRE(png.size() > 100);
    std::string hdr = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 32 +X 64\n";
    hdr += std::string(64 * 10 * 4, '\x40'); // 10 of 32 rows
    int n = 0;
    const Expect cases[] = {
        {"cut.exr", exr.substr(0, exr.size() / 2), quad_scene(R"("environment": {"type": "map", "file": "cut.exr"})"), "cut.exr"},
        {"head.exr", exr.substr(0, 40), quad_scene(R"("environment": {"type": "map", "file": "head.exr"})"), "head.exr"},
        {"cut.hdr", hdr, quad_scene(R"("environment": {"type": "map", "file": "cut.hdr"})"), "cut.hdr"},
        {"nohead.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", quad_scene(R"("environment": {"type": "map", "file": "nohead.hdr"})"),
         "nohead.hdr"},
        {"", "", quad_scene(R"("environment": {"type": "map", "file": "gone.exr"})"), "gone.exr"},
        {"cut.png", png.substr(0, png.size() / 2),
         R"({"materials": {"t": {"albedo": "cut.png"}}, "objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1], "material": "t"}], "probes": {"spacing": 0.5}})",
         "cut.png"},
        {"tex.obj", "mtllib tex.mtl\nv 0 0 0\nv 1 0 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n", obj_scene("tex.obj"),
         "material 'm' map_Kd: "},
    };
    write_text(dir + "/tex.mtl", "newmtl m\nKd 1 1 1\nmap_Kd missing.png\n");
    for (const Expect& e : cases)
        expect_refused(dir, e, n);
}

TEST_CASE("bad volumes: truncated and corrupted .vdb to info, query, denoise, export, and .nvdb to render", "[errors][io]") {
    const std::string dir = temp_dir("bad-volume");
    const std::string scene = source_path("scenes/cornell-box/cornell-box.json");
    REQUIRE(run_cli("bake " + scene + " -o " + dir + "/good.vdb --rays 8 --quiet").status == 0);
    REQUIRE(run_cli("export " + dir + "/good.vdb -o " + dir + "/good.nvdb --quiet").status == 0);
    const std::string vdb = read_bytes(dir + "/good.vdb"), nvdb = read_bytes(dir + "/good.nvdb");
    struct Bad {
        std::string name, bytes, message;
    };
    std::string flipped = vdb;
    flipped[vdb.size() / 3] = char(flipped[vdb.size() / 3] ^ 0x10);
    const Bad bad_vdb[] = {
        {"cut.vdb", vdb.substr(0, vdb.size() / 2), "truncated"},
        {"tail.vdb", vdb.substr(0, vdb.size() - 3), "truncated"},
        {"flip.vdb", flipped, "corrupted (checksum mismatch)"},
        {"empty.vdb", "", "truncated"},
    };
    for (const Bad& b : bad_vdb) {
        const std::string path = dir + "/" + b.name;
        write_text(path, b.bytes);
        for (const std::string& cmd : {"info " + path, "query " + path + " --at 278,274,280", "denoise " + path + " -o " + dir + "/den.vdb",
                                       "export " + path + " -o " + dir + "/out.nvdb"}) {
            const auto r = run_cli(cmd);
            INFO(cmd << "\n" << r.output);
            CHECK(r.status == 1);
            CHECK(r.output.find(b.name) != std::string::npos);
            CHECK(r.output.find(b.message) != std::string::npos);
        }
        CHECK_FALSE(std::filesystem::exists(dir + "/den.vdb"));
        CHECK_FALSE(std::filesystem::exists(dir + "/out.nvdb"));
    }
    std::string nflip = nvdb;
    nflip[nvdb.size() / 2] = char(nflip[nvdb.size() / 2] ^ 0x01);
    const Bad bad_nvdb[] = {
        {"cut.nvdb", nvdb.substr(0, nvdb.size() / 2), "truncated"}, {"flip.nvdb", nflip, "checksum"}, {"text.nvdb", "hello", "too small"}};
    for (const Bad& b : bad_nvdb) {
        const std::string path = dir + "/" + b.name;
        write_text(path, b.bytes);
        const auto r = run_cli("render " + scene + " --volume " + path + " --camera front --width 8 --height 8 -o " + dir + "/img.exr");
        INFO(r.output);
        CHECK(r.status == 1);
        CHECK(r.output.find(b.name) != std::string::npos);
        CHECK(r.output.find(b.message) != std::string::npos);
        CHECK_FALSE(std::filesystem::exists(dir + "/img.exr"));
    }
    // A failed bake leaves the previous volume under that name untouched.
    write_text(dir + "/broken.json", "{ \"objects\": [ }");
    const auto r = run_cli("bake " + dir + "/broken.json -o " + dir + "/good.vdb");
    CHECK(r.status == 1);
    CHECK(read_bytes(dir + "/good.vdb") == vdb);
}

TEST_CASE("inputs that are not regular files (a directory, /dev/zero) are refused, never read forever", "[errors][io]") {
    const std::string dir = temp_dir("not-regular");
    std::filesystem::create_directories(dir + "/adir");
    int n = 0;
    const Expect cases[] = {
        {"", "", obj_scene("/dev/zero"), "/dev/zero: not a regular file (expected OBJ file"},
        {"", "", obj_scene("adir"), "adir: not a regular file"},
        {"", "", R"({"objects": [{"type": "gltf", "file": "/dev/zero"}], "probes": {"spacing": 0.5}})", "expected glTF file"},
        {"", "", quad_scene(R"("environment": {"type": "map", "file": "/dev/zero"})"), "expected image file"},
        {"mtl.obj", "mtllib ../../../../../../dev/zero\nv 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n", obj_scene("mtl.obj"), "expected MTL file"},
    };
    for (const Expect& e : cases)
        expect_refused(dir, e, n);
    for (const std::string& cmd :
         {std::string("bake /dev/zero -o ") + dir + "/x.vdb", std::string("info /dev/zero"), std::string("info ") + dir + "/adir",
          std::string("render ") + source_path("scenes/cornell-box/cornell-box.json") + " --volume /dev/zero --camera front -o " + dir +
              "/x.exr"}) {
        const auto r = run_cli(cmd);
        INFO(cmd << "\n" << r.output);
        CHECK(r.status == 1);
        CHECK(r.output.find("not a regular file") != std::string::npos);
    }
    CHECK_FALSE(std::filesystem::exists(dir + "/x.vdb"));
}
