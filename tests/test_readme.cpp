// Every code block of the README compiles as written: C++ blocks with the C++ compiler, C blocks
// as C99, GLSL blocks with glslangValidator, HLSL blocks with its HLSL front end. A block is pasted into a file with only what its
// prose assumes around it: its #include / #define / #extension / layout lines and declarations
// at file scope, its statements in a function, and the names the text takes as given (a position,
// a normal, the loaded bytes, a pixel list) declared before them.
#include "cli_helpers.hpp"

#include <catch2/catch.hpp>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Block {
    std::string language, text;
    int line = 0; // of the opening fence in README.md
};

std::vector<Block> readme_blocks() {
    std::ifstream f(tprobe_test::source_path("README.md"));
    std::vector<Block> out;
    std::string s;
    int n = 0;
    Block* open = nullptr;
    while (std::getline(f, s)) {
        ++n;
        if (s.rfind("```", 0) == 0) {
            if (open) {
                open = nullptr;
            } else {
                out.push_back({s.substr(3), "", n});
                open = &out.back();
            }
        } else if (open) {
            open->text += s + "\n";
        }
    }
    return out;
}

// Preprocessor lines and comments go to file scope, and in GLSL also layout declarations and
// declarations without a call; from the first other line on, the block is a function body.
void split_block(const std::string& text, bool glsl, std::string& head, std::string& body) {
    std::istringstream in(text);
    std::string s;
    bool in_body = false;
    while (std::getline(in, s)) {
        const std::size_t first = s.find_first_not_of(' ');
        const std::string t = first == std::string::npos ? "" : s.substr(first);
        const bool file_scope = t.empty() || t[0] == '#' || t.rfind("//", 0) == 0 || t.rfind("/*", 0) == 0 ||
                                (glsl && (t.rfind("layout", 0) == 0 ||
                                          (t.find('(') == std::string::npos && t.find('=') == std::string::npos && t.back() == ';')));
        if (!in_body && !file_scope) in_body = true;
        (in_body ? body : head) += s + "\n";
    }
}

int compile(const std::string& cmd) {
    return std::system((cmd + " >/dev/null 2>&1").c_str());
}

} // namespace

TEST_CASE("readme: every C++, C, GLSL and HLSL block compiles as written", "[readme]") {
    const std::vector<Block> blocks = readme_blocks();
    const std::string dir = tprobe_test::temp_dir("readme"), inc = " -I" + tprobe_test::source_path("include");
    const bool have_glslang = std::system("command -v glslangValidator >/dev/null 2>&1") == 0;
    if (!have_glslang) {
        if (std::getenv("TPROBE_REQUIRE_VULKAN")) FAIL("glslangValidator is required here (TPROBE_REQUIRE_VULKAN=1)");
        WARN("SKIPPED the GLSL blocks: glslangValidator not installed (Debian package glslang-tools)");
    }
    int compiled[4] = {0, 0, 0, 0};
    for (std::size_t i = 0; i < blocks.size(); ++i) {
        const Block& b = blocks[i];
        INFO("README.md line " << b.line << " (" << b.language << "):\n" << b.text);
        std::string head, body;
        split_block(b.text, b.language == "glsl" || b.language == "hlsl", head, body);
        const std::string base = dir + "/block" + std::to_string(i);
        if (b.language == "cpp") {
            // What the prose around the blocks takes as given.
            const std::string given =
                "#include <tprobe/runtime/runtime_atlas.hpp>\n#include <tprobe/runtime/runtime_file.hpp>\n#include <cstddef>\n#include "
                "<vector>\n"
                "namespace given {\nstruct Pixel { float position[3], normal[3], irradiance[3]; };\n"
                "inline std::vector<Pixel> pixels;\ninline tprobe::rt::AlignedBytes bytes;\n"
                "inline float position[3], normal[3], irradiance[3];\ninline tprobe::rt::SampleOptions options;\n"
                "inline const float *positions, *normals;\ninline float* rgb_out;\ninline std::size_t count;\n}\n"
                "using namespace given;\n";
            tprobe_test::write_text(base + ".cpp", given + head + "void readme_block() {\n" + body + "}\n");
            CHECK(compile(std::string(TPROBE_CXX_COMPILER) + " -std=c++17 -fsyntax-only" + inc + " " + base + ".cpp") == 0);
            ++compiled[0];
        } else if (b.language == "c") {
            const std::string given = "#include <stddef.h>\nstatic const float position[3], normal[3];\n";
            tprobe_test::write_text(base + ".c", given + head + "void readme_block(void) {\n" + body + "}\n");
            CHECK(compile(std::string(TPROBE_C_COMPILER) + " -std=c99 -pedantic -fsyntax-only" + inc + " " + base + ".c") == 0);
            ++compiled[1];
        } else if (b.language == "glsl" && have_glslang) {
            const std::string given = "vec3 position, normal, pos, n, view_dir, color, albedo;\n";
            // The block's own lines first: #extension must precede any declaration.
            tprobe_test::write_text(base + ".comp",
                                    "#version 450\n" + head + "layout(local_size_x = 1) in;\n" + given + "void main() {\n" + body + "}\n");
            CHECK(compile("glslangValidator -V" + inc + " -I/usr/include/nanovdb " + base + ".comp -o " + base + ".spv") == 0);
            ++compiled[2];
        } else if (b.language == "hlsl" && have_glslang) {
            const std::string given = "static float3 position, normal;\n";
            tprobe_test::write_text(base + ".hlsl", head + given + "[numthreads(1, 1, 1)] void main() {\n" + body + "}\n");
            CHECK(compile("glslangValidator -D -V -S comp -e main" + inc + " -I" + tprobe_test::hlsl_pnanovdb_dir(dir) + " " + base +
                          ".hlsl -o " + base + ".spv") == 0);
            ++compiled[3];
        }
    }
    CHECK(compiled[0] >= 2);
    CHECK(compiled[1] >= 1);
    if (have_glslang) CHECK(compiled[2] >= 2);
    if (have_glslang) CHECK(compiled[3] >= 1);
}
