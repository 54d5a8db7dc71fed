// The browser viewer (tprobe view, viewer/page): its folder and server, and the page itself in
// Debian's Chromium, headless, driven by Playwright (tests/node/viewer_shots.mjs). The page's
// screenshots are compared with `tprobe render` of the same camera, volume and decode: both shade
// one sample at each pixel's centre (no anti-aliasing on either side), and the comparison is of
// 16x16-block means of luma (render.hpp's block_error), so what is compared is the lighting, not
// the rasteriser's edges.
#include "cli_helpers.hpp"

#include <tprobe/eval/render.hpp>
#include <tprobe/eval/viewer.hpp>
#include <tprobe/image.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/volume_io.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>
#include <string>

namespace fs = std::filesystem;
using tprobe_test::read_bytes;
using tprobe_test::run_cli;
using tprobe_test::run_command;
using tprobe_test::source_path;

namespace {

// `tprobe view ARGS` in the background: its pid and port from what it prints first.
struct ViewServer {
    FILE* pipe = nullptr;
    long pid = -1;
    int port = -1;
    std::string printed;

    explicit ViewServer(const std::string& args) {
        pipe = popen(("sh -c 'echo $$; exec " + std::string(TPROBE_CLI) + " view " + args + " 2>&1'").c_str(), "r");
        char line[4096];
        if (pipe && std::fgets(line, sizeof line, pipe)) pid = std::atol(line);
        while (pipe && std::fgets(line, sizeof line, pipe)) {
            printed += line;
            const char* at = std::strstr(line, "http://127.0.0.1:");
            if (at) {
                port = std::atoi(at + 17);
                break;
            }
        }
    }
    std::string url() const { return "http://127.0.0.1:" + std::to_string(port) + "/"; }
    // SIGTERM, then its exit status (0: it stopped cleanly).
    int stop() {
        if (pid > 0) ::kill(pid_t(pid), SIGTERM);
        char buf[4096];
        while (pipe && std::fgets(buf, sizeof buf, pipe))
            printed += buf;
        const int st = pipe ? pclose(pipe) : -1;
        pipe = nullptr;
        return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    }
    ~ViewServer() {
        if (pipe) stop();
    }
};

// One HTTP/1.1 request to 127.0.0.1:port; the whole answer.
std::string http_request(int port, const std::string& request) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(std::uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    std::string out;
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
        ::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
        char buf[65536];
        ssize_t k;
        while ((k = ::recv(fd, buf, sizeof buf, 0)) > 0)
            out.append(buf, std::size_t(k));
    }
    ::close(fd);
    return out;
}
std::string http_get(int port, const std::string& target) {
    return http_request(port, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
}

bool have_browser() {
    const bool have = std::system("command -v node >/dev/null 2>&1") == 0 && fs::exists("/usr/bin/chromium") &&
                      fs::exists(source_path("tests/node/node_modules/playwright-core/package.json")) &&
                      fs::exists(source_path("viewer/node_modules/three/package.json"));
    if (!have) {
        if (std::getenv("TPROBE_REQUIRE_NODE"))
            FAIL("node, Chromium, tests/node's and viewer's packages are required here (TPROBE_REQUIRE_NODE=1): scripts/setup.sh "
                 "installs them");
        WARN("SKIPPED: node, /usr/bin/chromium or the npm packages of tests/node and viewer are missing (scripts/setup.sh installs them)");
    }
    return have;
}

// The page's shots: SITE is a URL or a folder; returns viewer_shots.mjs's results by name.
std::map<std::string, nlohmann::json> shoot(const std::string& site, const std::string& out, const nlohmann::json& shots) {
    const std::string spec = out + "/shots.json";
    tprobe_test::write_text(spec, shots.dump());
    const auto r =
        run_command("node " + source_path("tests/node/viewer_shots.mjs") + " " + site + " " + out + " \"$(cat " + spec + ")\" 2>&1");
    INFO(r.output);
    REQUIRE(r.status == 0);
    const std::string last = r.output.substr(r.output.rfind('\n', r.output.size() - 2) + 1);
    std::map<std::string, nlohmann::json> by_name;
    for (const auto& s : nlohmann::json::parse(last))
        by_name[s["name"].get<std::string>()] = s;
    return by_name;
}

// A baked, exported volume of a shipped scene, once per test run.
struct Baked {
    std::string dir, scene, vdb, nvdb;
};
const Baked& baked(const std::string& name, const std::string& scene_rel, const std::string& bake_args) {
    static std::map<std::string, Baked> cache;
    auto it = cache.find(name);
    if (it != cache.end()) return it->second;
    Baked b;
    b.dir = tprobe_test::temp_dir("viewer-" + name);
    b.scene = source_path(scene_rel);
    b.vdb = b.dir + "/" + name + ".vdb";
    b.nvdb = b.dir + "/" + name + ".nvdb";
    const auto bake = run_cli("bake " + b.scene + " -o " + b.vdb + " --quiet " + bake_args);
    INFO(bake.output);
    REQUIRE(bake.status == 0);
    // The .nvdb `tprobe render` reads, with the channels the viewer's KTX2 export carries.
    const auto ex = run_cli("export " + b.vdb + " -o " + b.nvdb + " --basis all --quiet");
    INFO(ex.output);
    REQUIRE(ex.status == 0);
    return cache[name] = b;
}

// `tprobe render` of a camera, and the display exposure the page is given to match its PNG.
tprobe::Image render(const Baked& b, const std::string& camera, int w, int h, const std::string& extra, const std::string& out) {
    const auto r = run_cli("render " + b.scene + " --volume " + b.nvdb + " --camera " + camera + " --width " + std::to_string(w) +
                           " --height " + std::to_string(h) + " -o " + out + ".exr " + extra);
    INFO(r.output);
    REQUIRE(r.status == 0);
    return tprobe::load_image(out + ".exr");
}

// A screenshot as displayed linear light: sRGB decoded (load_image).
tprobe::Image screenshot(const std::string& png) {
    return tprobe::load_image(png);
}
// A render as the page displays it: times the exposure, each channel clipped at 1 (an 8-bit
// display's white; the light sources and the brightest spots clip in both).
tprobe::Image displayed(tprobe::Image img, float exposure) {
    for (auto& p : img.pixels)
        for (int c = 0; c < 3; ++c)
            p[c] = std::min(1.0f, std::max(0.0f, p[c] * exposure));
    return img;
}

double block_error_16(const tprobe::Image& page, const tprobe::Image& reference) {
    tprobe::ErrorSummary es;
    tprobe::block_error(page, reference, 16, es);
    return es.block_rel_error;
}

double mean_luma(const tprobe::Image& img) {
    double s = 0;
    for (const auto& p : img.pixels)
        s += 0.2126 * p.x + 0.7152 * p.y + 0.0722 * p.z;
    return s / double(img.pixels.size());
}

std::string fmt(double x) {
    char b[32];
    std::snprintf(b, sizeof b, "%.9g", x);
    return b;
}

} // namespace

