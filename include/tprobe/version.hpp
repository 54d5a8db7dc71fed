// tprobe: tool and file-format versions.
#pragma once

namespace tprobe {
const char* tool_version();
// The .vdb volume layout (grid names, metadata keys). Bump on any incompatible change.
constexpr int kVolumeFormatVersion =
    5; // 2: a checksum trailer after the OpenVDB bytes; 3: visibility data; 4: as a plane palette; 5: levels (volume_io.hpp)
} // namespace tprobe
