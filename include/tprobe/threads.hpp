// tprobe: how many worker threads the library's parallel loops (bake, denoise, compare, render,
// sweep) may use. Results never depend on it: every per-probe and per-pixel result has its own
// counter-based random stream.
#pragma once

#include <memory>

namespace tprobe {

// While alive, limits the library's parallelism to `threads` (> 0; 0 leaves the default, all
// cores). Scoped like tbb::global_control, which it wraps; the innermost limit wins.
class ThreadLimit {
  public:
    explicit ThreadLimit(int threads);
    ~ThreadLimit();
    ThreadLimit(const ThreadLimit&) = delete;
    ThreadLimit& operator=(const ThreadLimit&) = delete;

  private:
    struct Control;
    std::unique_ptr<Control> control_;
};

} // namespace tprobe