TEST_CASE("view: the server answers GET and HEAD of the folder's files only, with their content types", "[viewer]") {
    const Baked& b = baked("cornell", "scenes/cornell-box/cornell-box.json", "--rays 16 --seed 3");
    ViewServer s(b.vdb + " --port 0");
    INFO(s.printed);
    REQUIRE(s.port > 0);
    const std::string index = http_get(s.port, "/");
    CHECK(index.rfind("HTTP/1.1 200 OK\r\n", 0) == 0);
    CHECK(index.find("Content-Type: text/html") != std::string::npos);
    CHECK(index.find("<script type=\"module\" src=\"viewer.js\"") != std::string::npos);
    CHECK(http_get(s.port, "/viewer.js?x=1").find("Content-Type: text/javascript") != std::string::npos);
    CHECK(http_get(s.port, "/three/build/three.module.js").find("Content-Type: text/javascript") != std::string::npos);
    CHECK(http_get(s.port, "/probes/volume.json").find("\"tprobe-ktx2\"") != std::string::npos);
    const std::string head = http_request(s.port, "HEAD /viewer.json HTTP/1.1\r\n\r\n");
    CHECK(head.rfind("HTTP/1.1 200 OK\r\n", 0) == 0);
    CHECK(head.substr(head.find("\r\n\r\n") + 4).empty());
    for (const char* bad : {"/../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/probes/../../x", "/nothing.js", "/probes/", "/%zz"})
        CHECK(http_get(s.port, bad).rfind("HTTP/1.1 404 ", 0) == 0);
    CHECK(http_request(s.port, "POST / HTTP/1.1\r\n\r\n").rfind("HTTP/1.1 405 ", 0) == 0);
    CHECK(http_request(s.port, "garbage\r\n\r\n").rfind("HTTP/1.1 400 ", 0) == 0);
    // A second server on the same port is refused, naming it.
    const auto busy = run_cli("view " + b.vdb + " --port " + std::to_string(s.port));
    CHECK(busy.status != 0);
    CHECK(busy.output.find("127.0.0.1:" + std::to_string(s.port)) != std::string::npos);
    CHECK(s.stop() == 0);
}

