// compare-env and sweep: exact answers for a constant and a single-pixel (directional) map, the
// analytic SH L1 error, and the sweep's CSV and charts.
#include "cli_helpers.hpp"

#include <tprobe/core/vec3.hpp>
#include <tprobe/eval/compare_env.hpp>
#include <tprobe/image.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <memory>
#include <sstream>

using namespace tprobe;
using namespace tprobe_test;

namespace {

Environment map_env(int w, int h, const Vec3f& fill) {
    Environment env;
    env.kind = Environment::Kind::map;
    auto img = std::make_shared<Image>();
    img->width = w, img->height = h;
    img->pixels.assign(size_t(w) * size_t(h), fill);
    env.map = img;
    return env;
}

const ErrorFigures& row(const std::vector<std::pair<Basis, ErrorFigures>>& rows, Basis b) {
    for (const auto& r : rows)
        if (r.first == b) return r.second;
    FAIL("no row for " << basis_name(b));
    return rows.front().second;
}

} // namespace

TEST_CASE("compare-env: a constant map gives zero error for every representation", "[compare][env]") {
    const Environment env = map_env(256, 128, {0.8f, 1.0f, 1.3f});
    EnvCompareSettings s;
    s.normals = 128;
    const EnvProbe p = make_env_probe(env, s);
    CHECK(p.r < 1e-6);
    for (size_t k = 0; k < p.reference.size(); ++k) // the pixel sum itself: pi L up to the pixels' cosine variation
        CHECK(luma(p.reference[k]) == Approx(kPi * luma(Vec3d{0.8, 1.0, 1.3})).epsilon(1e-4));
    for (const auto& r : compare_env(p)) {
        INFO(basis_name(r.first));
        if (r.first == Basis::tvec_literal) {
            CHECK(r.second.bias == Approx(4.0).epsilon(1e-4)); // the proposal's undivided ambient: 4x
            continue;
        }
        CHECK(r.second.rel_rmse < 1e-4);
        CHECK(r.second.rgb_rel_rmse < 1e-4);
        CHECK(r.second.colour_deg < 0.01);
        CHECK(r.second.bias == Approx(1.0).epsilon(1e-4));
    }
}

TEST_CASE("compare-env: colour that changes with direction is where the shared chroma loses", "[compare][env]") {
    // Red sky above, blue ground below, equal luma: the T-vector has one colour (the mean) for
    // every normal, SH L1 keeps a direction per channel.
    Environment env = map_env(128, 64, {0, 0, 0});
    auto& img = const_cast<Image&>(*env.map);
    for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 128; ++x)
            img.at(x, y) = y < 32 ? Vec3f{4, 0, 0} : Vec3f{0, 0, 4};
    EnvCompareSettings s;
    s.normals = 512;
    const auto rows = compare_env(make_env_probe(env, s));
    for (Basis b : {Basis::tvec_ahd, Basis::tvec_linear, Basis::tvec_geomerics})
        CHECK(row(rows, b).colour_deg > 20); // magenta everywhere against red-to-blue
    // T-vector linear and SH L1 linear carry the same luma, so their luma errors agree exactly; the
    // colour error is the shared chroma's alone.
    CHECK(row(rows, Basis::tvec_linear).rmse == Approx(row(rows, Basis::sh1_linear).rmse).epsilon(1e-4));
    CHECK(row(rows, Basis::sh1_linear).colour_deg < 0.5 * row(rows, Basis::tvec_linear).colour_deg);
    CHECK(row(rows, Basis::sh1_linear).rgb_rel_rmse < 0.5 * row(rows, Basis::tvec_linear).rgb_rel_rmse);
}

