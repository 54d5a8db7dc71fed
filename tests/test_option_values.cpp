// A property test over option values: for every command, every option that takes a number (read
// from the command's own --help, so a new option is covered when it is added) and every point
// option (X,Y,Z), each hostile value (NaN, infinities, 0, negatives, 1e300, 1e-300, integers beyond
// 64 bits, fractions and hexadecimal for whole numbers) must give exit status 0 or 1: never a signal,
// never the "unexpected error" status 2. A run that exits 0 prints no non-finite number; a run
// that exits 1 leaves no output file.
#include "cli_helpers.hpp"

#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <regex>
#include <set>
#include <string>
#include <vector>

using namespace tprobe_test;
namespace fs = std::filesystem;

namespace {

// Every value is one kind of trouble; each run costs a process start (about 60 ms), so one of each.
const char* const kIntegers[] = {"nan", "-1", "0", "18446744073709551616", "99999999999", "0.5", "0x10"};
const char* const kNumbers[] = {"nan", "-inf", "inf", "-1", "0", "1e300", "1e-300", "1e"};
// Under the sanitizers (scripts/sanitize.sh sets TPROBE_SANITIZED) a process start costs about
// three times as much. Values refused while parsing all take one path (cli/options.cpp), so there
// every option gets the values its range may let through, and one option per command every value.
const char* const kIntegersSanitized[] = {"0", "-1"};
const char* const kNumbersSanitized[] = {"0", "1e-300", "1e300", "nan"};
const char* const kPointsSanitized[] = {"0,0,0", "1e300,0,0"};
bool sanitized() {
    return std::getenv("TPROBE_SANITIZED") != nullptr;
}
const char* const kPoints[] = {"nan,0,0", "inf,0,0", "1e300,0,0", "0,0,0", "1e30,1e30,1e30", "1,2"};

struct Option {
    std::string name;
    enum Kind { integer, number, point } kind = number;
};

// The options of `command` that take a number (INT, UINT, FLOAT), and its point options, from
// its --help.
std::vector<Option> numeric_options(const std::string& command) {
    const RunResult h = run_cli(command + " --help");
    REQUIRE(h.status == 0);
    std::vector<Option> out;
    std::set<std::string> seen;
    static const std::regex line(R"(^\s+(?:-[a-z],)?(--[a-z0-9-]+) (INT|UINT|FLOAT|TEXT)\b)");
    static const std::set<std::string> points{"--at", "--normal", "--look-from", "--look-at"};
    std::istringstream lines(h.output);
    for (std::string l; std::getline(lines, l);) {
        std::smatch m;
        if (!std::regex_search(l, m, line)) continue;
        const std::string name = m[1].str(), type = m[2].str();
        const Option::Kind kind = points.count(name) ? Option::point : type == "FLOAT" ? Option::number : Option::integer;
        if ((type == "TEXT" && kind != Option::point) || !seen.insert(name).second) continue;
        out.push_back({name, kind});
    }
    return out;
}

bool prints_non_finite(const std::string& text) {
    static const std::regex rx(R"((^|[^A-Za-z])-?(nan|inf)([^A-Za-z]|$))", std::regex::icase);
    return std::regex_search(text, rx);
}

// Runs `base` with every hostile value of every numeric option of `command`; `outputs` are the
// files `base` writes (removed after each run that made them).
void check_command(const std::string& command, const std::string& base, const std::vector<std::string>& outputs) {
    const std::vector<Option> options = numeric_options(command);
    REQUIRE(!options.empty());
    int runs = 0;
    for (const Option& o : options) {
        std::vector<std::string> values;
        const bool all = !sanitized() || &o == &options.front();
        if (o.kind == Option::point)
            all ? values.assign(std::begin(kPoints), std::end(kPoints))
                : values.assign(std::begin(kPointsSanitized), std::end(kPointsSanitized));
        else if (o.kind == Option::number)
            all ? values.assign(std::begin(kNumbers), std::end(kNumbers))
                : values.assign(std::begin(kNumbersSanitized), std::end(kNumbersSanitized));
        else
            all ? values.assign(std::begin(kIntegers), std::end(kIntegers))
                : values.assign(std::begin(kIntegersSanitized), std::end(kIntegersSanitized));
        for (const std::string& v : values) {
            const std::string args = base + " " + o.name + " " + v;
            const RunResult r = run_cli(args);
            ++runs;
            INFO(args << "\n" << r.output);
            CHECK((r.status == 0 || r.status == 1));
            if (r.status == 0) CHECK_FALSE(prints_non_finite(r.output));
            for (const std::string& f : outputs) {
                if (r.status != 0) CHECK_FALSE(fs::exists(f));
                std::error_code ec;
                fs::remove_all(f, ec);
            }
        }
    }
    CHECK(runs > 0);
}

// A quad under a point light, its volume, its runtime file, a one-shard partial and a small map.
struct Inputs {
    std::string dir, scene, vdb, nvdb, part, map;
    Inputs() : dir(temp_dir("option-values")) {
        scene = dir + "/tiny.json", vdb = dir + "/tiny.vdb", nvdb = dir + "/tiny.nvdb", part = dir + "/tiny.tpart", map = dir + "/sky.hdr";
        write_text(scene,
                   R"({"objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1]}], "probes": {"spacing": 0.5},
                   "lights": [{"type": "point", "position": [0.5, 1, 0.5], "intensity": 2}], "bake": {"rays": 8, "bounces": 2}})");
        REQUIRE(run_cli("bake " + scene + " -o " + vdb + " --quiet").status == 0);
        REQUIRE(run_cli("export " + vdb + " -o " + nvdb + " --quiet").status == 0);
        REQUIRE(run_cli("bake " + scene + " -o " + part + " --shard 0/1 --quiet").status == 0);
        std::string hdr = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 8 +X 16\n";
        for (int i = 0; i < 16 * 8; ++i)
            hdr += std::string(i % 7 ? "\x40\x50\x60\x81" : "\xc0\xc0\xc0\x84", 4);
        write_text(map, hdr);
    }
    std::string out(const std::string& name) const { return dir + "/" + name; }
};

