// tprobe (internal): write-to-temporary-then-rename, so a crash never leaves a half-written file
// under the final name. The temporary sits in the same folder so rename(2) is atomic.
#pragma once

#include <string>

namespace tprobe {

class AtomicFile {
  public:
    explicit AtomicFile(std::string final_path);
    ~AtomicFile(); // removes the temporary unless commit() succeeded
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    const std::string& temp_path() const { return temp_; }
    void commit(); // fsync + rename over the final path; throws tprobe::Error on failure

  private:
    std::string final_, temp_;
    bool committed_ = false;
};

} // namespace tprobe
