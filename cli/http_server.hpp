// A static file server on the loopback interface, for `tprobe view`: GET and HEAD of the files
// under one folder, nothing else. It answers 127.0.0.1 only, never lists folders, refuses paths
// that leave the folder (".." segments, links that point out of it) and closes each connection
// after its answer. One thread per connection; a slow client holds only its own.
#pragma once

#include <atomic>
#include <string>

namespace tprobe::cli {

class StaticServer {
  public:
    // Binds 127.0.0.1:port (0: a free port the system picks); throws tprobe::Error naming the
    // port and the reason when it cannot.
    StaticServer(std::string root, int port);
    ~StaticServer();
    StaticServer(const StaticServer&) = delete;
    StaticServer& operator=(const StaticServer&) = delete;

    int port() const { return port_; }
    // Serves until `stop` becomes true (checked at least every 200 ms).
    void serve(const std::atomic<bool>& stop);

  private:
    std::string root_;
    int fd_ = -1, port_ = 0;
};

// The Content-Type a file is served with, by its extension (JavaScript modules need theirs).
const char* content_type(const std::string& path);
// The file a request target names under `root`, or "" when it names none it may serve: the
// target's path, percent-decoded, without its query; "/" is index.html.
std::string resolve_request_path(const std::string& root, const std::string& target);

} // namespace tprobe::cli
