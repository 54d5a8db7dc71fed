// Split bakes: shards merged, and MPI ranks (tprobe-mpi), must give the volume the single-process
// bake gives, byte for byte, light-group layers (--layers) included; a rank killed mid-bake leaves
// a checkpoint the rerun resumes from; partials that do not belong together are refused by name.
// The MPI cases need tprobe-mpi and mpiexec (built when CMake finds MPI): without them they skip
// visibly, and with TPROBE_REQUIRE_MPI=1 in the environment (the README's test command) they fail
// instead.
#include "cli_helpers.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <string>
#include <vector>

using namespace tprobe_test;

namespace {

const std::string kCornell = source_path("scenes/cornell-box/cornell-box.json");
const std::string kTwoRooms = source_path("scenes/two-rooms/two-rooms.json");
// Two light groups (the sun and the sky), and lighting-driven refinement at 16 rays.
const std::string kCourtyard = source_path("scenes/sky-courtyard/sky-courtyard.json");

bool same_bytes(const std::string& a, const std::string& b) {
    const std::string x = read_bytes(a), y = read_bytes(b);
    return !x.empty() && x == y;
}

// Bakes `scene` as `shards` shards (tiles of 64 probes) and merges them in reverse order.
RunResult shard_and_merge(const std::string& dir, const std::string& scene, const std::string& settings, int shards, const std::string& out,
                          const std::string& merge_extra = "") {
    std::string parts;
    for (int s = 0; s < shards; ++s) {
        const std::string part = dir + "/part" + std::to_string(s) + "of" + std::to_string(shards) + ".tpart";
        const RunResult r = run_cli("bake " + scene + " -o " + part + " " + settings + " --tile-probes 64 --shard " + std::to_string(s) +
                                    "/" + std::to_string(shards) + " --quiet");
        if (r.status != 0) return r;
        parts = part + " " + parts;
    }
    return run_cli("merge " + parts + "-o " + out + " --quiet" + merge_extra);
}

} // namespace

TEST_CASE("shards merged give the single-process volume byte for byte (2 and 3 shards, refined levels, denoised)", "[cluster][shard]") {
    const std::string dir = temp_dir("shards");
    for (const std::string& scene : {kCornell, kTwoRooms}) {
        INFO(scene);
        const std::string settings = "--rays 16";
        const std::string whole = dir + "/whole.vdb";
        REQUIRE(run_cli("bake " + scene + " -o " + whole + " " + settings + " --quiet").status == 0);
        for (int shards : {2, 3}) {
            INFO(shards << " shards");
            const std::string merged = dir + "/merged" + std::to_string(shards) + ".vdb";
            const RunResult r = shard_and_merge(dir, scene, settings, shards, merged);
            INFO(r.output);
            REQUIRE(r.status == 0);
            CHECK(same_bytes(whole, merged));
        }
    }
    // The Cornell box refines its levels (probes.refine): the merge refines, traces the new
    // probes and updates their neighbours' visibility exactly as the single process does.
    const RunResult refined = run_cli("bake " + kCornell + " -o " + dir + "/r.vdb --rays 16");
    REQUIRE(refined.status == 0);
    CHECK(refined.output.find("refined ") != std::string::npos);
    // Denoising after the merge is the single-process bake's denoising.
    REQUIRE(run_cli("bake " + kTwoRooms + " -o " + dir + "/dn.vdb --rays 16 --denoise --quiet").status == 0);
    const RunResult r = shard_and_merge(dir, kTwoRooms, "--rays 16", 2, dir + "/dn-merged.vdb", " --denoise");
    INFO(r.output);
    REQUIRE(r.status == 0);
    CHECK(same_bytes(dir + "/dn.vdb", dir + "/dn-merged.vdb"));
    // A shard's partial holds only its own tiles.
    CHECK(std::filesystem::file_size(dir + "/part0of3.tpart") < std::filesystem::file_size(dir + "/part0of2.tpart"));
}

