// Interrupted bakes: SIGKILL and SIGINT part-way, then --resume, must give the volume an
// uninterrupted bake gives, byte for byte, with light-group layers too; bad checkpoints are
// refused with the file's name.
#include "bake/checkpoint.hpp"
#include "bake_helpers.hpp"
#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/error.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

using namespace tprobe_test;

namespace {

const std::string kScene = source_path("scenes/sky-courtyard/sky-courtyard.json");

// Starts `tprobe args...` with output discarded; returns its pid.
pid_t spawn(const std::vector<std::string>& args) {
    const pid_t pid = fork();
    if (pid == 0) {
        std::vector<char*> argv;
        argv.push_back(const_cast<char*>(TPROBE_CLI));
        for (const auto& a : args)
            argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        std::freopen("/dev/null", "w", stdout);
        std::freopen("/dev/null", "w", stderr);
        execv(TPROBE_CLI, argv.data());
        _exit(127);
    }
    return pid;
}

bool wait_for_file(const std::string& path, double seconds) {
    const auto t0 = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
        if (std::filesystem::exists(path)) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
}

std::vector<std::string> bake_args(const std::string& out, const std::string& ckpt) {
    return {"bake", kScene, "-o", out, "--rays", "1024", "--checkpoint", ckpt, "--checkpoint-interval", "0.1", "--quiet"};
}

// The FNV-1a 64 trailer of a results file, recomputed over its bytes (after an edit).
void reseal(std::string& file) {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (std::size_t i = 0; i + 8 < file.size(); ++i)
        h = (h ^ std::uint8_t(file[i])) * 0x100000001b3ull;
    std::memcpy(&file[file.size() - 8], &h, 8);
}

// Where a results file's first record starts (checkpoint.hpp's layout).
std::size_t first_record(const std::string& file) {
    std::size_t at = 16;
    std::uint64_t probes = 0, n = 0;
    std::memcpy(&probes, &file[at], 8), at += 8;
    std::memcpy(&n, &file[at], 8), at += 8 + n; // key
    std::memcpy(&n, &file[at], 8), at += 8 + n; // label
    return at + 8 + probes;                     // done count, done flags
}

std::string args_line(const std::vector<std::string>& a) {
    std::string s;
    for (size_t i = 0; i < a.size(); ++i)
        s += (i ? " " : "") + a[i];
    return s;
}

} // namespace

TEST_CASE("checkpoint: a bake killed part-way (SIGKILL) resumes to the identical volume", "[checkpoint][slow]") {
    const std::string dir = temp_dir("ckpt-kill");
    const auto ref = run_cli("bake " + kScene + " -o " + dir + "/ref.vdb --rays 1024 --threads 1 --quiet");
    REQUIRE(ref.status == 0);
    const std::vector<std::string> args = bake_args(dir + "/out.vdb", dir + "/ck");
    const pid_t pid = spawn(args);
    REQUIRE(pid > 0);
    REQUIRE(wait_for_file(dir + "/ck/bake.ckpt", 20));
    std::this_thread::sleep_for(std::chrono::milliseconds(150)); // past the first checkpoint, mid-bake
    kill(pid, SIGKILL);
    int st = 0;
    waitpid(pid, &st, 0);
    REQUIRE(WIFSIGNALED(st));
    CHECK_FALSE(std::filesystem::exists(dir + "/out.vdb")); // no half-written volume under the final name
    const auto res = run_cli("bake " + kScene + " -o " + dir + "/out.vdb --rays 1024 --checkpoint " + dir + "/ck --resume");
    INFO(res.output);
    REQUIRE(res.status == 0);
    CHECK(res.output.find("resumed") != std::string::npos);
    CHECK(read_bytes(dir + "/out.vdb") == read_bytes(dir + "/ref.vdb"));
    CHECK_FALSE(std::filesystem::exists(dir + "/ck/bake.ckpt")); // spent once the volume is written
}