TEST_CASE("view --out: a self-contained folder, written whole or not at all", "[viewer]") {
    const Baked& b = baked("cornell", "scenes/cornell-box/cornell-box.json", "--rays 16 --seed 3");
    const std::string site = b.dir + "/site";
    fs::remove_all(site);
    const auto r = run_cli("view " + b.vdb + " --out " + site);
    INFO(r.output);
    REQUIRE(r.status == 0);
    const auto desc = nlohmann::json::parse(read_bytes(site + "/viewer.json"));
    const tprobe::ProbeVolume vol = tprobe::read_volume(b.vdb);
    CHECK(desc["format"] == "tprobe-viewer");
    CHECK(desc["records"]["count"] == vol.probes.size());
    CHECK(fs::file_size(site + "/probes.bin") == vol.probes.size() * tprobe::kViewerProbeStride);
    CHECK(fs::file_size(site + "/environment.bin") ==
          std::uintmax_t(tprobe::kViewerEnvironmentWidth) * tprobe::kViewerEnvironmentHeight * 12);
    CHECK(desc["cameras"][0]["name"] == "front");
    // The page's shader is the runtime's own GLSL, byte for byte.
    CHECK(read_bytes(site + "/shaders/runtime_atlas.glsl") == read_bytes(source_path("include/tprobe/runtime/runtime_atlas.glsl")));
    for (const std::string& f : tprobe::kViewerThreeFiles)
        CHECK(fs::exists(site + "/three/" + f));
    // Every module specifier, the page's and three's, is relative or the import map's `three`
    // (which points into the folder): nothing names a CDN. The browser tests also refuse and count
    // every request that leaves the page's origin. (A line scan: std::regex recurses per character
    // and overflows the stack on three's 1.3 MB module.)
    int imports = 0;
    for (const auto& e : fs::recursive_directory_iterator(site)) {
        if (e.path().extension() != ".js" && e.path().extension() != ".html") continue;
        std::istringstream text(read_bytes(e.path().string()));
        for (std::string line; std::getline(text, line);) {
            const std::size_t first = line.find_first_not_of(" \t");
            if (first == std::string::npos) continue;
            const std::string head = line.substr(first, 7);
            const std::size_t from = line.find(" from ");
            if (from == std::string::npos || !(head.rfind("import", 0) == 0 || head.rfind("export", 0) == 0 || head[0] == '}')) continue;
            const std::size_t q = line.find_first_of("'\"", from);
            if (q == std::string::npos) continue;
            const std::string spec = line.substr(q + 1, line.find(line[q], q + 1) - q - 1);
            INFO(e.path() << ": " << spec);
            CHECK((spec.rfind("./", 0) == 0 || spec.rfind("../", 0) == 0 || spec == "three" || spec.rfind("three/addons/", 0) == 0));
            ++imports;
        }
    }
    CHECK(imports > 10);
    CHECK(read_bytes(site + "/index.html").find("\"three\": \"./three/build/three.module.js\"") != std::string::npos);
    for (const char* own : {"/index.html", "/viewer.js", "/probes.js", "/ktx2.js", "/zstd_worker.js", "/shading.js", "/three_grid.js"})
        CHECK(read_bytes(site + own).find("http") == std::string::npos);
    // Bad input: a message naming the file, a non-zero exit, nothing written.
    const std::string missing = b.dir + "/missing.vdb", corrupt = b.dir + "/corrupt.vdb", out2 = b.dir + "/site2";
    tprobe_test::write_text(corrupt, std::string(4096, 'x'));
    for (const std::string& bad : {missing, corrupt}) {
        const auto e = run_cli("view " + bad + " --out " + out2);
        INFO(e.output);
        CHECK(e.status != 0);
        CHECK(e.output.find(bad) != std::string::npos);
        CHECK(!fs::exists(out2));
    }
    const auto full = run_cli("view " + b.vdb + " --out " + site);
    CHECK(full.status != 0);
    CHECK(full.output.find("not empty") != std::string::npos);
    const auto noscene = run_cli("view " + b.vdb + " --scene " + b.dir + "/none.json --out " + out2);
    CHECK(noscene.status != 0);
    CHECK(noscene.output.find("none.json") != std::string::npos);
    CHECK(!fs::exists(out2));
    std::size_t partials = 0;
    for (const auto& e : fs::directory_iterator(b.dir))
        partials += e.path().filename().string().find(".partial-") != std::string::npos;
    CHECK(partials == 0);
}

