// Test helpers: run the tprobe CLI, capture its output and exit status; temporary folders.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace tprobe_test {

struct RunResult {
    int status = -1;
    std::string output; // stdout and stderr together
};

// Runs a shell command and returns its exit status and everything it printed (stdout; add 2>&1
// for stderr too).
inline RunResult run_command(const std::string& cmd) {
    RunResult r;
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0)
        r.output.append(buf, n);
    const int st = pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return r;
}

inline RunResult run_cli(const std::string& args) {
    return run_command(std::string(TPROBE_CLI) + " " + args + " 2>&1");
}

// The folders temp_dir made in this process, removed when it exits (ctest runs each case in a
// process of its own) unless TPROBE_KEEP_TEMP is set, to look at a failing case's files.
class TempDirRegistry {
  public:
    void add(const std::filesystem::path& dir) { dirs_.push_back(dir); }
    ~TempDirRegistry() {
        if (std::getenv("TPROBE_KEEP_TEMP")) return;
        std::error_code ignored; // a folder a case removed itself is not an error
        for (const auto& d : dirs_)
            std::filesystem::remove_all(d, ignored);
    }

  private:
    std::vector<std::filesystem::path> dirs_;
};

inline TempDirRegistry& temp_dir_registry() {
    static TempDirRegistry registry;
    return registry;
}

inline std::string temp_dir(const std::string& name) {
    const auto d = std::filesystem::temp_directory_path() / ("tprobe-test-" + name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    temp_dir_registry().add(d);
    return d.string();
}

inline void write_text(const std::string& path, const std::string& text) {
    std::ofstream f(path, std::ios::binary);
    f << text;
}

inline std::string read_bytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

inline std::string source_path(const std::string& rel) {
    return std::string(TPROBE_SOURCE_DIR) + "/" + rel;
}

// A folder holding PNanoVDB.h for glslang's HLSL front end: NanoVDB's own without the 64-bit
// PNANOVDB_MAGIC_NUMBER macro, whose literal that preprocessor refuses (runtime.hlsl's contract);
// that one line changes, nothing else.
inline std::string hlsl_pnanovdb_dir(const std::string& work) {
    const std::string dir = work + "/pnanovdb-hlsl";
    std::filesystem::create_directories(dir);
    std::string text = read_bytes("/usr/include/nanovdb/PNanoVDB.h");
    const std::size_t at = text.find("#define PNANOVDB_MAGIC_NUMBER ");
    if (at != std::string::npos)
        text.replace(at, text.find('\n', at) - at, "// PNANOVDB_MAGIC_NUMBER left out for glslang's HLSL preprocessor");
    write_text(dir + "/PNanoVDB.h", text);
    return dir;
}

// Splits CSV text into its header line and the data lines after it.
inline std::vector<std::string> csv_rows(const std::string& text, std::string& header) {
    std::istringstream lines(text);
    std::getline(lines, header);
    std::vector<std::string> rows;
    for (std::string line; std::getline(lines, line);)
        rows.push_back(line);
    return rows;
}
// A printed figure that is NaN or infinite shows up as "nan" or "inf".
inline bool all_finite(const std::string& line) {
    return line.find("nan") == std::string::npos && line.find("inf") == std::string::npos;
}

} // namespace tprobe_test
