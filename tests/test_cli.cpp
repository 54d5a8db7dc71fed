// The CLI end to end: bake, info, query, reference, their errors, and determinism of the files.
#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <sstream>

using namespace tprobe_test;

TEST_CASE("cli: bake the Cornell box, info lists it, vdb_print reads it, query agrees with reference", "[cli]") {
    const std::string dir = temp_dir("cornell");
    const std::string vol = dir + "/cb.vdb";
    const auto b = run_cli("bake " + source_path("scenes/cornell-box/cornell-box.json") + " -o " + vol + " --rays 64");
    INFO(b.output);
    REQUIRE(b.status == 0);
    CHECK(b.output.find("valid") != std::string::npos);
    const auto info = run_cli("info " + vol);
    REQUIRE(info.status == 0);
    CHECK(info.output.find("tprobe_format_version: 5") != std::string::npos);
    if (std::system("command -v vdb_print >/dev/null 2>&1") == 0) {
        FILE* p = popen(("vdb_print " + vol + " 2>&1").c_str(), "r");
        std::string out;
        char buf[4096];
        size_t n;
        while ((n = fread(buf, 1, sizeof buf, p)) > 0)
            out.append(buf, n);
        CHECK(pclose(p) == 0);
        for (const char* g : {"tvec_v", "tvec_ycocg", "sh_c8", "zh3_zonal", "probe_flags", "visibility", "variance_luma"})
            CHECK(out.find(g) != std::string::npos);
    } else {
        WARN("vdb_print not installed: skipping its check");
    }
    const auto q = run_cli("query " + vol + " --at 278,274,280 --normal 0,1,0 --basis all --json");
    INFO(q.output);
    REQUIRE(q.status == 0);
    const auto j = nlohmann::json::parse(q.output);
    const double sh2 = j["irradiance"]["sh2"][1].get<double>();
    const auto r = run_cli("reference " + source_path("scenes/cornell-box/cornell-box.json") +
                           " --at 278,274,280 --normal 0,1,0 --samples 20000 --json");
    REQUIRE(r.status == 0);
    const auto jr = nlohmann::json::parse(r.output);
    const double ref = jr["irradiance"][1].get<double>();
    // Facing the light at the box centre; 64 rays and trilinear blending between 50 mm probes:
    // within 20% of the reference (accuracy is measured properly by `compare`, see the README).
    CHECK(sh2 == Approx(ref).epsilon(0.2));
    CHECK(jr["std_error"][1].get<double>() < 0.05 * ref);
}

TEST_CASE("cli: a bake is bit-identical for 1 and 2 threads and across runs", "[cli][determinism]") {
    const std::string dir = temp_dir("determinism");
    const std::string scene = source_path("scenes/two-rooms/two-rooms.json");
    REQUIRE(run_cli("bake " + scene + " -o " + dir + "/t1.vdb --rays 32 --threads 1 --quiet").status == 0);
    REQUIRE(run_cli("bake " + scene + " -o " + dir + "/t2.vdb --rays 32 --threads 2 --quiet").status == 0);
    REQUIRE(run_cli("bake " + scene + " -o " + dir + "/t2b.vdb --rays 32 --threads 2 --quiet").status == 0);
    const std::string a = read_bytes(dir + "/t1.vdb"), b = read_bytes(dir + "/t2.vdb"), c = read_bytes(dir + "/t2b.vdb");
    REQUIRE(a.size() > 1000);
    CHECK(a == b);
    CHECK(b == c);
    // The courtyard adds probes after tracing (lighting-driven refinement of its coarse levels).
    const std::string cy = source_path("scenes/sky-courtyard/sky-courtyard.json");
    REQUIRE(run_cli("bake " + cy + " -o " + dir + "/c1.vdb --rays 32 --threads 1 --quiet").status == 0);
    REQUIRE(run_cli("bake " + cy + " -o " + dir + "/c2.vdb --rays 32 --threads 2 --quiet").status == 0);
    CHECK(read_bytes(dir + "/c1.vdb") == read_bytes(dir + "/c2.vdb"));
    // A different seed changes the payload.
    REQUIRE(run_cli("bake " + scene + " -o " + dir + "/s2.vdb --rays 32 --seed 2 --quiet").status == 0);
    CHECK(read_bytes(dir + "/s2.vdb") != a);
}