TEST_CASE("viewer: Chromium's screenshots of the Cornell box match tprobe render's per decode, and the picker shows records",
          "[viewer][node]") {
    if (!have_browser()) return;
    const Baked& b = baked("cornell", "scenes/cornell-box/cornell-box.json", "--rays 16 --seed 3");
    const int w = 160, h = 160;
    const std::string out = b.dir + "/shots-cornell";
    fs::create_directories(out);
    const std::vector<std::string> decodes = {"", "ahd", "tz", "tl2"}; // tl2: its arrays fetched on demand
    std::map<std::string, tprobe::Image> renders;
    std::map<std::string, float> exposure;
    nlohmann::json shots = nlohmann::json::array();
    for (const std::string& d : decodes) {
        const std::string name = d.empty() ? "file" : d;
        renders[name] = render(b, "front", w, h, d.empty() ? "" : "--decode " + d, out + "/render-" + name);
        exposure[name] = tprobe::display_exposure(renders[name]);
        shots.push_back({{"name", name},
                         {"query", "camera=front&width=" + std::to_string(w) + "&height=" + std::to_string(h) + "&bare=1&spheres=0" +
                                       (d.empty() ? "" : "&decode=" + d) + "&exposure=" + fmt(exposure[name])}});
    }
    // The picker: aim at the valid probe nearest the camera that the view holds.
    const tprobe::ProbeVolume vol = tprobe::read_volume(b.vdb);
    const tprobe::Vec3f from{278, 273, -800}, fwd{0, 0, 1}, right{-1, 0, 0}, up{0, 1, 0}; // cameras.front (right = fwd x up)
    const float tan_half = std::tan(39.3077f * 3.14159265f / 360.0f);
    long target = -1;
    float best = 1e30f, px = 0, py = 0;
    for (std::size_t i = 0; i < vol.probes.size(); ++i) {
        const tprobe::Vec3f d = vol.lookup_position(vol.probes[i]) - from;
        const float z = dot(d, fwd), sx = dot(d, right) / z / tan_half, sy = dot(d, up) / z / tan_half;
        if (!vol.probes[i].valid || std::abs(sx) > 0.9f || std::abs(sy) > 0.9f || z >= best) continue;
        best = z, target = long(i), px = (sx + 1) * 0.5f * w, py = (1 - sy) * 0.5f * h;
    }
    REQUIRE(target >= 0);
    shots[0]["pick"] = {int(px), int(py)}; // the picker needs no spheres drawn, only their size
    shots[0]["query"] = shots[0]["query"].get<std::string>() + "&radius=0.3";
    shots.push_back({{"name", "spheres"}, {"query", "camera=front&width=64&height=64&bare=1&spheres=1"}, {"spheres", true}});
    ViewServer s(b.vdb + " --port 0 -q");
    REQUIRE(s.port > 0);
    auto res = shoot(s.url(), out, shots);
    for (const std::string& d : decodes) {
        const std::string name = d.empty() ? "file" : d;
        const auto& r = res[name];
        INFO(name << ": " << r.dump());
        REQUIRE(r["ready"] == true);
        CHECK(r["offsite"].empty());
        const double err = block_error_16(screenshot(out + "/" + name + ".png"), displayed(renders[name], exposure[name]));
        INFO("mean 16x16-block relative error of luma " << err);
        CHECK(err < 0.02);
    }
    // The record the picker shows is the probe's in the .vdb: the target or a sphere in front of it.
    const auto& pick = res["file"];
    INFO(pick.dump());
    REQUIRE(pick["picked"].is_object());
    const auto& rec = pick["picked"];
    const std::size_t i = rec["index"].get<std::size_t>();
    REQUIRE(i < vol.probes.size());
    const tprobe::ProbeRecord& p = vol.probes[i];
    const tprobe::Vec3f pos = vol.lookup_position(p);
    CHECK(rec["position"][0].get<float>() == pos.x);
    CHECK(rec["position"][2].get<float>() == pos.z);
    CHECK(rec["Y"].get<float>() == p.t.Y);
    CHECK(rec["Co"].get<float>() == p.t.Co);
    CHECK(rec["variance"].get<float>() == p.var_luma);
    CHECK(rec["samples"].get<std::uint32_t>() == p.samples);
    CHECK(rec["level"].get<int>() == int(p.level));
    CHECK(rec["valid"].get<bool>() == p.valid);
    CHECK(dot(pos - from, fwd) <= best + 0.6f * float(vol.spacing_at(p.level))); // at most a sphere's diameter nearer
    // One sphere per probe, found from the atlas alone: at the lookup position of a probe of its
    // level (within the atlas's offset code, a spacing / 4096; the coarser levels' lattices hold
    // points of the finer ones), with that probe's valid flag.
    const auto& sph = res["spheres"];
    REQUIRE(sph["ready"] == true);
    REQUIRE(sph["spheres"].is_object());
    const auto& centres = sph["spheres"]["centres"];
    REQUIRE(centres.size() == 3 * vol.probes.size());
    std::vector<bool> matched(vol.probes.size(), false);
    for (std::size_t k = 0; k < vol.probes.size(); ++k) {
        const tprobe::Vec3f c{centres[3 * k].get<float>(), centres[3 * k + 1].get<float>(), centres[3 * k + 2].get<float>()};
        const int level = sph["spheres"]["levels"][k].get<int>();
        std::size_t nearest = 0;
        float d2 = 1e30f;
        for (std::size_t n = 0; n < vol.probes.size(); ++n) {
            const tprobe::Vec3f d = vol.lookup_position(vol.probes[n]) - c;
            if (int(vol.probes[n].level) == level && dot(d, d) < d2) d2 = dot(d, d), nearest = n;
        }
        const tprobe::ProbeRecord& q = vol.probes[nearest];
        INFO("sphere " << k << " at " << c.x << " " << c.y << " " << c.z << ", level " << level << ", nearest probe " << nearest);
        CHECK(std::sqrt(d2) <= float(vol.spacing_at(q.level)) / 4096.0f);
        CHECK(!matched[nearest]);
        matched[nearest] = true;
        CHECK(sph["spheres"]["valid"][k].get<bool>() == q.valid);
    }
    CHECK(s.stop() == 0);
}

