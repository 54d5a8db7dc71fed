#include "bake/checkpoint.hpp"

#include "tprobe/error.hpp"
#include "io/input_file.hpp"
#include "io/output_file.hpp"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

namespace tprobe {

namespace {

constexpr char kMagic[8] = {'T', 'P', 'C', 'K', 'P', 'T', 0, 0};
constexpr std::uint32_t kVersion = 1;

// The fields bake() stores per probe, in a fixed order.
constexpr std::size_t kRecord = sizeof(TVectorf) + sizeof(SHL2RGB<float>) + sizeof(Vec3f) + 2 * sizeof(float) + 2 * sizeof(std::uint32_t);

std::uint64_t fnv(const std::string& b, std::size_t n) {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (std::size_t i = 0; i < n; ++i) h = (h ^ std::uint8_t(b[i])) * 0x100000001b3ull;
    return h;
}

template <typename T> void put(std::string& o, const T& v) { o.append(reinterpret_cast<const char*>(&v), sizeof v); }

struct Reader {
    const std::string& b;
    std::size_t at = 0;
    const std::string& path;
    template <typename T> T get() {
        T v;
        if (b.size() - at < sizeof v) throw Error(path + ": checkpoint is truncated; delete it to start over");
        std::memcpy(&v, b.data() + at, sizeof v);
        at += sizeof v;
        return v;
    }
};

} // namespace

std::string checkpoint_path(const std::string& dir) { return dir + "/bake.ckpt"; }

void write_checkpoint(const std::string& dir, const std::string& key, const ProbeVolume& vol, const std::vector<std::uint8_t>& done) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw Error(dir + ": cannot create the checkpoint folder (" + ec.message() + ")");
    std::string o;
    std::uint64_t n_done = 0;
    for (std::uint8_t d : done) n_done += d != 0;
    o.reserve(64 + key.size() + done.size() + n_done * kRecord);
    o.append(kMagic, 8);
    put(o, kVersion);
    put(o, std::uint32_t(kRecord));
    put(o, std::uint64_t(vol.probes.size()));
    put(o, std::uint64_t(key.size()));
    o += key;
    put(o, n_done);
    for (std::uint8_t d : done) o.push_back(d ? 1 : 0);
    for (std::size_t i = 0; i < vol.probes.size(); ++i) {
        if (!done[i]) continue;
        const ProbeRecord& p = vol.probes[i];
        put(o, p.t), put(o, p.sh), put(o, p.zh3_zonal), put(o, p.var_luma), put(o, p.var_t_only), put(o, p.samples), put(o, p.rejected);
    }
    put(o, fnv(o, o.size()));
    const std::string path = checkpoint_path(dir);
    write_file_atomically(path, o);
}

std::uint64_t read_checkpoint(const std::string& dir, const std::string& key, ProbeVolume& vol, std::vector<std::uint8_t>& done) {
    const std::string path = checkpoint_path(dir);
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) return 0;
    require_regular_file(path, "checkpoint");
    std::ifstream in(path, std::ios::binary);
    if (!in) return 0;
    const std::string b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (b.size() < 8 + 8 || std::memcmp(b.data(), kMagic, 8) != 0) throw Error(path + ": not a tprobe checkpoint");
    std::uint64_t sum;
    std::memcpy(&sum, b.data() + b.size() - 8, 8);
    if (fnv(b, b.size() - 8) != sum) throw Error(path + ": checkpoint is corrupt or truncated (checksum); delete it to start over");
    Reader r{b, 8, path};
    if (r.get<std::uint32_t>() != kVersion || r.get<std::uint32_t>() != kRecord)
        throw Error(path + ": checkpoint from another tprobe version; delete it to start over");
    const std::uint64_t count = r.get<std::uint64_t>(), klen = r.get<std::uint64_t>();
    if (klen > b.size() - r.at) throw Error(path + ": checkpoint is truncated; delete it to start over");
    const std::string saved_key = b.substr(r.at, std::size_t(klen));
    r.at += std::size_t(klen);
    if (saved_key != key || count != vol.probes.size())
        throw Error(path + ": checkpoint is for a different bake (saved: " + saved_key + "; now: " + key +
                    "); run without --resume, or remove the file");
    const std::uint64_t n_done = r.get<std::uint64_t>();
    if (count > b.size() - r.at) throw Error(path + ": checkpoint is truncated; delete it to start over");
    done.assign(b.begin() + std::ptrdiff_t(r.at), b.begin() + std::ptrdiff_t(r.at + count));
    r.at += std::size_t(count);
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < vol.probes.size(); ++i) {
        if (!done[i]) continue;
        ++seen;
        ProbeRecord& p = vol.probes[i];
        p.t = r.get<TVectorf>(), p.sh = r.get<SHL2RGB<float>>(), p.zh3_zonal = r.get<Vec3f>();
        p.var_luma = r.get<float>(), p.var_t_only = r.get<float>(), p.samples = r.get<std::uint32_t>(), p.rejected = r.get<std::uint32_t>();
    }
    if (seen != n_done || b.size() - r.at != 8) throw Error(path + ": checkpoint is inconsistent; delete it to start over");
    return n_done;
}

} // namespace tprobe
