// Interrupted bakes: SIGKILL and SIGINT part-way, then --resume, must give the volume an
// uninterrupted bake gives, byte for byte; bad checkpoints are refused with the file's name.
#include "cli_helpers.hpp"

#include <catch2/catch.hpp>

#include <chrono>
#include <csignal>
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