TEST_CASE("viewer: two-rooms with the visibility test off shows the leak into room B that the test prevents", "[viewer][node]") {
    if (!have_browser()) return;
    const Baked& b = baked("two-rooms", "scenes/two-rooms/two-rooms.json", "--rays 32 --seed 5");
    const int w = 192, h = 192;
    const std::string out = b.dir + "/shots-two-rooms";
    fs::create_directories(out);
    const tprobe::Image on = render(b, "room-b", w, h, "", out + "/render-on");
    const tprobe::Image off = render(b, "room-b", w, h, "--no-visibility", out + "/render-off");
    const float k = tprobe::display_exposure(on);
    const std::string q = "camera=room-b&width=192&height=192&bare=1&spheres=0&exposure=" + fmt(k);
    const std::string site = b.dir + "/site";
    fs::remove_all(site);
    REQUIRE(run_cli("view " + b.vdb + " --out " + site).status == 0);
    // The spheres from inside room B, small (many below a pixel, some behind the camera): the bricks
    // the page culls draw nothing that the vertex shader would draw.
    const std::string qs = "camera=room-b&width=192&height=192&bare=1&spheres=1&radius=0.02";
    auto res = shoot(site, out,
                     {{{"name", "on"}, {"query", q}},
                      {{"name", "off"}, {"query", q + "&visibility=0"}},
                      {{"name", "spheres-culled"}, {"query", qs}},
                      {{"name", "spheres-all"}, {"query", qs + "&cull=0"}}});
    for (const char* n : {"spheres-culled", "spheres-all"}) {
        INFO(n << ": " << res[n].dump());
        REQUIRE(res[n]["ready"] == true);
    }
    const std::size_t drawn = res["spheres-culled"]["spheresDrawn"], all = res["spheres-all"]["spheresDrawn"];
    INFO("spheres drawn: " << drawn << " of " << all);
    CHECK(drawn > 0);
    CHECK(drawn < all);
    CHECK(tprobe_test::read_bytes(out + "/spheres-culled.png") == tprobe_test::read_bytes(out + "/spheres-all.png"));
    for (const char* n : {"on", "off"}) {
        INFO(n << ": " << res[n].dump());
        REQUIRE(res[n]["ready"] == true);
    }
    const tprobe::Image page_on = screenshot(out + "/on.png"), page_off = screenshot(out + "/off.png");
    const tprobe::Image shown_on = displayed(on, k), shown_off = displayed(off, k);
    const double err_on = block_error_16(page_on, shown_on), err_off = block_error_16(page_off, shown_off);
    INFO("block error: visibility on " << err_on << ", off " << err_off);
    CHECK(err_on < 0.02);
    CHECK(err_off < 0.02);
    // Without the test the light of room A leaks through the wall: room B brightens, in the page as in render.
    const double ratio_page = mean_luma(page_off) / mean_luma(page_on), ratio_render = mean_luma(shown_off) / mean_luma(shown_on);
    INFO("mean luma off / on: page " << ratio_page << ", render " << ratio_render);
    CHECK(ratio_render > 1.2);
    CHECK(ratio_page > 1.2);
    CHECK(std::abs(ratio_page - ratio_render) < 0.05 * ratio_render);
}

