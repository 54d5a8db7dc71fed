#include "bake/checkpoint.hpp"

#include "io/input_file.hpp"
#include "io/output_file.hpp"
#include "tprobe/error.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <utility>

namespace tprobe {

namespace {

constexpr char kCheckpointMagic[8] = {'T', 'P', 'C', 'K', 'P', 'T', 0, 0};
constexpr char kPartialMagic[8] = {'T', 'P', 'P', 'A', 'R', 'T', 0, 0};
// The version names the estimator that wrote the results as well as their layout: another
// estimator's results must be neither resumed nor merged, whatever their bytes look like.
constexpr std::uint32_t kVersion = 6;
constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ull;

const char* magic_of(ResultsKind kind) {
    return kind == ResultsKind::checkpoint ? kCheckpointMagic : kPartialMagic;
}
const char* noun_of(ResultsKind kind) {
    return kind == ResultsKind::checkpoint ? "checkpoint" : "partial bake";
}
std::string remedy(ResultsKind kind) {
    return kind == ResultsKind::checkpoint ? "; delete it to start over" : "; bake this shard again";
}

std::uint64_t fnv(const char* p, std::size_t n, std::uint64_t h) {
    for (std::size_t i = 0; i < n; ++i)
        h = (h ^ std::uint8_t(p[i])) * 0x100000001b3ull;
    return h;
}

template <typename T> void put(std::string& o, const T& v) {
    o.append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename T> void take(const char*& p, T& v) {
    std::memcpy(&v, p, sizeof v);
    p += sizeof v;
}

// Appends to an OutputFile through a buffer, hashing what goes out.
class HashedWriter {
  public:
    explicit HashedWriter(OutputFile& out) : out_(out) { buf_.reserve(kFlush + 4096); }
    std::string& buffer() { return buf_; }
    void maybe_flush() {
        if (buf_.size() >= kFlush) flush();
    }
    void flush() {
        sum_ = fnv(buf_.data(), buf_.size(), sum_);
        out_.write(buf_);
        buf_.clear();
    }
    std::uint64_t sum() const { return sum_; }

  private:
    static constexpr std::size_t kFlush = 1 << 20;
    OutputFile& out_;
    std::string buf_;
    std::uint64_t sum_ = kFnvOffset;
};

// A results file read whole in chunks: its checksum checked before anything is believed.
class ResultsReader {
  public:
    ResultsReader(const std::string& path, ResultsKind kind) : path_(path), kind_(kind) {
        require_regular_file(path, noun_of(kind));
        in_.open(path, std::ios::binary | std::ios::ate);
        if (!in_) throw Error(path + ": cannot open the " + std::string(noun_of(kind)));
        size_ = std::uint64_t(in_.tellg());
        char magic[8];
        in_.seekg(0);
        if (size_ < 16 || !in_.read(magic, 8) || std::memcmp(magic, magic_of(kind), 8) != 0)
            throw Error(
                path + ": not a tprobe " + noun_of(kind) +
                (std::memcmp(magic, magic_of(kind == ResultsKind::checkpoint ? ResultsKind::partial : ResultsKind::checkpoint), 8) == 0
                     ? std::string(" (it is a ") +
                           noun_of(kind == ResultsKind::checkpoint ? ResultsKind::partial : ResultsKind::checkpoint) + ")"
                     : ""));
        // The checksum, streamed: a partial of a big bake is gigabytes.
        in_.seekg(0);
        std::vector<char> chunk(1 << 20);
        std::uint64_t h = kFnvOffset;
        for (std::uint64_t left = size_ - 8; left > 0;) {
            const std::size_t n = std::size_t(std::min<std::uint64_t>(left, chunk.size()));
            if (!in_.read(chunk.data(), std::streamsize(n))) fail("read error");
            h = fnv(chunk.data(), n, h);
            left -= n;
        }
        std::uint64_t sum = 0;
        if (!in_.read(reinterpret_cast<char*>(&sum), 8)) fail("read error");
        if (h != sum) {
            const std::string size = promised_size();
            fail(size.empty() ? "corrupt or truncated (checksum)" : size);
        }
        in_.seekg(8);
        at_ = 8;
    }
    [[noreturn]] void fail(const std::string& what) const { throw Error(path_ + ": " + noun_of(kind_) + " is " + what + remedy(kind_)); }
    template <typename T> T get() {
        T v{};
        bytes(reinterpret_cast<char*>(&v), sizeof v);
        return v;
    }
    void bytes(char* p, std::uint64_t n) {
        if (n > size_ - 8 - at_ || !in_.read(p, std::streamsize(n))) fail("truncated");
        at_ += n;
    }
    std::string string() {
        const std::uint64_t n = get<std::uint64_t>();
        if (n > size_ - 8 - at_) fail("truncated");
        std::string s(std::size_t(n), '\0');
        bytes(s.data(), n);
        return s;
    }
    ResultsHeader header() {
        ResultsHeader h;
        const std::uint32_t version = get<std::uint32_t>();
        h.record_bytes = get<std::uint32_t>();
        if (version != kVersion || !known_record_bytes(h.record_bytes))
            throw Error(path_ + ": " + noun_of(kind_) + " from another tprobe version" + remedy(kind_));
        h.probes = get<std::uint64_t>();
        h.key = string();
        h.label = string();
        h.done = get<std::uint64_t>();
        if (h.probes > size_ - 8 - at_ || h.done > h.probes) fail("inconsistent");
        return h;
    }
    bool at_end() const { return at_ == size_ - 8; }
    const std::string& path() const { return path_; }

  private:
    // When the checksum fails: the size the (unchecked) header promises, if it parses and differs
    // from the file's, as a message; empty otherwise.
    std::string promised_size() {
        in_.clear();
        in_.seekg(8);
        std::uint64_t at = 8;
        auto read = [&](void* p, std::uint64_t n) {
            if (n > size_ - at || !in_.read(static_cast<char*>(p), std::streamsize(n))) return false;
            at += n;
            return true;
        };
        auto skip_string = [&] {
            std::uint64_t n = 0;
            if (!read(&n, 8) || n > size_ - at) return false;
            in_.seekg(std::streamoff(n), std::ios::cur);
            at += n;
            return true;
        };
        std::uint32_t version = 0, rec = 0;
        std::uint64_t probes = 0, done = 0;
        if (!read(&version, 4) || !read(&rec, 4) || version != kVersion || !known_record_bytes(rec) || !read(&probes, 8) ||
            !skip_string() || !skip_string() || !read(&done, 8) || done > probes || probes > (std::uint64_t(1) << 40))
            return "";
        const std::uint64_t promised = at + probes + done * rec + 8;
        if (promised == size_) return "";
        const std::uint64_t layers = (rec - kProbeResultBytes) / kProbeLayerBytes;
        return std::string(promised > size_ ? "truncated" : "corrupt") + ": " + std::to_string(size_) +
               " bytes where its header promises " + std::to_string(promised) + " (" + std::to_string(done) + " probe records of " +
               std::to_string(rec) + " bytes" + (layers ? ", each with " + std::to_string(layers) + " light-group layers" : std::string()) +
               ")";
    }
    // A record size some bake of this version writes: the results, and at most kMaxLightGroups layers.
    static bool known_record_bytes(std::uint32_t rec) {
        return rec >= kProbeResultBytes && (rec - kProbeResultBytes) % kProbeLayerBytes == 0 &&
               (rec - kProbeResultBytes) / kProbeLayerBytes <= std::uint32_t(kMaxLightGroups);
    }

    std::string path_;
    ResultsKind kind_;
    std::ifstream in_;
    std::uint64_t size_ = 0, at_ = 0;
};

} // namespace

namespace {
// A probe of a volume with layers always has its slot (TiledBake gives every probe one).
[[noreturn]] void no_layer_slot() {
    throw std::logic_error("probe results: a probe without its layers in a volume with layers");
}
} // namespace

void append_probe_layers(std::string& o, const ProbeVolume& vol, const ProbeRecord& p) {
    if (vol.layer_names.empty()) return;
    const ProbeLayer* layers = vol.layers_of(p);
    if (!layers) no_layer_slot();
    for (std::size_t g = 0; g < vol.layer_names.size(); ++g) {
        const ProbeLayer& l = layers[g];
        put(o, l.t), put(o, l.sh), put(o, l.var_luma), put(o, l.delta), put(o, l.delta_emitters);
    }
}

bool read_probe_layers(const char* in, ProbeVolume& vol, const ProbeRecord& p) {
    const std::size_t K = vol.layer_names.size();
    if (!K) return true;
    if (p.layer_slot == ProbeRecord::kNoLayers || (std::size_t(p.layer_slot) + 1) * K > vol.layer_pool.size()) no_layer_slot();
    ProbeLayer* layers = &vol.layer_pool[std::size_t(p.layer_slot) * K];
    bool finite = true;
    for (std::size_t g = 0; g < K; ++g) {
        ProbeLayer& l = layers[g];
        take(in, l.t), take(in, l.sh), take(in, l.var_luma), take(in, l.delta), take(in, l.delta_emitters);
        // Every value is a float: a NaN or infinity anywhere is a damaged record.
        static_assert(kProbeLayerBytes % sizeof(float) == 0, "a layer is floats alone");
        float v[kProbeLayerBytes / sizeof(float)];
        std::memcpy(v, in - kProbeLayerBytes, kProbeLayerBytes);
        for (float x : v)
            finite = finite && std::isfinite(x);
    }
    if (!finite)
        for (std::size_t g = 0; g < K; ++g)
            layers[g] = ProbeLayer{};
    return finite;
}

void append_probe_result(std::string& o, const ProbeVolume& vol, const ProbeRecord& p) {
    put(o, p.t), put(o, p.sh), put(o, p.zh3_zonal), put(o, p.var_luma), put(o, p.var_t_only), put(o, p.var_v), put(o, p.samples),
        put(o, p.rejected);
    put(o, p.delta), put(o, p.delta_emitters);
    put(o, std::uint32_t(p.emitters_sampled ? 1 : 0));
    put(o, p.visibility);
    o.append(reinterpret_cast<const char*>(p.free.data()), p.free.size());
    append_probe_layers(o, vol, p);
}

bool read_probe_result(const char* in, ProbeVolume& vol, ProbeRecord& p) {
    take(in, p.t), take(in, p.sh), take(in, p.zh3_zonal), take(in, p.var_luma), take(in, p.var_t_only), take(in, p.var_v),
        take(in, p.samples), take(in, p.rejected);
    take(in, p.delta), take(in, p.delta_emitters);
    std::uint32_t flags = 0;
    take(in, flags);
    p.emitters_sampled = (flags & 1) != 0;
    take(in, p.visibility);
    std::memcpy(p.free.data(), in, p.free.size());
    return read_probe_layers(in + p.free.size(), vol, p);
}

std::string key_difference(const std::string& a, const std::string& b, const std::string& a_where, const std::string& b_where) {
    // "name value" fields in order of appearance, a's first.
    auto fields = [](const std::string& key) {
        std::vector<std::pair<std::string, std::string>> f;
        for (std::size_t at = 0; at <= key.size();) {
            const std::size_t end = std::min(key.find(", ", at), key.size());
            const std::string field = key.substr(at, end - at);
            const std::size_t sp = field.find(' ');
            f.emplace_back(field.substr(0, sp), sp == std::string::npos ? std::string() : field.substr(sp + 1));
            at = end + 2;
        }
        return f;
    };
    const auto fa = fields(a), fb = fields(b);
    auto value = [](const std::vector<std::pair<std::string, std::string>>& f, const std::string& name) -> const std::string* {
        for (const auto& kv : f)
            if (kv.first == name) return &kv.second;
        return nullptr;
    };
    auto said = [](const std::string& name, const std::string* v) { return v ? name + " " + *v : "no " + name; };
    std::string out;
    std::vector<std::string> seen;
    for (const auto* f : {&fa, &fb})
        for (const auto& kv : *f) {
            if (std::find(seen.begin(), seen.end(), kv.first) != seen.end()) continue;
            seen.push_back(kv.first);
            const std::string *va = value(fa, kv.first), *vb = value(fb, kv.first);
            if (va && vb && *va == *vb) continue;
            out += (out.empty() ? "" : "; ") + said(kv.first, va) + " " + a_where + ", " + said(kv.first, vb) + " " + b_where;
        }
    return out;
}

std::string checkpoint_path(const std::string& dir) {
    return dir + "/bake.ckpt";
}

void write_results_file(const std::string& path, ResultsKind kind, const std::string& key, const std::string& label, const ProbeVolume& vol,
                        const std::function<bool(std::size_t)>& done) {
    const std::size_t n = vol.probes.size();
    std::vector<std::uint8_t> flags(n);
    std::uint64_t n_done = 0;
    for (std::size_t i = 0; i < n; ++i)
        n_done += flags[i] = done(i) ? 1 : 0;
    OutputFile out(path);
    HashedWriter w(out);
    std::string& o = w.buffer();
    o.append(magic_of(kind), 8);
    put(o, kVersion);
    put(o, std::uint32_t(probe_result_bytes(vol)));
    put(o, std::uint64_t(n));
    put(o, std::uint64_t(key.size()));
    o += key;
    put(o, std::uint64_t(label.size()));
    o += label;
    put(o, n_done);
    o.append(reinterpret_cast<const char*>(flags.data()), flags.size());
    for (std::size_t i = 0; i < n; ++i) {
        if (!flags[i]) continue;
        append_probe_result(o, vol, vol.probes[i]);
        w.maybe_flush();
    }
    w.flush();
    const std::uint64_t sum = w.sum();
    out.write(&sum, sizeof sum);
    out.commit();
}

ResultsHeader read_results_header(const std::string& path, ResultsKind kind) {
    return ResultsReader(path, kind).header();
}

ResultsHeader read_results_file(const std::string& path, ResultsKind kind, const std::string& key, ProbeVolume& vol,
                                const std::function<void(std::size_t)>& restored) {
    ResultsReader r(path, kind);
    const ResultsHeader h = r.header();
    if (h.key != key || h.probes != vol.probes.size()) {
        const std::string diff = key_difference(h.key, key, "in the file", "here");
        throw Error(path + ": " + noun_of(kind) + " is of a different bake (" + (diff.empty() ? "" : diff + "; ") + "saved: " + h.key +
                    "; now: " + key + ")" + (kind == ResultsKind::checkpoint ? "; run without --resume, or remove the file" : ""));
    }
    // The key names the layers, so a record size that disagrees with them is damage.
    const std::size_t rec_bytes = probe_result_bytes(vol);
    if (h.record_bytes != rec_bytes)
        r.fail("inconsistent: records of " + std::to_string(h.record_bytes) + " bytes where its key's " +
               std::to_string(vol.layer_names.size()) + " light-group layers make " + std::to_string(rec_bytes));
    std::vector<std::uint8_t> flags(std::size_t(h.probes));
    r.bytes(reinterpret_cast<char*>(flags.data()), flags.size());
    std::uint64_t seen = 0;
    std::vector<char> rec(rec_bytes);
    for (std::size_t i = 0; i < flags.size(); ++i) {
        if (!flags[i]) continue;
        if (++seen > h.done) r.fail("inconsistent");
        r.bytes(rec.data(), rec.size());
        restored(i);
        if (!read_probe_result(rec.data(), vol, vol.probes[i]))
            r.fail("corrupt: probe " + std::to_string(i) + "'s light-group layers hold a NaN or infinite value");
    }
    if (seen != h.done || !r.at_end()) r.fail("inconsistent");
    return h;
}

void write_checkpoint(const std::string& dir, const std::string& key, const ProbeVolume& vol,
                      const std::function<bool(std::size_t)>& done) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw Error(dir + ": cannot create the checkpoint folder (" + ec.message() + ")");
    write_results_file(checkpoint_path(dir), ResultsKind::checkpoint, key, "", vol, done);
}

std::uint64_t read_checkpoint(const std::string& dir, const std::string& key, ProbeVolume& vol,
                              const std::function<void(std::size_t)>& restored) {
    const std::string path = checkpoint_path(dir);
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) return 0;
    return read_results_file(path, ResultsKind::checkpoint, key, vol, restored).done;
}

} // namespace tprobe
