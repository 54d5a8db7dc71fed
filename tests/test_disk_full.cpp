// A full disk must never pass for success. Every kind of output (.vdb, .nvdb, checkpoint, EXR and
// PNG renders, sweep CSV/SVG) is written under a file-size limit (RLIMIT_FSIZE with SIGXFSZ
// ignored, so writes fail with EFBIG as they fail with ENOSPC on a full disk): the command must exit
// 1 naming the file and the reason, leave no temporary file, and leave a previous file at the final
// name byte-identical. As root, a 300 KB tmpfs gives the real ENOSPC path too.
#include "cli_helpers.hpp"

#include "bake/checkpoint.hpp"
#include "eval/chart.hpp"
#include <tprobe/error.hpp>
#include <tprobe/export.hpp>
#include <tprobe/image.hpp>
#include <tprobe/volume_io.hpp>

#include "bake_helpers.hpp"

#include <catch2/catch.hpp>

#include <csignal>
#include <filesystem>
#include <functional>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

using namespace tprobe_test;
namespace fs = std::filesystem;

namespace {

// Runs `tprobe args` (through sh, like run_cli) with a file-size limit of `bytes`.
RunResult run_cli_with_file_limit(const std::string& args, rlim_t bytes) {
    const std::string cmd = std::string(TPROBE_CLI) + " " + args;
    int fds[2];
    RunResult r;
    if (pipe(fds) != 0) return r;
    const pid_t pid = fork();
    if (pid == 0) {
        dup2(fds[1], 1);
        dup2(fds[1], 2);
        close(fds[0]);
        close(fds[1]);
        signal(SIGXFSZ, SIG_IGN); // ignored signals stay ignored across exec
        const rlimit lim{bytes, bytes};
        setrlimit(RLIMIT_FSIZE, &lim);
        execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
        _exit(127);
    }
    close(fds[1]);
    char buf[4096];
    ssize_t n;
    while ((n = read(fds[0], buf, sizeof buf)) > 0)
        r.output.append(buf, size_t(n));
    close(fds[0]);
    int st = 0;
    waitpid(pid, &st, 0);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return r;
}

// In this process: a file-size limit for one scope, SIGXFSZ ignored meanwhile.
struct FileSizeLimit {
    rlimit old{};
    void (*old_handler)(int);
    explicit FileSizeLimit(rlim_t bytes) {
        getrlimit(RLIMIT_FSIZE, &old);
        old_handler = signal(SIGXFSZ, SIG_IGN);
        const rlimit lim{bytes, old.rlim_max};
        setrlimit(RLIMIT_FSIZE, &lim);
    }
    ~FileSizeLimit() {
        setrlimit(RLIMIT_FSIZE, &old);
        signal(SIGXFSZ, old_handler);
    }
};

std::vector<std::string> files_in(const std::string& dir) {
    std::vector<std::string> names;
    for (const auto& e : fs::recursive_directory_iterator(dir))
        names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

// The previous file must survive the failed write byte for byte, and nothing else may appear.
void check_failed_write_left_no_trace(const std::string& dir, const std::string& path, const std::string& previous,
                                      const std::vector<std::string>& files_before) {
    CHECK(read_bytes(path) == previous);
    CHECK(files_in(dir) == files_before);
}

const std::string kCornell = source_path("scenes/cornell-box/cornell-box.json");
const std::string kPrevious = "a previous, good file that must survive\n";

} // namespace

TEST_CASE("disk full: every library writer throws naming the file and the reason, and leaves the old file", "[io][diskfull]") {
    const std::string dir = temp_dir("diskfull-lib");
    const tprobe::ProbeVolume vol = bake_shipped("scenes/cornell-box/cornell-box.json", 8);
    tprobe::Image img;
    img.width = 128, img.height = 128;
    img.pixels.assign(128 * 128, tprobe::Vec3f{0.25f, 0.5f, 1.0f});
    std::uint32_t h = 1; // noise, so that neither encoder compresses it below the limit
    for (auto& px : img.pixels)
        for (int c = 0; c < 3; ++c)
            px[c] = float((h = h * 1664525u + 1013904223u) >> 8) * 0x1p-24f;
    std::vector<std::uint8_t> done(vol.probes.size(), 1);
    const std::vector<std::pair<std::string, std::function<void(const std::string&)>>> writers{
        {"v.vdb", [&](const std::string& p) { tprobe::write_volume(vol, p); }},
        {"v.nvdb",
         [&](const std::string& p) {
             tprobe::ExportStats xs;
             tprobe::export_nanovdb(vol, p, tprobe::ExportOptions{}, xs);
         }},
        {"ckpt", [&](const std::string& p) { tprobe::write_checkpoint(p, "key", vol, [&](std::size_t i) { return done[i] != 0; }); }},
        {"i.exr", [&](const std::string& p) { tprobe::save_image(img, p); }},
        {"i.png", [&](const std::string& p) { tprobe::save_image(img, p); }},
        {"t.csv", [&](const std::string& p) { tprobe::write_text_file(p, std::string(100000, 'x')); }},
    };
    for (const auto& w : writers) {
        INFO(w.first);
        const bool is_ckpt = w.first == "ckpt";
        const std::string target = dir + "/" + w.first;
        const std::string path = is_ckpt ? tprobe::checkpoint_path(target) : target;
        fs::create_directories(fs::path(path).parent_path());
        write_text(path, kPrevious);
        const auto before = files_in(dir);
        std::string message;
        {
            FileSizeLimit limit(1024);
            try {
                w.second(target);
            } catch (const tprobe::Error& e) {
                message = e.what();
            }
        }
        CHECK(message.find(path) != std::string::npos);
        CHECK(message.find("File too large") != std::string::npos);
        check_failed_write_left_no_trace(dir, path, kPrevious, before);
        // Without the limit the same writer succeeds and replaces the file.
        w.second(target);
        CHECK(read_bytes(path) != kPrevious);
    }
    // What write_volume renames into place reads back.
    CHECK(tprobe::read_volume(dir + "/v.vdb").probes.size() == vol.probes.size());
    fs::remove_all(dir);
}

TEST_CASE("disk full: bake, denoise, export, render and sweep exit 1 naming the file, and the old file survives", "[cli][diskfull]") {
    const std::string dir = temp_dir("diskfull-cli");
    // Good inputs first, without a limit.
    REQUIRE(run_cli("bake " + kCornell + " -o " + dir + "/in.vdb --rays 8 --quiet").status == 0);
    REQUIRE(run_cli("export " + dir + "/in.vdb -o " + dir + "/in.nvdb --quiet").status == 0);
    struct Case {
        std::string args, path;
    };
    const std::vector<Case> cases{
        {"bake " + kCornell + " -o " + dir + "/out.vdb --rays 8 --quiet", dir + "/out.vdb"},
        {"denoise " + dir + "/in.vdb -o " + dir + "/out.vdb --quiet", dir + "/out.vdb"},
        {"export " + dir + "/in.vdb -o " + dir + "/out.nvdb --quiet", dir + "/out.nvdb"},
        {"render " + kCornell + " --volume " + dir + "/in.nvdb --camera front --width 48 --height 48 -o " + dir + "/img.exr --quiet",
         dir + "/img.exr"},
        {"render " + kCornell + " --camera front --width 48 --height 48 --spp 2 -o " + dir + "/ref.exr --quiet", dir + "/ref.exr"},
        {"sweep " + kCornell + " --rays 8 --denoise off --points 2 --normals 1 --ref-samples 16 -o " + dir + "/sw --quiet",
         dir + "/sw/sweep.csv"},
    };
    fs::create_directories(dir + "/sw");
    for (const Case& c : cases) {
        INFO(c.args);
        write_text(c.path, kPrevious);
        const auto before = files_in(dir);
        const RunResult r = run_cli_with_file_limit(c.args, 512);
        INFO(r.output);
        CHECK(r.status == 1);
        CHECK(r.output.find(c.path) != std::string::npos);
        CHECK(r.output.find("File too large") != std::string::npos);
        check_failed_write_left_no_trace(dir, c.path, kPrevious, before);
    }
    fs::remove_all(dir);
}

TEST_CASE("disk full: a checkpoint that cannot be written stops the bake and keeps the previous checkpoint", "[checkpoint][diskfull]") {
    const std::string dir = temp_dir("diskfull-ckpt");
    const std::string ckpt = dir + "/ck", path = tprobe::checkpoint_path(ckpt);
    fs::create_directories(ckpt);
    write_text(path, kPrevious);
    const auto before = files_in(dir);
    // A bake long enough for periodic checkpoints; each is far above the 4 KB limit.
    const RunResult r = run_cli_with_file_limit("bake " + source_path("scenes/sky-courtyard/sky-courtyard.json") + " -o " + dir +
                                                    "/out.vdb --rays 4096 --checkpoint " + ckpt + " --checkpoint-interval 0.05 --quiet",
                                                4096);
    INFO(r.output);
    CHECK(r.status == 1);
    CHECK(r.output.find(path) != std::string::npos);
    CHECK(r.output.find("File too large") != std::string::npos);
    CHECK(r.output.find("the bake stopped") != std::string::npos);
    CHECK(r.output.find("--resume") != std::string::npos);
    check_failed_write_left_no_trace(dir, path, kPrevious, before);
    fs::remove_all(dir);
}

TEST_CASE("disk full: a real full file system (300 KB tmpfs) gives 'No space left on device'", "[cli][diskfull]") {
    const std::string dir = temp_dir("diskfull-tmpfs");
    const std::string mnt = dir + "/mnt";
    fs::create_directories(mnt);
    if (geteuid() != 0 || std::system(("mount -t tmpfs -o size=300k tmpfs " + mnt + " 2>/dev/null").c_str()) != 0) {
        WARN("SKIPPED: mounting a tmpfs needs root (and mount rights); the RLIMIT_FSIZE cases cover the writers");
        fs::remove_all(dir);
        return;
    }
    struct Unmount { // also removes the folder, once the file system is gone from it
        std::string m, d;
        ~Unmount() {
            if (std::system(("umount " + m).c_str()) == 0) fs::remove_all(d);
        }
    } unmount{mnt, dir};
    write_text(mnt + "/cb.vdb", kPrevious);
    const RunResult r = run_cli("bake " + kCornell + " -o " + mnt + "/cb.vdb --rays 8 --quiet");
    INFO(r.output);
    CHECK(r.status == 1);
    CHECK(r.output.find(mnt + "/cb.vdb") != std::string::npos);
    CHECK(r.output.find("No space left on device") != std::string::npos);
    CHECK(read_bytes(mnt + "/cb.vdb") == kPrevious);
    CHECK(files_in(mnt) == std::vector<std::string>{"cb.vdb"});
}

TEST_CASE("output: a final name of 250 characters is written (the temporary's suffix does not overflow NAME_MAX)", "[io]") {
    const std::string dir = temp_dir("long-name");
    const std::string path = dir + "/" + std::string(246, 'n') + ".csv"; // 250 characters
    tprobe::write_text_file(path, "a,b\n1,2\n");
    CHECK(read_bytes(path) == "a,b\n1,2\n");
    CHECK(files_in(dir).size() == 1);
    fs::remove_all(dir);
}