TEST_CASE("compare-env: one bright pixel (a directional light): ahd is exact, SH L1 has its analytic error", "[compare][env]") {
    Environment env = map_env(64, 32, {0, 0, 0});
    const_cast<Image&>(*env.map).at(21, 9) = {500, 400, 300};
    EnvCompareSettings s;
    s.normals = 4096;
    const EnvProbe p = make_env_probe(env, s);
    CHECK(p.r == Approx(1.0).epsilon(1e-6));
    const auto rows = compare_env(p);
    CHECK(row(rows, Basis::tvec_ahd).rel_rmse < 1e-5);
    CHECK(row(rows, Basis::tvec_literal).rel_rmse < 1e-5); // no ambient: the proposal's decode agrees
    // Linear L1 for a directional light of irradiance I: E = I max(1/4 + c/2, 0) against I max(c, 0),
    // c = cos uniform on [-1, 1]. The error is 1/4 + c/2 on [-1/2, 0] (integral of its square 1/96)
    // and 1/4 - c/2 on [0, 1] (1/48): RMSE^2 = (1/96 + 1/48)/2 = 1/64, mean E = 1/4, rel. RMSE = 1/2.
    CHECK(row(rows, Basis::sh1_linear).rel_rmse == Approx(0.5).epsilon(0.005));
    CHECK(row(rows, Basis::tvec_linear).rel_rmse == Approx(0.5).epsilon(0.005));
    // The same probe by Monte Carlo is no longer exact, but the same rays feed T and SH: the
    // T-vector linear decode and SH L1's luminance stay identical.
    s.rays = 64;
    const auto mc = compare_env(make_env_probe(env, s));
    CHECK(row(mc, Basis::tvec_linear).rmse == Approx(row(mc, Basis::sh1_linear).rmse).epsilon(1e-3));
}

TEST_CASE("compare-env: bad maps are refused with the file's name", "[compare][env][cli]") {
    const std::string dir = temp_dir("cenv");
    write_text(dir + "/broken.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 8\nabc");
    const auto r = run_cli("compare-env " + dir + "/broken.hdr");
    CHECK(r.status != 0);
    CHECK(r.output.find("broken.hdr") != std::string::npos);
    const auto m = run_cli("compare-env " + dir + "/missing.exr");
    CHECK(m.status != 0);
    CHECK(m.output.find("missing.exr") != std::string::npos);
}

TEST_CASE("cli: sweep writes one finite CSV row per setting and representation, and two charts", "[cli][sweep]") {
    const std::string dir = temp_dir("sweep");
    const auto r = run_cli("sweep " + source_path("scenes/sky-courtyard/sky-courtyard.json") +
                           " --rays 8,32 --denoise off,on --target-error 0,0.2 --points 6 --normals 2 --ref-samples 128 -o " + dir);
    INFO(r.output);
    REQUIRE(r.status == 0);
    CHECK(r.output.find("cheapest setting") != std::string::npos);
    std::string header;
    const auto rows = csv_rows(read_bytes(dir + "/sweep.csv"), header);
    CHECK(header.rfind("rays,denoise,target_error,seconds", 0) == 0);
    for (const std::string& line : rows) {
        INFO(line);
        CHECK(all_finite(line));
        std::istringstream f(line);
        std::string rays, dn, target, seconds;
        std::getline(f, rays, ','), std::getline(f, dn, ','), std::getline(f, target, ','), std::getline(f, seconds, ',');
        CHECK((rays == "8" || rays == "32"));
        CHECK((dn == "on" || dn == "off"));
        CHECK(std::stod(seconds) > 0);
    }
    CHECK(rows.size() == 2 * 2 * 2 * all_bases().size()); // rays x denoise x target x representation
    for (const char* svg : {"/sweep.svg", "/sweep-centres.svg"}) {
        const std::string s = read_bytes(dir + svg);
        CHECK(s.rfind("<svg", 0) == 0);
        CHECK(s.find("</svg>") != std::string::npos);
        CHECK(s.find("<path") != std::string::npos);
    }
    const auto bad = run_cli("sweep " + source_path("scenes/sky-courtyard/sky-courtyard.json") + " --rays 8,x -o " + dir);
    CHECK(bad.status != 0);
}