namespace {
// FNV-1a 32 of a KTX2 file's one level (the level index's offset and length at bytes 80 and 88),
// inflated where it is Zstandard-supercompressed (scheme 2 at byte 44; its size at byte 96).
std::uint32_t ktx2_level_fnv1a32(const std::string& file) {
    std::uint64_t off = 0, len = 0, inflated = 0;
    std::uint32_t scheme = 0;
    std::memcpy(&off, file.data() + 80, 8);
    std::memcpy(&len, file.data() + 88, 8);
    std::memcpy(&inflated, file.data() + 96, 8);
    std::memcpy(&scheme, file.data() + 44, 4);
    std::string level = file.substr(std::size_t(off), std::size_t(len));
    if (scheme == 2) {
        level.assign(std::size_t(inflated), '\0');
        const std::size_t n = ZSTD_decompress(level.data(), level.size(), file.data() + off, std::size_t(len));
        REQUIRE(n == inflated);
    }
    std::uint32_t h = 0x811c9dc5u;
    for (const char c : level)
        h = (h ^ std::uint8_t(c)) * 0x01000193u;
    return h;
}
} // namespace

TEST_CASE("viewer: three.js's own LightProbeGrid from export --three-grid lights the scenes as tprobe render's SH L2 without "
          "visibility, and three's KTX2Loader reads the KTX2 export in Chromium",
          "[viewer][node]") {
    if (!have_browser()) return;
    struct View {
        const char *name, *scene, *bake, *camera;
        double bound; // the fitted grid's block error
    };
    // The two-rooms wall is thinner than a cell: light on its two sides differs, and a grid without
    // visibility blends both (docs/engines.md: what the engine's grid loses).
    for (const View& v : {View{"cornell", "scenes/cornell-box/cornell-box.json", "--rays 16 --seed 3", "front", 0.03},
                          View{"two-rooms", "scenes/two-rooms/two-rooms.json", "--rays 32 --seed 5", "room-b", 0.12}}) {
        INFO(v.name);
        const Baked& b = baked(v.name, v.scene, v.bake);
        const int w = 160, h = 160;
        const std::string out = b.dir + "/shots-three";
        fs::create_directories(out);
        // What three.js's grid should give: the runtime's SH L2 (decode sh2) without the visibility
        // test, and (fitted to it) with it.
        const tprobe::Image ref = render(b, v.camera, w, h, "--decode sh2 --no-visibility", out + "/render-sh2");
        const tprobe::Image ref_vis = render(b, v.camera, w, h, "--decode sh2", out + "/render-sh2-visibility");
        const float k = tprobe::display_exposure(ref);
        const std::string q =
            std::string("camera=") + v.camera + "&width=160&height=160&bare=1&spheres=0&lighting=three&exposure=" + fmt(k);
        std::map<std::string, double> err;
        for (const std::string fit : {"lookup-no-visibility", "points", "lookup"}) {
            INFO(fit);
            const bool visibility = fit == "lookup";
            const std::string site = b.dir + "/site-three-" + fit;
            fs::remove_all(site);
            const auto made = run_cli("view " + b.vdb + " --out " + site + " --three-grid " + fit);
            INFO(made.output);
            REQUIRE(made.status == 0);
            const auto desc = nlohmann::json::parse(read_bytes(site + "/viewer.json"));
            REQUIRE(desc["three_grid"] == "three-grid/light_probe_grid.json");
            nlohmann::json shots = {{{"name", "three-" + fit}, {"query", q}}};
            // three's KTX2Loader on the --ktx2 export the page reads (its light textures) and on the grid.
            std::vector<std::string> light;
            if (fit == "points") {
                for (const auto& t : nlohmann::json::parse(read_bytes(site + "/probes/volume.json"))["textures"])
                    if (t["format"] == "RGBA16F") light.push_back("probes/" + t["name"].get<std::string>());
                light.push_back("three-grid/light_probe_grid.ktx2");
                shots[0]["ktx2"] = light;
            }
            auto res = shoot(site, out, shots);
            const auto& r = res["three-" + fit];
            INFO(r.dump().substr(0, 4000));
            REQUIRE(r["ready"] == true);
            CHECK(r["offsite"].empty());
            err[fit] = block_error_16(screenshot(out + "/three-" + fit + ".png"), displayed(visibility ? ref_vis : ref, k));
            std::printf("three.js LightProbeGrid (%s), %s camera %s: mean 16x16-block relative error of luma %.4f against tprobe "
                        "render --decode sh2%s\n",
                        fit.c_str(), v.name, v.camera, err[fit], visibility ? "" : " --no-visibility");
            const nlohmann::json loaded = light.empty() ? nlohmann::json::array() : r["ktx2"];
            REQUIRE(loaded.size() == light.size());
            for (const auto& t : loaded) {
                const std::string name = t["name"];
                INFO(t.dump());
                const std::string bytes = read_bytes(site + "/" + name);
                std::uint32_t ext[3];
                std::memcpy(ext, bytes.data() + 20, 12);
                CHECK(t["isData3DTexture"] == true);
                CHECK(t["type"] == 1016);   // THREE.HalfFloatType
                CHECK(t["format"] == 1023); // THREE.RGBAFormat
                CHECK(t["width"] == ext[0]);
                CHECK(t["height"] == ext[1]);
                CHECK(t["depth"] == ext[2]);
                CHECK(t["bytes"] == std::uint64_t(ext[0]) * ext[1] * ext[2] * 8);
                CHECK(t["fnv1a32"] == ktx2_level_fnv1a32(bytes));
            }
        }
        CHECK(err["lookup-no-visibility"] < v.bound);
        CHECK(err["lookup-no-visibility"] < 0.6 * err["points"]);          // the fit is what reaches it
        if (std::string(v.name) == "cornell") CHECK(err["lookup"] < 0.03); // no thin wall: the visibility test's light fits too
    }
}