TEST_CASE("cli: the volume round-trips through the .vdb file exactly", "[cli][io]") {
    const std::string dir = temp_dir("roundtrip");
    REQUIRE(run_cli("bake " + source_path("scenes/sky-courtyard/sky-courtyard.json") + " -o " + dir + "/c.vdb --rays 16 --quiet").status ==
            0);
    const tprobe::ProbeVolume v = tprobe::read_volume(dir + "/c.vdb");
    tprobe::write_volume(v, dir + "/c2.vdb");
    const tprobe::ProbeVolume w = tprobe::read_volume(dir + "/c2.vdb");
    REQUIRE(v.probes.size() == w.probes.size());
    REQUIRE(v.probes.size() > 100);
    for (size_t i = 0; i < v.probes.size(); ++i) {
        const auto &p = v.probes[i], &q = w.probes[i];
        REQUIRE((p.i == q.i && p.j == q.j && p.k == q.k && p.valid == q.valid && p.visibility == q.visibility));
        REQUIRE((p.t.Y == q.t.Y && p.t.v == q.t.v && p.sh.c[5] == q.sh.c[5] && p.var_luma == q.var_luma));
    }
    CHECK(v.meta.at("scene_hash") == w.meta.at("scene_hash"));
}

TEST_CASE("cli: errors name what is wrong and exit non-zero without output", "[cli][errors]") {
    const std::string dir = temp_dir("errors");
    struct Case {
        const char* json;
        const char* expect;
    };
    const Case cases[] = {
        {"{ \"objects\": [ }", "malformed JSON"},
        {R"({"objectz": []})", "objectz: unknown key"},
        {R"({"probes": {"spacing": -1}})", "probes.spacing: expected a number in (0,"},
        {R"({"probes": {"spacing": "big"}})", "probes.spacing: expected a number, got string"},
        {R"({"bake": {"rays": 0}})", "bake.rays: expected a whole number in [1,"},
        {R"({"bake": {"bounces": 5000}})", "bake.bounces: expected a whole number in [0, 1000]"},
        {R"({"lights": [{"type": "point", "position": [0, 0, 0], "intensity": -1}]})",
         "lights[0].intensity: expected a number in [0, 1e+12]"},
        {R"({"lights": [{"type": "point", "position": [0, 0, 0]}]})", "lights[0]: missing required key 'intensity'"},
        {R"({"objects": [{"type": "obj", "file": "nope.obj"}]})", "nope.obj"},
        {R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1e30, 0, 0], "v": [0, 0, 1]}]})",
         "objects[0].u[0]: expected a coordinate within +-1e+12"},
        {R"({"objects": [{"type": "box", "min": [0, 0, 0], "max": [1, 1, 1], "material": "nope"}]})",
         "objects[0].material: no material named 'nope'"},
        {R"({"environment": {"type": "map", "file": "missing.hdr"}})", "missing.hdr: cannot open image file"},
        {R"({"objects": []})", "no geometry, so give explicit probe bounds"},
        {R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1000, 0, 0], "v": [0, 0, 1000]}], "probes": {"spacing": 0.01}})",
         "the largest spacing that fits is about"},
    };
    int n = 0;
    for (const Case& c : cases) {
        const std::string scene = dir + "/bad" + std::to_string(n) + ".json", out = dir + "/bad" + std::to_string(n++) + ".vdb";
        write_text(scene, c.json);
        const auto r = run_cli("bake " + scene + " -o " + out);
        INFO(c.json << "\n" << r.output);
        CHECK(r.status == 1);
        CHECK(r.output.find(c.expect) != std::string::npos);
        CHECK(r.output.find(scene) != std::string::npos);
        CHECK_FALSE(std::filesystem::exists(out));
    }
    // Missing scene, bad volume, bad arguments.
    CHECK(run_cli("bake " + dir + "/none.json -o " + dir + "/x.vdb").status == 1);
    write_text(dir + "/junk.vdb", "not a volume at all");
    auto r = run_cli("info " + dir + "/junk.vdb");
    CHECK(r.status == 1);
    CHECK(r.output.find("junk.vdb") != std::string::npos);
    r = run_cli("query " + dir + "/junk.vdb --at 0,0,0");
    CHECK(r.status == 1);
    r = run_cli("query x.vdb --at 1,2");
    CHECK(r.status != 0);
    CHECK(run_cli("bake").status != 0);
    CHECK(run_cli("--version").output.find("volume format 5") != std::string::npos);
}

