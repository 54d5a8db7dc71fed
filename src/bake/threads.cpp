#include "tprobe/threads.hpp"

#include <tbb/global_control.h>

#include <cstddef>

namespace tprobe {

struct ThreadLimit::Control {
    tbb::global_control limit;
};

ThreadLimit::ThreadLimit(int threads) {
    if (threads > 0) control_.reset(new Control{tbb::global_control(tbb::global_control::max_allowed_parallelism, std::size_t(threads))});
}

ThreadLimit::~ThreadLimit() = default;

} // namespace tprobe