const Inputs& inputs() {
    static const Inputs in;
    return in;
}

} // namespace

TEST_CASE("option values: bake", "[options][slow]") {
    const Inputs& in = inputs();
    check_command("bake", "bake " + in.scene + " -o " + in.out("b.vdb") + " --rays 4 --denoise --quiet", {in.out("b.vdb")});
}

TEST_CASE("option values: denoise and merge", "[options][slow]") {
    const Inputs& in = inputs();
    check_command("denoise", "denoise " + in.vdb + " -o " + in.out("d.vdb") + " --quiet", {in.out("d.vdb")});
    check_command("merge", "merge " + in.part + " -o " + in.out("m.vdb") + " --denoise --quiet", {in.out("m.vdb")});
}

TEST_CASE("option values: export, info and query", "[options]") {
    const Inputs& in = inputs();
    check_command("export", "export " + in.vdb + " -o " + in.out("e.nvdb") + " --atlas " + in.out("e.tpatlas") + " --quiet",
                  {in.out("e.nvdb"), in.out("e.tpatlas")});
    check_command("query", "query " + in.vdb + " --at 0.5,0.3,0.5", {});
    // The global option, before any command.
    for (const char* v : kIntegers) {
        const RunResult r = run_cli(std::string("--threads ") + v + " info " + in.vdb);
        INFO(v << "\n" << r.output);
        CHECK((r.status == 0 || r.status == 1));
        if (r.status == 0) CHECK_FALSE(prints_non_finite(r.output));
    }
}

TEST_CASE("option values: render", "[options][slow]") {
    const Inputs& in = inputs();
    check_command("render",
                  "render " + in.scene + " --volume " + in.nvdb + " --look-from 0.5,2,0.5 --look-at 0.5,0,0.5 -o " + in.out("r.exr") +
                      " --width 4 --height 4 --spp 1 --diff --quiet",
                  {in.out("r.exr"), in.out("r.png"), in.out("r-reference.exr"), in.out("r-reference.png"), in.out("r-diff.png")});
}

TEST_CASE("option values: compare, compare-env, reference and sweep", "[options][slow]") {
    const Inputs& in = inputs();
    check_command("compare", "compare " + in.scene + " --volume " + in.vdb + " --points 2 --normals 1 --ref-samples 8 --format csv", {});
    check_command("compare-env", "compare-env " + in.map + " --normals 4 --format csv", {});
    check_command("reference", "reference " + in.scene + " --at 0.5,0.3,0.5 --samples 64", {});
    check_command("sweep",
                  "sweep " + in.scene + " --rays 4 --denoise off --points 2 --normals 1 --ref-samples 8 --quiet -o " + in.out("sw"),
                  {in.out("sw")});
}