TEST_CASE("cli: query far from any probe and bad bases are clear errors", "[cli][errors]") {
    const std::string dir = temp_dir("query");
    REQUIRE(run_cli("bake " + source_path("scenes/cornell-box/cornell-box.json") + " -o " + dir + "/cb.vdb --rays 8 --quiet").status == 0);
    auto r = run_cli("query " + dir + "/cb.vdb --at 1e6,0,0");
    CHECK(r.status == 1);
    CHECK(r.output.find("no valid probe around") != std::string::npos);
    r = run_cli("query " + dir + "/cb.vdb --at 278,274,280 --basis sh9");
    CHECK(r.status == 1);
    CHECK(r.output.find("expected one of") != std::string::npos);
    r = run_cli("query " + dir + "/cb.vdb --at 278,274,280 --normal 0,0,0");
    CHECK(r.status == 1);
    // Export's decode: an unknown name lists the known ones; tz needs the zonal scalar. No file either way.
    r = run_cli("export " + dir + "/cb.vdb -o " + dir + "/x.nvdb --decode nope");
    CHECK(r.status == 1);
    CHECK(r.output.find("decode 'nope' is not one of ahd, literal, linear, geomerics, blend, hallucinated, tz") != std::string::npos);
    r = run_cli("export " + dir + "/cb.vdb -o " + dir + "/x.nvdb --basis tvec --decode tz");
    CHECK(r.status == 1);
    CHECK(r.output.find("needs the zonal scalar") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/x.nvdb"));
    r = run_cli("export " + dir + "/cb.vdb -o " + dir + "/x.nvdb --basis tvec --decode ahd");
    CHECK(r.status == 0);
    CHECK(r.output.find("tvec, half, decode ahd") != std::string::npos);
}

TEST_CASE("cli: denoise and bake --denoise write denoised volumes", "[cli][denoise]") {
    const std::string dir = temp_dir("denoise-cli");
    const std::string scene = source_path("scenes/two-rooms/two-rooms.json");
    REQUIRE(run_cli("bake " + scene + " -o " + dir + "/raw.vdb --rays 16 --quiet").status == 0);
    auto r = run_cli("denoise " + dir + "/raw.vdb -o " + dir + "/den.vdb --iterations 2");
    INFO(r.output);
    REQUIRE(r.status == 0);
    CHECK(r.output.find("mean relative standard error") != std::string::npos);
    CHECK(run_cli("info " + dir + "/den.vdb").output.find("a-trous B3, 2 iterations") != std::string::npos);
    r = run_cli("bake " + scene + " -o " + dir + "/bd.vdb --rays 16 --denoise");
    REQUIRE(r.status == 0);
    CHECK(r.output.find("denoise ") != std::string::npos);
    CHECK(run_cli("denoise " + dir + "/raw.vdb -o " + dir + "/x.vdb --iterations 9").output.find("--iterations") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/x.vdb"));
    // The defaults, as the volume's metadata names them: the direction term's variance is the
    // larger of the measured one and the T-only bound, the range kernels Gaussian, and the point
    // light's exact part stays out of the filter.
    const std::string info = run_cli("info " + dir + "/bd.vdb").output;
    CHECK(info.find("direction variance larger") != std::string::npos);
    CHECK(info.find("gaussian range kernels") != std::string::npos);
    CHECK(info.find("delta lights kept exact") != std::string::npos);
    // The research switches (DenoiseOptions::Research) and the removed variants are no CLI
    // options: CLI11 refuses them as unknown, and nothing is written.
    for (const char* removed : {"--variance t-only", "--direction-variance measured", "--variance-pooling none", "--range-kernel laplacian",
                                "--quadratic-iterations 0", "--risk-candidates 3", "--risk-pool-rounds 1", "--guide-passes 0",
                                "--guide-noise guide", "--guide-width 1", "--filter-delta-lights", "--no-penumbra-totals"}) {
        for (const std::string& cmd :
             {"denoise " + dir + "/raw.vdb -o " + dir + "/x.vdb ", "bake " + scene + " -o " + dir + "/x.vdb --rays 4 --denoise "}) {
            r = run_cli(cmd + removed);
            INFO(cmd + removed << "\n" << r.output);
            CHECK(r.status == 1);
            CHECK(r.output.find("not expected") != std::string::npos);
            CHECK_FALSE(std::filesystem::exists(dir + "/x.vdb"));
        }
    }
}

TEST_CASE("bake --target-error beats a uniform budget of the same cost on the worst probe", "[cli][adaptive]") {
    const tprobe::Scene s = tprobe::load_scene(source_path("scenes/cornell-box/cornell-box.json"));
    tprobe::BakeOptions o;
    o.rays = 1024;
    o.target_error = 0.04;
    o = tprobe::resolve_options(s, o);
    tprobe::BakeStats ad;
    tprobe::bake(s, o, ad);
    REQUIRE(ad.placement.valid > 0);
    const double per_probe = double(ad.probe_samples) / double(ad.placement.valid);
    CHECK(per_probe < 0.75 * 1024); // converged probes stopped early
    tprobe::BakeOptions u = o;
    u.target_error = 0;
    u.rays = std::uint32_t(std::ceil(per_probe));
    tprobe::BakeStats un;
    tprobe::bake(s, u, un);
    CHECK(un.probe_samples >= ad.probe_samples);
    CHECK(ad.rel_err_max < un.rel_err_max); // same cost, lower worst-probe error
    CHECK(ad.uniform_equivalent_rays > per_probe);
}

TEST_CASE("cli: compare prints one finite row per representation", "[cli][compare]") {
    const auto r = run_cli("compare " + source_path("scenes/sky-courtyard/sky-courtyard.json") +
                           " --rays 16 --points 8 --normals 3 --ref-samples 256 --format csv");
    INFO(r.output);
    REQUIRE(r.status == 0);
    std::string header;
    const auto rows = csv_rows(r.output, header);
    CHECK(header.rfind("volume,representation", 0) == 0);
    for (const std::string& line : rows)
        CHECK(all_finite(line));
    CHECK(rows.size() == tprobe::all_bases().size());
}

TEST_CASE("cli: render without --volume is the reference alone, with its transport settings", "[cli][render]") {
    const std::string dir = temp_dir("render-ref");
    const std::string scene = source_path("scenes/cornell-box/cornell-box.json");
    const std::string view = " --camera front --width 24 --height 24 --spp 4";
    auto r = run_cli("render " + scene + view + " --bounces 0 --seed 5 -o " + dir + "/b0.exr");
    INFO(r.output);
    REQUIRE(r.status == 0);
    CHECK(r.output.find("4 spp, 0 bounces, seed 5") != std::string::npos);
    CHECK(std::filesystem::exists(dir + "/b0.png"));
    REQUIRE(run_cli("render " + scene + view + " --bounces 3 --seed 5 -o " + dir + "/b3.exr --quiet").status == 0);
    REQUIRE(run_cli("render " + scene + view + " --bounces 3 --seed 6 -o " + dir + "/b3s6.exr --quiet").status == 0);
    REQUIRE(run_cli("render " + scene + view + " --bounces 3 --seed 6 -o " + dir + "/b3s6-again.exr --quiet").status == 0);
    const tprobe::Image b0 = tprobe::load_image(dir + "/b0.exr"), b3 = tprobe::load_image(dir + "/b3.exr");
    double sum0 = 0, sum3 = 0;
    for (size_t i = 0; i < b0.pixels.size(); ++i)
        sum0 += b0.pixels[i].y, sum3 += b3.pixels[i].y;
    CHECK(sum3 > 1.2 * sum0);                                                    // interreflection adds light: --bounces is honoured
    CHECK(read_bytes(dir + "/b3s6.exr") == read_bytes(dir + "/b3s6-again.exr")); // a seed is reproducible
    CHECK(read_bytes(dir + "/b3s6.exr") != read_bytes(dir + "/b3.exr"));         // and --seed is honoured
    r = run_cli("render " + scene + view + " --diff -o " + dir + "/d.exr");
    CHECK(r.status == 1);
    CHECK(r.output.find("--diff needs --volume") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/d.exr"));
    r = run_cli("render --help");
    CHECK(r.output.find("default 64") != std::string::npos);
    CHECK(r.output.find("default: the scene's bake.bounces") != std::string::npos);
    std::filesystem::remove_all(dir);
}

TEST_CASE("cli: docs/cli.md is the CLI's own --help, as scripts/cli_docs.sh writes it", "[cli][docs]") {
    const std::string cmd = "bash " + source_path("scripts/cli_docs.sh") + " --check " + std::string(TPROBE_CLI) + " 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    REQUIRE(p);
    std::string out;
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0)
        out.append(buf, n);
    const int st = pclose(p);
    INFO(out);
    CHECK(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == 0);
}
