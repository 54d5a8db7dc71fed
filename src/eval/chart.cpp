#include "eval/chart.hpp"

#include "io/output_file.hpp"
#include "tprobe/error.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

namespace tprobe {

namespace {

std::string fmt(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.4g", v);
    return b;
}

std::string escape(const std::string& s) {
    std::string o;
    for (char c : s) {
        if (c == '<')
            o += "&lt;";
        else if (c == '>')
            o += "&gt;";
        else if (c == '&')
            o += "&amp;";
        else
            o += c;
    }
    return o;
}

struct Axis {
    double lo = 1, hi = 10;
    bool log = true;
    double map(double v, double a, double b) const { // value -> pixel in [a, b]
        const double t = log ? (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo)) : (v - lo) / (hi - lo);
        return a + t * (b - a);
    }
    std::vector<double> ticks() const {
        std::vector<double> t;
        if (log) {
            for (double e = std::floor(std::log10(lo)); e <= std::ceil(std::log10(hi)); ++e)
                for (double m : {1.0, 2.0, 5.0}) {
                    const double v = m * std::pow(10.0, e);
                    if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) t.push_back(v);
                }
        } else {
            for (int i = 0; i <= 5; ++i)
                t.push_back(lo + (hi - lo) * i / 5);
        }
        return t;
    }
};

Axis fit_axis(std::vector<double> v, bool log) {
    Axis a;
    a.log = log;
    v.erase(std::remove_if(v.begin(), v.end(), [&](double x) { return !std::isfinite(x) || (log && x <= 0); }), v.end());
    if (v.empty()) return a;
    a.lo = *std::min_element(v.begin(), v.end());
    a.hi = *std::max_element(v.begin(), v.end());
    if (log) {
        a.lo = std::pow(10.0, std::floor(std::log10(a.lo) * 2) / 2); // half-decade padding
        a.hi = std::pow(10.0, std::ceil(std::log10(a.hi) * 2) / 2);
        if (a.hi <= a.lo) a.hi = a.lo * 10;
    } else if (a.hi <= a.lo) {
        a.hi = a.lo + 1;
    }
    return a;
}

} // namespace

std::string line_chart_svg(const ChartSpec& spec, const std::vector<ChartSeries>& series) {
    // Plot area [L, R] x [T, B]; the legend is a column on the right, and the picture grows to fit it.
    const double W = 960, L = 80, R = 640, T = 50, B = 480;
    const double H = std::max(540.0, T + 10 + 18.0 * double(series.size()) + 20);
    std::vector<double> xs, ys;
    for (const auto& s : series)
        for (const auto& p : s.points)
            xs.push_back(p.first), ys.push_back(p.second);
    for (const auto& m : spec.y_marks)
        ys.push_back(m.first);
    const Axis ax = fit_axis(xs, spec.log_x), ay = fit_axis(ys, spec.log_y);
    std::string o = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + fmt(W) + "\" height=\"" + fmt(H) +
                    "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    o += "<text x=\"" + fmt((L + R) / 2) + "\" y=\"28\" text-anchor=\"middle\" font-size=\"15\">" + escape(spec.title) + "</text>\n";
    for (double t : ax.ticks()) {
        const double x = ax.map(t, L, R);
        o += "<line x1=\"" + fmt(x) + "\" y1=\"" + fmt(T) + "\" x2=\"" + fmt(x) + "\" y2=\"" + fmt(B) + "\" stroke=\"#ddd\"/>\n";
        o += "<text x=\"" + fmt(x) + "\" y=\"" + fmt(B + 16) + "\" text-anchor=\"middle\">" + fmt(t) + "</text>\n";
    }
    for (double t : ay.ticks()) {
        const double y = ay.map(t, B, T);
        o += "<line x1=\"" + fmt(L) + "\" y1=\"" + fmt(y) + "\" x2=\"" + fmt(R) + "\" y2=\"" + fmt(y) + "\" stroke=\"#ddd\"/>\n";
        o += "<text x=\"" + fmt(L - 6) + "\" y=\"" + fmt(y + 4) + "\" text-anchor=\"end\">" + fmt(t) + "</text>\n";
    }
    for (const auto& m : spec.y_marks) {
        const double y = ay.map(m.first, B, T);
        o += "<line x1=\"" + fmt(L) + "\" y1=\"" + fmt(y) + "\" x2=\"" + fmt(R) + "\" y2=\"" + fmt(y) +
             "\" stroke=\"#888\" stroke-dasharray=\"2,3\"/>\n";
        o += "<text x=\"" + fmt(R - 4) + "\" y=\"" + fmt(y - 4) + "\" text-anchor=\"end\" fill=\"#555\">" + escape(m.second) + "</text>\n";
    }
    o += "<rect x=\"" + fmt(L) + "\" y=\"" + fmt(T) + "\" width=\"" + fmt(R - L) + "\" height=\"" + fmt(B - T) +
         "\" fill=\"none\" stroke=\"black\"/>\n";
    o += "<text x=\"" + fmt((L + R) / 2) + "\" y=\"" + fmt(B + 38) + "\" text-anchor=\"middle\">" + escape(spec.x_label) + "</text>\n";
    o += "<text transform=\"translate(20," + fmt((T + B) / 2) + ") rotate(-90)\" text-anchor=\"middle\">" + escape(spec.y_label) +
         "</text>\n";
    double ly = T + 10;
    for (const auto& s : series) {
        std::string path;
        for (const auto& p : s.points) {
            if ((spec.log_x && p.first <= 0) || (spec.log_y && p.second <= 0) || !std::isfinite(p.first) || !std::isfinite(p.second))
                continue;
            path += (path.empty() ? "M" : " L") + fmt(ax.map(p.first, L, R)) + "," + fmt(ay.map(p.second, B, T));
        }
        const std::string dash = s.dash.empty() ? "" : " stroke-dasharray=\"" + s.dash + "\"";
        if (!path.empty()) o += "<path d=\"" + path + "\" fill=\"none\" stroke=\"" + s.colour + "\" stroke-width=\"1.8\"" + dash + "/>\n";
        for (const auto& p : s.points)
            if (!((spec.log_x && p.first <= 0) || (spec.log_y && p.second <= 0)) && std::isfinite(p.first) && std::isfinite(p.second))
                o += "<circle cx=\"" + fmt(ax.map(p.first, L, R)) + "\" cy=\"" + fmt(ay.map(p.second, B, T)) + "\" r=\"2.5\" fill=\"" +
                     s.colour + "\"/>\n";
        o += "<line x1=\"" + fmt(R + 14) + "\" y1=\"" + fmt(ly) + "\" x2=\"" + fmt(R + 44) + "\" y2=\"" + fmt(ly) + "\" stroke=\"" +
             s.colour + "\" stroke-width=\"1.8\"" + dash + "/>\n";
        o += "<text x=\"" + fmt(R + 50) + "\" y=\"" + fmt(ly + 4) + "\">" + escape(s.name) + "</text>\n";
        ly += 18;
    }
    o += "</svg>\n";
    return o;
}

void write_text_file(const std::string& path, const std::string& text) {
    write_file_atomically(path, text);
}

} // namespace tprobe
