// tprobe (internal): strict, path-tracking access to a JSON document. Every error names the file
// and the key path ("scene.json: objects[2].transform.scale: expected a number > 0, got -1").
#pragma once

#include "tprobe/core/vec3.hpp"
#include "tprobe/error.hpp"
#include "tprobe/limits.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <string>

namespace tprobe {

class JsonNode {
  public:
    JsonNode(const nlohmann::json& j, std::string path, const std::string& file) : j_(j), path_(std::move(path)), file_(file) {}

    const nlohmann::json& raw() const { return j_; }
    const std::string& path() const { return path_; }
    [[noreturn]] void fail(const std::string& msg) const {
        throw Error(file_ + ": " + (path_.empty() ? std::string("(top level)") : path_) + ": " + msg);
    }

    // Requires an object whose keys are all in `allowed`.
    void expect_object(std::initializer_list<const char*> allowed) const {
        if (!j_.is_object()) fail("expected an object, got " + type_name());
        for (auto it = j_.begin(); it != j_.end(); ++it) {
            bool ok = false;
            for (const char* a : allowed)
                ok |= it.key() == a;
            if (!ok) {
                std::string list;
                for (const char* a : allowed)
                    list += std::string(list.empty() ? "" : ", ") + a;
                child_path_fail(it.key(), "unknown key (expected one of: " + list + ")");
            }
        }
    }
    bool has(const char* key) const { return j_.is_object() && j_.contains(key); }
    JsonNode at(const char* key) const {
        if (!has(key)) fail(std::string("missing required key '") + key + "'");
        return JsonNode(j_.at(key), join(key), file_);
    }
    JsonNode index(size_t i) const { return JsonNode(j_.at(i), path_ + "[" + std::to_string(i) + "]", file_); }
    size_t array_size() const {
        if (!j_.is_array()) fail("expected an array, got " + type_name());
        return j_.size();
    }

    double number(double lo = -1e300, double hi = 1e300, bool lo_open = false) const {
        if (!j_.is_number()) fail("expected a number, got " + type_name());
        const double v = j_.get<double>();
        if (!std::isfinite(v) || v < lo || v > hi || (lo_open && v == lo))
            fail("expected a number " + range_text(lo, hi, lo_open) + ", got " + j_.dump());
        return v;
    }
    std::uint64_t integer(std::uint64_t lo, std::uint64_t hi) const {
        if (!j_.is_number_integer() || (j_.is_number_integer() && !j_.is_number_unsigned() && j_.get<long long>() < 0))
            fail("expected a whole number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + j_.dump());
        const std::uint64_t v = j_.get<std::uint64_t>();
        if (v < lo || v > hi) fail("expected a whole number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + j_.dump());
        return v;
    }
    bool boolean() const {
        if (!j_.is_boolean()) fail("expected true or false, got " + type_name());
        return j_.get<bool>();
    }
    std::string string() const {
        if (!j_.is_string()) fail("expected a string, got " + type_name());
        return j_.get<std::string>();
    }
    Vec3d vec3() const {
        if (!j_.is_array() || j_.size() != 3) fail("expected an array of 3 numbers, got " + j_.dump());
        Vec3d v;
        for (int i = 0; i < 3; ++i)
            v[i] = index(size_t(i)).number();
        return v;
    }
    // A point in scene units: each coordinate within +-limits::kMaxCoordinate.
    Vec3d position() const {
        const Vec3d v = vec3();
        for (int i = 0; i < 3; ++i)
            if (std::fabs(v[i]) > limits::kMaxCoordinate)
                index(size_t(i)).fail("expected a coordinate within +-" + fmt(limits::kMaxCoordinate) + " scene units, got " +
                                      index(size_t(i)).raw().dump());
        return v;
    }
    // An angle in degrees within +-limits::kMaxAngleDeg, reduced to (-360, 360).
    double angle_deg() const { return std::fmod(number(-limits::kMaxAngleDeg, limits::kMaxAngleDeg), 360.0); }
    Vec3d angles_deg() const {
        if (!j_.is_array() || j_.size() != 3) fail("expected an array of 3 angles in degrees, got " + j_.dump());
        Vec3d v;
        for (int i = 0; i < 3; ++i)
            v[i] = index(size_t(i)).angle_deg();
        return v;
    }
    Vec3d direction() const {
        const Vec3d v = vec3();
        if (!(length(v) > 0)) fail("expected a non-zero direction vector");
        return normalize(v);
    }
    // A colour: a non-negative number (grey) or [r, g, b] of non-negative numbers, at most `hi`
    // (by default the largest radiance tprobe stores, limits::kMaxRadiance).
    Vec3d color(double hi = limits::kMaxRadiance) const {
        if (j_.is_number()) {
            const double v = number(0, hi);
            return {v, v, v};
        }
        if (!j_.is_array() || j_.size() != 3) fail("expected a number or an array [r, g, b], got " + j_.dump());
        Vec3d v;
        for (int i = 0; i < 3; ++i)
            v[i] = index(size_t(i)).number(0, hi);
        return v;
    }

  private:
    std::string join(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }
    [[noreturn]] void child_path_fail(const std::string& k, const std::string& msg) const {
        throw Error(file_ + ": " + join(k) + ": " + msg);
    }
    std::string type_name() const { return std::string(j_.type_name()); }
    static std::string fmt(double v) {
        char b[64];
        std::snprintf(b, sizeof b, "%g", v);
        return b;
    }
    static std::string range_text(double lo, double hi, bool lo_open) {
        if (lo <= -1e300 && hi >= 1e300) return "(finite)";
        if (hi >= 1e300) return std::string(lo_open ? "> " : ">= ") + fmt(lo);
        return std::string("in ") + (lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + "]";
    }

    const nlohmann::json& j_;
    std::string path_;
    const std::string& file_;
};

} // namespace tprobe