TEST_CASE("viewer: a corrupt or missing file gives a message in the page, never a blank page", "[viewer][node]") {
    if (!have_browser()) return;
    const Baked& b = baked("cornell", "scenes/cornell-box/cornell-box.json", "--rays 16 --seed 3");
    const std::string out = b.dir + "/shots-bad";
    fs::create_directories(out);
    struct Case {
        std::string name, file, bytes, expect;
    };
    const std::vector<Case> cases = {
        {"truncated-ktx2", "probes/irradiance_0.ktx2", std::string(200, '\0'), "irradiance_0.ktx2"},
        {"wrong-extent", "probes/probes.ktx2", "", "probes.ktx2"}, // filled below: a valid file of another extent
        {"missing-visibility", "probes/visibility.bin", "", "visibility.bin"},
        {"corrupt-zstd", "probes/irradiance_1.ktx2", "", "irradiance_1.ktx2: level 0's Zstandard data are corrupt"}, // filled below
        {"bad-json", "viewer.json", "{ not json", "viewer.json"},
        {"broken-module", "shading.js", "export function (", "shading.js"}, // a module that does not parse
    };
    nlohmann::json shots = nlohmann::json::array();
    for (const Case& c : cases) {
        const std::string site = b.dir + "/bad-" + c.name;
        fs::remove_all(site);
        REQUIRE(run_cli("view " + b.vdb + " --out " + site + " --quiet").status == 0);
        if (c.name == "wrong-extent")
            fs::copy_file(site + "/probes/indirection_0.ktx2", site + "/" + c.file, fs::copy_options::overwrite_existing);
        else if (c.name == "missing-visibility")
            fs::remove(site + "/" + c.file);
        else if (c.name == "corrupt-zstd") { // the level's Zstandard frame with one byte changed: its checksum fails
            std::string f = read_bytes(site + "/" + c.file);
            REQUIRE(f.size() > 200);
            f[f.size() - 40] = char(f[f.size() - 40] ^ 0x5a);
            tprobe_test::write_text(site + "/" + c.file, f);
        } else
            tprobe_test::write_text(site + "/" + c.file, c.bytes);
        shots.push_back(
            {{"name", c.name}, {"site", site}, {"query", "width=64&height=64&spheres=1"}, {"full", true}, {"timeout_ms", 30000}});
    }
    auto res = shoot(b.dir + "/bad-" + cases[0].name, out, shots); // one browser, each case's folder its own site
    for (const Case& c : cases) {
        const auto& r = res[c.name];
        INFO(c.name << ": " << r.dump());
        CHECK(r["ready"] == false);
        CHECK(r["statusShown"] == true);
        CHECK(r["error"].get<std::string>().find(c.expect) != std::string::npos);
        CHECK(r["status"] == r["error"]);
    }
}

