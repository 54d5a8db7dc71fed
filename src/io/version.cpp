#include "tprobe/version.hpp"

namespace tprobe {
const char* tool_version() {
    return TPROBE_VERSION;
}
} // namespace tprobe
