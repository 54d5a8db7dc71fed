// Chooses the default decode on held-out data. Fits the blend decode's weights b(r) (tvector.hpp:
// (1 - b) ahd + b geomerics, b piecewise linear at r = 0, 1/2, 1) on one set of environment maps and
// scenes, then reports every 6-scalar decode (blend with the fitted knots) and, for reference, the
// 7-scalar tz on that set and on another set the fit never saw, and names the 6-scalar decode with
// the lowest held-out mean: the one kDefaultDecode should be.
//   fit_decode --train A.hdr,B.json[@spacing],... --test C.hdr,D.json,... [--rays 256] [--points 48]
// Maps use compare-env's exact projection and reference; scenes bake --rays per probe and use
// `tprobe reference` (2048 samples) at compare's evaluation points. The objective is the mean over
// data sets of the relative RMSE, so every data set counts alike whatever its brightness.
#include <tprobe/bake.hpp>
#include <tprobe/eval/compare.hpp>
#include <tprobe/eval/compare_env.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <iterator>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

struct Lookup {
    TVectorf t;
    float Z = 0; // the zonal scalar (tvector.hpp), for tz
    Vec3f n;
    double ref;
};
struct DataSet {
    std::string name;
    std::vector<Lookup> lookups;
};

std::vector<std::string> split(const std::string& s) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string t;
    while (std::getline(ss, t, ','))
        out.push_back(t);
    return out;
}

DataSet load(const std::string& item, std::uint32_t rays, std::size_t points) {
    DataSet d;
    std::string path = item;
    double spacing = 0;
    if (const auto at = item.find('@'); at != std::string::npos) path = item.substr(0, at), spacing = std::stod(item.substr(at + 1));
    d.name = path.substr(path.find_last_of('/') + 1);
    if (path.size() > 5 && path.compare(path.size() - 5, 5, ".json") == 0) {
        const Scene scene = load_scene(path);
        BakeOptions o;
        o.rays = rays;
        o.spacing = spacing;
        o = resolve_options(scene, o);
        BakeStats st;
        const ProbeVolume vol = bake(scene, o, st);
        EvalSettings es;
        es.points = points;
        es.ref_samples = 2048;
        es.bounces = o.bounces;
        for (const EvalPoint& e : make_eval_points(scene, vol, es)) {
            try {
                const Blend b = blend_at(vol, e.p, e.n, in_air_lookup());
                d.lookups.push_back({b.t, tvector_zonal_from_zh3(b.zh3_zonal), Vec3f(e.n), luma(e.ref)});
            } catch (const std::exception&) {
            }
        }
    } else {
        Environment env;
        env.kind = Environment::Kind::map;
        env.map = std::make_shared<Image>(load_image(path));
        const EnvProbe p = make_env_probe(env, EnvCompareSettings{});
        for (size_t k = 0; k < p.normals.size(); ++k)
            d.lookups.push_back({p.probe.t, tvector_zonal_from_zh3(p.probe.zh3_zonal), Vec3f(p.normals[k]), luma(p.reference[k])});
    }
    return d;
}

ErrorFigures figures(const DataSet& d, Decode dec, const BlendKnots& k) {
    std::vector<ErrorSample> s;
    for (const Lookup& l : d.lookups) {
        const double e = l.t.Y > 0 ? double(l.t.Y) * double(decode_ratio(dec, l.t.v / l.t.Y, l.n, l.Z / l.t.Y, k)) : 0.0;
        s.push_back({e, l.ref, true});
    }
    return error_figures(s);
}

double objective(const std::vector<DataSet>& sets, Decode dec, const BlendKnots& k) {
    double sum = 0;
    for (const DataSet& d : sets)
        sum += figures(d, dec, k).rel_rmse;
    return sets.empty() ? 0 : sum / double(sets.size());
}

// The 6-scalar decodes in the running (literal is 4x too bright by construction), then tz.
const Decode kCandidates[] = {Decode::ahd, Decode::linear, Decode::geomerics, Decode::blend, Decode::hallucinated};

void report(const char* what, const std::vector<DataSet>& sets, const BlendKnots& k) {
    std::printf("\n| %s | lookups |", what);
    for (Decode d : kCandidates)
        std::printf(" %s |", decode_name(d));
    std::printf(" tz (7 scalars) |\n| --- | --- |");
    for (size_t i = 0; i <= std::size(kCandidates); ++i)
        std::printf(" --- |");
    std::printf("\n");
    for (const DataSet& d : sets) {
        std::printf("| %s | %zu |", d.name.c_str(), d.lookups.size());
        for (Decode c : kCandidates)
            std::printf(" %.4f |", figures(d, c, k).rel_rmse);
        std::printf(" %.4f |\n", figures(d, Decode::tz, k).rel_rmse);
    }
    std::printf("| **mean** | |");
    for (Decode c : kCandidates)
        std::printf(" %.4f |", objective(sets, c, k));
    std::printf(" %.4f |\n", objective(sets, Decode::tz, k));
}

} // namespace

int main(int argc, char** argv) {
    std::vector<std::string> train, test;
    std::uint32_t rays = 256;
    std::size_t points = 48;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--train"))
            train = split(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--test"))
            test = split(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--rays"))
            rays = std::uint32_t(std::stoul(argv[i + 1]));
        else if (!std::strcmp(argv[i], "--points"))
            points = std::stoul(argv[i + 1]);
    }
    if (train.empty()) {
        std::fprintf(stderr, "usage: fit_decode --train LIST --test LIST [--rays N] [--points P]\n");
        return 2;
    }
    try {
        std::vector<DataSet> tr, te;
        for (const auto& s : train)
            tr.push_back(load(s, rays, points));
        for (const auto& s : test)
            te.push_back(load(s, rays, points));
        // Exhaustive search on a 0.05 grid: 21^3 candidates, each a pass over a few thousand lookups.
        BlendKnots best{0, 0, 0};
        double best_obj = 1e300;
        for (int a = 0; a <= 20; ++a)
            for (int b = 0; b <= 20; ++b)
                for (int c = 0; c <= 20; ++c) {
                    const BlendKnots k{a * 0.05f, b * 0.05f, c * 0.05f};
                    const double o = objective(tr, Decode::blend, k);
                    if (o < best_obj) best_obj = o, best = k;
                }
        std::printf("fitted b(0) = %.2f, b(1/2) = %.2f, b(1) = %.2f (training mean relRMSE %.4f)\n", best.b0, best.b_half, best.b1,
                    best_obj);
        report("training", tr, best);
        report("held out", te, best);
        Decode pick = kCandidates[0];
        for (Decode c : kCandidates)
            if (objective(te, c, best) < objective(te, pick, best)) pick = c;
        std::printf("\nbest 6-scalar decode on the held-out set: %s (held-out mean %.4f; training mean %.4f)\n", decode_name(pick),
                    objective(te, pick, best), objective(tr, pick, best));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "fit_decode: %s\n", e.what());
        return 1;
    }
}