TEST_CASE("layered shards merged give the single-process layered volume byte for byte (2 and 3 shards, refined levels, sky visibility)",
          "[cluster][shard][groups]") {
    const std::string dir = temp_dir("shards-layers");
    const std::string whole = dir + "/whole.vdb";
    // With the sky visibility too: traced after refinement, from the final positions.
    const RunResult w = run_cli("bake " + kCourtyard + " -o " + whole + " --rays 16 --layers --sky-visibility");
    INFO(w.output);
    REQUIRE(w.status == 0);
    CHECK(w.output.find("layers     2: sun (") != std::string::npos);
    CHECK(w.output.find("sky        visibility of 512 cells") != std::string::npos);
    CHECK(w.output.find("refined ") != std::string::npos); // the merge traces refined probes' layers too
    for (int shards : {2, 3}) {
        INFO(shards << " shards");
        const std::string merged = dir + "/merged" + std::to_string(shards) + ".vdb";
        const RunResult r = shard_and_merge(dir, kCourtyard, "--rays 16 --layers --sky-visibility --threads 1", shards, merged);
        INFO(r.output);
        REQUIRE(r.status == 0);
        CHECK(same_bytes(whole, merged));
    }
    // The layers are in the partials: a shard's is larger than without them.
    REQUIRE(run_cli("bake " + kCourtyard + " -o " + dir + "/plain.tpart --rays 16 --tile-probes 64 --shard 0/2 --quiet").status == 0);
    CHECK(std::filesystem::file_size(dir + "/part0of2.tpart") > std::filesystem::file_size(dir + "/plain.tpart"));
}