namespace {
// `name`'s value in a JavaScript `export const NAME = 123;` or a GLSL `#define NAME 123u`.
long constant_in(const std::string& file, const std::string& name) {
    const std::string text = read_bytes(source_path(file));
    std::smatch m;
    const std::regex js("export const " + name + R"( = (\d+);)"), glsl("#define " + name + R"( (\d+)u?\b)");
    if (std::regex_search(text, m, js) || std::regex_search(text, m, glsl)) return std::stol(m[1]);
    FAIL(file << " defines no " << name);
    return -1;
}
} // namespace

TEST_CASE("viewer: the page's layout constants are the runtime's, the GLSL's and the records'", "[viewer]") {
    CHECK(constant_in("viewer/page/probes.js", "ATLAS_H_LEVEL") ==
          constant_in("include/tprobe/runtime/runtime_atlas.glsl", "TPROBE_ATLAS_H_LEVEL"));
    CHECK(constant_in("viewer/page/probes.js", "ATLAS_H_LEVEL") == long(offsetof(tprobe::rt::AtlasHeader, level) / 4));
    CHECK(constant_in("viewer/page/probes.js", "ATLAS_H_LEVEL_WORDS") ==
          constant_in("include/tprobe/runtime/runtime_atlas.glsl", "TPROBE_ATLAS_H_LEVEL_WORDS"));
    CHECK(constant_in("viewer/page/probes.js", "ATLAS_H_LEVEL_WORDS") == long(sizeof(tprobe::rt::AtlasLevel) / 4));
    CHECK(constant_in("viewer/page/probes.js", "ATLAS_HEADER_WORDS") == long(sizeof(tprobe::rt::AtlasHeader) / 4));
    CHECK(constant_in("viewer/page/probes.js", "WORDS_PER_ROW") == constant_in("viewer/page/atlas_webgl.glsl", "TPROBE_WEBGL_ROW"));
    CHECK(constant_in("viewer/page/probes.js", "RECORD_FLOATS") * 4 == long(tprobe::kViewerProbeStride));
    // The page compiles the runtime's file itself, after its WebGL2 declarations: they must stand
    // in for every resource runtime_atlas.glsl declares for Vulkan.
    const std::string webgl = read_bytes(source_path("viewer/page/atlas_webgl.glsl"));
    for (const char* r : {"tprobe_atlas_header", "tprobe_atlas_irradiance0", "tprobe_atlas_irradiance1", "tprobe_atlas_probes",
                          "tprobe_atlas_sh0", "tprobe_atlas_sh1", "tprobe_atlas_sh2", "tprobe_atlas_tl2a", "tprobe_atlas_tl2b",
                          "TPROBE_ATLAS_INDIRECTION", "TPROBE_ATLAS_VISIBILITY", "TPROBE_ATLAS_RESOURCES_DECLARED"}) {
        INFO(r);
        CHECK(webgl.find(r) != std::string::npos);
    }
}

TEST_CASE("viewer: the install ships every three.js file the folder copies, and only those", "[viewer]") {
    // CMakeLists.txt's `foreach(f ...)` list of viewer/node_modules/three files installed with the
    // page: `tprobe view` from an installed tree copies kViewerThreeFiles from there.
    const std::string cmake = read_bytes(source_path("CMakeLists.txt"));
    const std::size_t at = cmake.find("foreach(f build/three.module.js");
    REQUIRE(at != std::string::npos);
    const std::string list = cmake.substr(at + 10, cmake.find(')', at) - at - 10);
    std::istringstream words(list);
    std::vector<std::string> installed;
    for (std::string w; words >> w;)
        installed.push_back(w);
    std::vector<std::string> copied = tprobe::kViewerThreeFiles;
    std::sort(installed.begin(), installed.end());
    std::sort(copied.begin(), copied.end());
    CHECK(installed == copied);
}
