// tprobe: line charts as SVG (axis labels and legends stay text; opens in any browser).
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace tprobe {

struct ChartSeries {
    std::string name;
    std::vector<std::pair<double, double>> points; // (x, y); non-positive values are skipped on log axes
    std::string colour = "#1f77b4";
    std::string dash; // SVG stroke-dasharray, e.g. "6,4"; empty: solid
};

struct ChartSpec {
    std::string title, x_label, y_label;
    bool log_x = true, log_y = true;
    std::vector<std::pair<double, std::string>> y_marks; // horizontal reference lines, e.g. 5%
};

std::string line_chart_svg(const ChartSpec& spec, const std::vector<ChartSeries>& series);
// Atomic (temporary + rename); throws tprobe::Error naming the file.
void write_text_file(const std::string& path, const std::string& text);

} // namespace tprobe