TEST_CASE("merge refuses a layered partial cut short, or mixed with an unlayered one, naming the file",
          "[cluster][shard][bad-input][groups]") {
    const std::string dir = temp_dir("shards-layers-bad");
    auto part = [&](const std::string& name, const std::string& shard, const std::string& extra) {
        const std::string path = dir + "/" + name;
        const RunResult r =
            run_cli("bake " + kCourtyard + " -o " + path + " --rays 8 --tile-probes 64 --shard " + shard + " --quiet" + extra);
        INFO(r.output);
        REQUIRE(r.status == 0);
        return path;
    };
    const std::string a = part("a.tpart", "0/2", " --layers"), b = part("b.tpart", "1/2", " --layers"),
                      plain = part("plain.tpart", "1/2", "");
    auto merge = [&](const std::string& parts) { return run_cli("merge " + parts + " -o " + dir + "/out.vdb"); };
    RunResult r = merge(a + " " + plain);
    INFO(r.output);
    CHECK(r.status == 1);
    CHECK(r.output.find(plain + ": partial of a different bake than " + a + " (no layers in " + plain + ", layers sun,environment in " +
                        a) != std::string::npos);
    // Cut short: the file named, and what its header promised.
    const std::string bytes = read_bytes(b);
    write_text(dir + "/cut.tpart", bytes.substr(0, bytes.size() - 1000));
    r = merge(a + " " + dir + "/cut.tpart");
    INFO(r.output);
    CHECK(r.status == 1);
    CHECK(r.output.find(dir + "/cut.tpart: partial bake is truncated: " + std::to_string(bytes.size() - 1000) +
                        " bytes where its header promises " + std::to_string(bytes.size())) != std::string::npos);
    CHECK(r.output.find("each with 2 light-group layers") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/out.vdb"));
    // Whole, they merge.
    r = merge(b + " " + a);
    INFO(r.output);
    CHECK(r.status == 0);
}

TEST_CASE("merge refuses partials that do not make one bake, naming the file", "[cluster][shard][bad-input]") {
    const std::string dir = temp_dir("shards-bad");
    auto part = [&](const std::string& name, const std::string& shard, const std::string& rays = "8", const std::string& tiles = "64") {
        const std::string path = dir + "/" + name;
        const RunResult r =
            run_cli("bake " + kCornell + " -o " + path + " --rays " + rays + " --tile-probes " + tiles + " --shard " + shard + " --quiet");
        INFO(r.output);
        REQUIRE(r.status == 0);
        return path;
    };
    const std::string a = part("a.tpart", "0/2"), b = part("b.tpart", "1/2");
    const std::string other_rays = part("rays.tpart", "1/2", "9");
    const std::string other_tiles = part("tiles.tpart", "1/2", "8", "32");
    const std::string third = part("third.tpart", "2/3");
    auto merge = [&](const std::string& parts) { return run_cli("merge " + parts + " -o " + dir + "/out.vdb"); };
    struct Case {
        std::string parts, must_say, names;
    };
    const std::vector<Case> cases{
        {a + " " + other_rays, "different bake", other_rays},   // other settings
        {a + " " + other_tiles, "different bake", other_tiles}, // other tiles
        {a, "shard 1 of 2 is missing", "--shard 1/2"},          // missing
        {a + " " + a, "given twice", a},                        // duplicate
        {a + " " + b + " " + a, "given twice", a},              // duplicate among complete
        {a + " " + third, "shard of 2", third},                 // another split
    };
    for (const Case& c : cases) {
        const RunResult r = merge(c.parts);
        INFO(c.parts << "\n" << r.output);
        CHECK(r.status == 1);
        CHECK(r.output.find(c.must_say) != std::string::npos);
        CHECK(r.output.find(c.names) != std::string::npos);
        CHECK_FALSE(std::filesystem::exists(dir + "/out.vdb"));
    }
    // Not a partial at all, a damaged one, and a scene edited since the shards were baked.
    write_text(dir + "/junk.tpart", std::string(100, 'x'));
    RunResult r = merge(dir + "/junk.tpart " + b);
    CHECK(r.status == 1);
    CHECK(r.output.find("junk.tpart: not a tprobe partial bake") != std::string::npos);
    std::string bytes = read_bytes(b);
    bytes[bytes.size() / 2] ^= 0x40;
    write_text(dir + "/damaged.tpart", bytes);
    r = merge(a + " " + dir + "/damaged.tpart");
    CHECK(r.status == 1);
    CHECK(r.output.find("damaged.tpart: partial bake is corrupt") != std::string::npos);
    write_text(dir + "/edited.json", read_bytes(kCornell) + "\n ");
    std::string scene_text = read_bytes(kCornell);
    scene_text.replace(scene_text.find("\"rays\""), 6, "\"rays\" ");
    write_text(dir + "/edited.json", scene_text);
    r = run_cli("merge " + a + " " + b + " --scene " + dir + "/edited.json -o " + dir + "/out.vdb");
    CHECK(r.status == 1);
    CHECK(r.output.find("another bake than this scene") != std::string::npos);
    // Bad --shard values.
    for (const char* s : {"2/2", "1/0", "x", "1/2/3", "-1/2"}) {
        r = run_cli("bake " + kCornell + " -o " + dir + "/s.tpart --rays 8 --shard " + s);
        INFO(s << ": " << r.output);
        CHECK(r.status != 0);
        CHECK(r.output.find("--shard") != std::string::npos);
    }
    CHECK_FALSE(std::filesystem::exists(dir + "/out.vdb"));
}

#ifdef TPROBE_MPI_CLI
namespace {
// mpiexec -np N tprobe-mpi args, oversubscribed (CI has 2 cores), as root where CI runs so.
RunResult run_mpi(int ranks, const std::string& args, const std::string& env = "") {
    const std::string cmd = env + " OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1 " +
                            std::string(TPROBE_MPIEXEC) + " -np " + std::to_string(ranks) + " " + TPROBE_MPI_CLI + " " + args + " 2>&1";
    RunResult r;
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    for (size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;)
        r.output.append(buf, n);
    const int st = pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return r;
}
} // namespace

TEST_CASE("mpiexec -np 1, 2 and 3: tprobe-mpi writes the single-process volume byte for byte", "[cluster][mpi]") {
    const std::string dir = temp_dir("mpi");
    const std::string whole = dir + "/whole.vdb";
    REQUIRE(run_cli("bake " + kCornell + " -o " + whole + " --rays 16 --quiet").status == 0);
    for (int ranks : {1, 2, 3}) {
        INFO(ranks << " ranks");
        const std::string out = dir + "/mpi" + std::to_string(ranks) + ".vdb";
        const RunResult r = run_mpi(ranks, "bake " + kCornell + " -o " + out + " --rays 16 --tile-probes 64");
        INFO(r.output);
        REQUIRE(r.status == 0);
        CHECK(r.output.find("ranks      " + std::to_string(ranks)) != std::string::npos);
        CHECK(same_bytes(whole, out));
    }
}

TEST_CASE("mpiexec -np 1, 2 and 3: tprobe-mpi --layers writes the single-process layered volume byte for byte", "[cluster][mpi][groups]") {
    const std::string dir = temp_dir("mpi-layers");
    const std::string whole = dir + "/whole.vdb";
    const RunResult w = run_cli("bake " + kCourtyard + " -o " + whole + " --rays 16 --layers --sky-visibility");
    INFO(w.output);
    REQUIRE(w.status == 0);
    CHECK(w.output.find("refined ") != std::string::npos); // refinement batches carry layers between ranks too
    for (int ranks : {1, 2, 3}) {
        INFO(ranks << " ranks");
        const std::string out = dir + "/mpi" + std::to_string(ranks) + ".vdb";
        // With a checkpoint folder: rank 0's checkpoints hold the gathered tiles' layers.
        const RunResult r = run_mpi(ranks, "bake " + kCourtyard + " -o " + out +
                                               " --rays 16 --layers --sky-visibility --tile-probes 64 --threads 1 --checkpoint " + dir +
                                               "/ck --checkpoint-interval 0.05");
        INFO(r.output);
        REQUIRE(r.status == 0);
        CHECK(r.output.find("layers     2: sun (") != std::string::npos);
        CHECK(same_bytes(whole, out));
    }
}

TEST_CASE("a rank killed mid-bake: the rerun with --resume continues from rank 0's checkpoint, byte for byte",
          "[cluster][mpi][checkpoint]") {
    const std::string dir = temp_dir("mpi-kill");
    const std::string whole = dir + "/whole.vdb", out = dir + "/out.vdb", ckpt = dir + "/ckpt";
    const std::string args =
        "bake " + kTwoRooms + " -o " + out + " --rays 1024 --tile-probes 32 --checkpoint " + ckpt + " --checkpoint-interval 0.05";
    REQUIRE(run_cli("bake " + kTwoRooms + " -o " + whole + " --rays 1024 --quiet").status == 0);
    for (const char* victim : {"1:0.5", "0:0.5"}) { // a worker rank, then the coordinating rank, half a second in
        INFO("rank:seconds " << victim);
        std::filesystem::remove_all(ckpt);
        std::filesystem::remove(out);
        const RunResult killed = run_mpi(2, args, std::string("TPROBE_MPI_TEST_EXIT=") + victim);
        INFO(killed.output);
        CHECK(killed.status != 0);
        CHECK_FALSE(std::filesystem::exists(out));
        REQUIRE(std::filesystem::exists(ckpt + "/bake.ckpt"));
        const RunResult resumed = run_mpi(2, args + " --resume");
        INFO(resumed.output);
        REQUIRE(resumed.status == 0);
        CHECK(resumed.output.find("resumed ") != std::string::npos);
        CHECK(same_bytes(whole, out));
        CHECK_FALSE(std::filesystem::exists(ckpt + "/bake.ckpt")); // spent once the volume is written
    }
}
#else
TEST_CASE("mpiexec -np 2: tprobe-mpi (not built: MPI was not found)", "[cluster][mpi]") {
    const char* e = std::getenv("TPROBE_REQUIRE_MPI");
    if (e && std::string(e) == "1")
        FAIL("TPROBE_REQUIRE_MPI=1 but CMake found no MPI, so tprobe-mpi was not built (scripts/setup.sh installs OpenMPI)");
    WARN("SKIPPED: CMake found no MPI, so tprobe-mpi was not built and the MPI tests cannot run");
    SUCCEED();
}
#endif