TEST_CASE("checkpoint: Ctrl-C stops within two seconds, says how to resume, and resumes identically", "[checkpoint][slow]") {
    const std::string dir = temp_dir("ckpt-int");
    const auto ref = run_cli("bake " + kScene + " -o " + dir + "/ref.vdb --rays 1024 --quiet");
    REQUIRE(ref.status == 0);
    // Run through the shell so the message can be captured.
    std::vector<std::string> args = bake_args(dir + "/out.vdb", dir + "/ck");
    args.insert(args.end(), {"--threads", "2"});
    const std::string log = dir + "/log.txt";
    const pid_t pid = fork();
    if (pid == 0) {
        std::freopen(log.c_str(), "w", stderr);
        std::freopen("/dev/null", "w", stdout);
        std::vector<char*> argv;
        argv.push_back(const_cast<char*>(TPROBE_CLI));
        for (const auto& a : args)
            argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        execv(TPROBE_CLI, argv.data());
        _exit(127);
    }
    REQUIRE(wait_for_file(dir + "/ck/bake.ckpt", 20));
    const auto t0 = std::chrono::steady_clock::now();
    kill(pid, SIGINT);
    int st = 0;
    waitpid(pid, &st, 0);
    const double stop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(stop_seconds < 2.0);
    REQUIRE(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == 130);
    const std::string msg = read_bytes(log);
    INFO(msg);
    CHECK(msg.find("--resume") != std::string::npos);
    CHECK(msg.find("bake.ckpt") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/out.vdb"));
    // Resume with a different thread count: still identical.
    const auto res = run_cli(args_line(bake_args(dir + "/out.vdb", dir + "/ck")) + " --resume --threads 1");
    INFO(res.output);
    REQUIRE(res.status == 0);
    CHECK(read_bytes(dir + "/out.vdb") == read_bytes(dir + "/ref.vdb"));
}

TEST_CASE("checkpoint: a layered bake stopped part-way resumes to the identical volume, and only as a layered bake",
          "[checkpoint][groups][slow]") {
    const std::string dir = temp_dir("ckpt-layers-cli");
    const auto ref = run_cli("bake " + kScene + " -o " + dir + "/ref.vdb --rays 1024 --layers --threads 1 --quiet");
    REQUIRE(ref.status == 0);
    std::vector<std::string> args = bake_args(dir + "/out.vdb", dir + "/ck");
    args.push_back("--layers");
    const pid_t pid = spawn(args);
    REQUIRE(pid > 0);
    REQUIRE(wait_for_file(dir + "/ck/bake.ckpt", 20));
    std::this_thread::sleep_for(std::chrono::milliseconds(300)); // mid-bake, some probes finished
    kill(pid, SIGTERM);
    int st = 0;
    waitpid(pid, &st, 0);
    REQUIRE(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == 130);
    // Without --layers it is another bake: refused, naming the file and the layers.
    const auto plain = run_cli(args_line(bake_args(dir + "/out.vdb", dir + "/ck")) + " --resume");
    INFO(plain.output);
    CHECK(plain.status == 1);
    CHECK(plain.output.find("bake.ckpt: checkpoint is of a different bake (layers sun,environment in the file, no layers here") !=
          std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/out.vdb"));
    // With them, on another thread count: the uninterrupted bake's bytes.
    const auto res =
        run_cli("bake " + kScene + " -o " + dir + "/out.vdb --rays 1024 --layers --checkpoint " + dir + "/ck --resume --threads 2");
    INFO(res.output);
    REQUIRE(res.status == 0);
    CHECK(res.output.find("resumed") != std::string::npos);
    CHECK(res.output.find("layers     2: sun (") != std::string::npos);
    CHECK(read_bytes(dir + "/out.vdb") == read_bytes(dir + "/ref.vdb"));
}

TEST_CASE("checkpoint: other settings, corrupt files and --resume without a folder are refused", "[checkpoint][errors]") {
    const std::string dir = temp_dir("ckpt-bad");
    const std::string scene = source_path("scenes/cornell-box/cornell-box.json");
    // A checkpoint from one bake, made by interrupting nothing: write one via a resumable bake
    // that we stop with SIGTERM right after its first checkpoint.
    const pid_t pid = spawn(
        {"bake", scene, "-o", dir + "/a.vdb", "--rays", "8192", "--checkpoint", dir + "/ck", "--checkpoint-interval", "0.05", "--quiet"});
    REQUIRE(wait_for_file(dir + "/ck/bake.ckpt", 20));
    kill(pid, SIGTERM);
    int st = 0;
    waitpid(pid, &st, 0);
    REQUIRE(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == 130);
    // Other settings: refused, naming the checkpoint and both settings.
    const auto other = run_cli("bake " + scene + " -o " + dir + "/a.vdb --rays 64 --checkpoint " + dir + "/ck --resume");
    CHECK(other.status == 1);
    CHECK(other.output.find("bake.ckpt") != std::string::npos);
    CHECK(other.output.find("different bake") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/a.vdb"));
    // The same settings with layers: another bake too (the checkpoint has none).
    const auto layered = run_cli("bake " + scene + " -o " + dir + "/a.vdb --rays 8192 --layers --checkpoint " + dir + "/ck --resume");
    CHECK(layered.status == 1);
    CHECK(layered.output.find("bake.ckpt: checkpoint is of a different bake (no layers in the file, layers default here") !=
          std::string::npos);
    // Corrupt: one flipped byte.
    std::string b = read_bytes(dir + "/ck/bake.ckpt");
    b[b.size() / 2] = char(b[b.size() / 2] ^ 0x5a);
    write_text(dir + "/ck/bake.ckpt", b);
    const auto bad = run_cli("bake " + scene + " -o " + dir + "/a.vdb --rays 8192 --checkpoint " + dir + "/ck --resume");
    CHECK(bad.status == 1);
    CHECK(bad.output.find("corrupt") != std::string::npos);
    // Truncated.
    write_text(dir + "/ck/bake.ckpt", b.substr(0, 40));
    const auto cut = run_cli("bake " + scene + " -o " + dir + "/a.vdb --rays 8192 --checkpoint " + dir + "/ck --resume");
    CHECK(cut.status == 1);
    CHECK(cut.output.find("bake.ckpt") != std::string::npos);
    const auto nodir = run_cli("bake " + scene + " -o " + dir + "/a.vdb --resume");
    CHECK(nodir.status == 1);
    CHECK(nodir.output.find("--checkpoint") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/a.vdb"));
}

namespace {
// Every probe's record and layers have the same bits in both volumes.
void check_same_layers(const tprobe::ProbeVolume& a, const tprobe::ProbeVolume& b) {
    REQUIRE(a.probes.size() == b.probes.size());
    REQUIRE(a.layer_names == b.layer_names);
    REQUIRE(a.layer_names.size() >= 2);
    std::size_t differ = 0;
    for (std::size_t n = 0; n < a.probes.size(); ++n) {
        const tprobe::ProbeLayer *la = a.layers_of(a.probes[n]), *lb = b.layers_of(b.probes[n]);
        REQUIRE(la != nullptr);
        REQUIRE(lb != nullptr);
        differ += std::memcmp(la, lb, sizeof(tprobe::ProbeLayer) * a.layer_names.size()) != 0;
        differ += std::memcmp(&a.probes[n].t, &b.probes[n].t, sizeof a.probes[n].t) != 0;
    }
    CHECK(differ == 0);
}
} // namespace

TEST_CASE("checkpoint: a layered bake resumed, or split into shards and merged, has one run's layers bit for bit", "[checkpoint][groups]") {
    using namespace tprobe;
    const Scene s = grouped_light_scene(); // four groups, every kind of light
    BakeOptions o;
    o.rays = 16;
    o.layers = true;
    o.tile_probes = 16;
    o = resolve_options(s, o);
    BakeStats st;
    const ProbeVolume whole = bake(s, o, st);
    const std::string dir = temp_dir("ckpt-layers");
    write_volume(whole, dir + "/whole.vdb");
    // A bake stopped with every other tile traced: its checkpoint, then the resumed bake.
    BakeOptions c = o;
    c.checkpoint_dir = dir + "/ck";
    {
        BakeStats cs;
        TiledBake half(s, c, cs);
        half.trace_shard(ShardSpec{1, 2}, cs);
        half.save_checkpoint();
    }
    BakeOptions r = c;
    r.resume = true;
    BakeStats rs;
    const ProbeVolume resumed = bake(s, r, rs);
    CHECK(rs.resumed_probes > 0);
    CHECK(rs.resumed_probes < resumed.probes.size());
    check_same_layers(whole, resumed);
    write_volume(resumed, dir + "/resumed.vdb");
    CHECK(read_bytes(dir + "/resumed.vdb") == read_bytes(dir + "/whole.vdb"));
    // 2 and 3 shards, merged in reverse order.
    for (std::uint32_t n : {2u, 3u}) {
        INFO(n << " shards");
        std::vector<std::string> parts;
        for (std::uint32_t i = 0; i < n; ++i) {
            parts.insert(parts.begin(), dir + "/part" + std::to_string(i) + "of" + std::to_string(n) + ".tpart");
            BakeStats ps;
            bake_shard(s, o, ShardSpec{i, n}, parts.front(), ps);
        }
        CHECK(read_partial_info(parts[0]).options.layers);
        BakeStats ms;
        const ProbeVolume merged = merge_partials(s, o, parts, ms);
        check_same_layers(whole, merged);
        write_volume(merged, dir + "/merged.vdb");
        CHECK(read_bytes(dir + "/merged.vdb") == read_bytes(dir + "/whole.vdb"));
    }
}

TEST_CASE("checkpoint: layered checkpoints of another bake, and damaged layer data, are refused by name", "[checkpoint][groups][errors]") {
    using namespace tprobe;
    const Scene s = grouped_light_scene();
    const std::string dir = temp_dir("ckpt-layers-bad");
    BakeOptions o;
    o.rays = 8;
    o.tile_probes = 16;
    o.checkpoint_dir = dir + "/ck";
    o = resolve_options(s, o);
    const std::string ckpt = dir + "/ck/bake.ckpt";
    auto save_half = [&](const Scene& scene, bool layers) {
        BakeOptions c = o;
        c.layers = layers;
        BakeStats cs;
        TiledBake half(scene, c, cs);
        half.trace_shard(ShardSpec{0, 2}, cs);
        half.save_checkpoint();
    };
    auto resume = [&](const Scene& scene, bool layers) {
        BakeOptions r = o;
        r.layers = layers, r.resume = true;
        BakeStats rs;
        return bake(scene, r, rs);
    };
    // An unlayered checkpoint is not resumed into a layered bake, nor the other way round.
    save_half(s, false);
    const std::string plain = read_bytes(ckpt);
    CHECK_THROWS_WITH(resume(s, true), Catch::Contains(ckpt) && Catch::Contains("different bake") &&
                                           Catch::Contains("no layers in the file, layers sun,lamp,spot,environment here"));
    save_half(s, true);
    const std::string layered = read_bytes(ckpt);
    CHECK(layered.size() > plain.size());
    CHECK_THROWS_WITH(resume(s, false),
                      Catch::Contains(ckpt) && Catch::Contains("layers sun,lamp,spot,environment in the file, no layers here"));
    // Other groups: the spot joins the lamp's.
    Scene regrouped = s;
    regrouped.lights[2].group = "lamp";
    assign_light_groups(regrouped);
    CHECK_THROWS_WITH(resume(regrouped, true), Catch::Contains(ckpt) && Catch::Contains("layers sun,lamp,environment here"));
    // Cut short (the checksum fails and the header says what is missing), and a layer value made
    // NaN under a valid checksum.
    write_text(ckpt, layered.substr(0, layered.size() - 100));
    CHECK_THROWS_WITH(resume(s, true),
                      Catch::Contains(ckpt) && Catch::Contains("truncated") && Catch::Contains("each with 4 light-group layers"));
    std::string nan = layered;
    const float q = std::nanf("");
    std::memcpy(&nan[first_record(nan) + tprobe::kProbeResultBytes + 2 * tprobe::kProbeLayerBytes + 4], &q, 4);
    reseal(nan);
    write_text(ckpt, nan);
    CHECK_THROWS_WITH(resume(s, true), Catch::Contains(ckpt) && Catch::Contains("NaN or infinite"));
    // A record size the key's layers do not make.
    std::string size = layered;
    const std::uint32_t wrong = std::uint32_t(tprobe::kProbeResultBytes + tprobe::kProbeLayerBytes);
    std::memcpy(&size[12], &wrong, 4);
    reseal(size);
    write_text(ckpt, size);
    CHECK_THROWS_WITH(resume(s, true), Catch::Contains(ckpt) && Catch::Contains("inconsistent"));
    // The file restored: the resume succeeds.
    write_text(ckpt, layered);
    CHECK_NOTHROW(resume(s, true));
}
