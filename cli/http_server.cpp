#include "http_server.hpp"

#include <tprobe/error.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

namespace tprobe::cli {

namespace fs = std::filesystem;

const char* content_type(const std::string& path) {
    const std::string ext = fs::path(path).extension().string();
    if (ext == ".html") return "text/html; charset=utf-8";
    if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
    if (ext == ".json") return "application/json";
    if (ext == ".css") return "text/css; charset=utf-8";
    if (ext == ".glsl" || ext == ".txt") return "text/plain; charset=utf-8";
    if (ext == ".glb") return "model/gltf-binary";
    if (ext == ".ktx2") return "image/ktx2";
    if (ext == ".png") return "image/png";
    return "application/octet-stream";
}

std::string resolve_request_path(const std::string& root, const std::string& target) {
    std::string path = target.substr(0, target.find_first_of("?#"));
    std::string decoded;
    for (std::size_t i = 0; i < path.size(); ++i) {
        if (path[i] == '%') {
            if (i + 2 >= path.size() || !std::isxdigit((unsigned char)path[i + 1]) || !std::isxdigit((unsigned char)path[i + 2])) return "";
            decoded += char(std::stoi(path.substr(i + 1, 2), nullptr, 16));
            i += 2;
        } else {
            decoded += path[i];
        }
    }
    if (decoded.empty() || decoded[0] != '/' || decoded.find('\0') != std::string::npos || decoded.find('\\') != std::string::npos)
        return "";
    for (const auto& part : fs::path(decoded))
        if (part == "..") return "";
    if (decoded.back() == '/') decoded += "index.html";
    std::error_code ec;
    const fs::path base = fs::canonical(root, ec);
    if (ec) return "";
    const fs::path file = fs::weakly_canonical(base / decoded.substr(1), ec);
    if (ec) return "";
    const std::string b = base.string() + "/", f = file.string();
    if (f.compare(0, b.size(), b) != 0) return ""; // a link out of the folder
    if (!fs::is_regular_file(file, ec)) return "";
    return f;
}

namespace {

bool send_all(int fd, const char* p, std::size_t n) {
    while (n > 0) {
        const ssize_t k = ::send(fd, p, n, MSG_NOSIGNAL);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) return false;
        p += k, n -= std::size_t(k);
    }
    return true;
}

bool send_head(int fd, int code, const char* reason, const std::string& type, std::uint64_t length) {
    std::ostringstream h;
    h << "HTTP/1.1 " << code << ' ' << reason << "\r\nContent-Type: " << type << "\r\nContent-Length: " << length
      << "\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n";
    const std::string s = h.str();
    return send_all(fd, s.data(), s.size());
}
void answer(int fd, int code, const char* reason, const std::string& type, const std::string& body, bool head) {
    if (send_head(fd, code, reason, type, body.size()) && !head) send_all(fd, body.data(), body.size());
}
// A file in 1 MiB pieces (the atlas's textures reach hundreds of MB): its size first, then its bytes.
void answer_file(int fd, const std::string& file, const std::string& target, bool head) {
    std::ifstream in(file, std::ios::binary | std::ios::ate);
    if (!in) return answer(fd, 500, "Internal Server Error", "text/plain", "cannot read " + target + "\n", head);
    const std::uint64_t size = std::uint64_t(in.tellg());
    in.seekg(0);
    if (!send_head(fd, 200, "OK", content_type(file), size) || head) return;
    std::vector<char> buf(std::size_t(1) << 20);
    for (std::uint64_t left = size; left > 0 && in;) {
        const std::size_t n = std::size_t(std::min<std::uint64_t>(left, buf.size()));
        if (!in.read(buf.data(), std::streamsize(n)) || !send_all(fd, buf.data(), n)) return;
        left -= n;
    }
}

// One connection: one request (at most 16 KiB of head, 10 s to send it), one answer.
void handle(int fd, const std::string& root) {
    timeval tv{10, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    std::string req;
    char buf[4096];
    while (req.find("\r\n\r\n") == std::string::npos && req.size() < 16384) {
        const ssize_t k = ::recv(fd, buf, sizeof buf, 0);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) break;
        req.append(buf, std::size_t(k));
    }
    std::istringstream line(req.substr(0, req.find("\r\n")));
    std::string method, target, version;
    line >> method >> target >> version;
    const bool head = method == "HEAD";
    if (req.find("\r\n\r\n") == std::string::npos || version.compare(0, 5, "HTTP/") != 0) {
        answer(fd, 400, "Bad Request", "text/plain", "bad request\n", false);
    } else if (method != "GET" && !head) {
        answer(fd, 405, "Method Not Allowed", "text/plain", "only GET and HEAD\n", false);
    } else if (const std::string file = resolve_request_path(root, target); file.empty()) {
        answer(fd, 404, "Not Found", "text/plain", "not found: " + target + "\n", head);
    } else {
        answer_file(fd, file, target, head);
    }
    ::close(fd);
}

} // namespace

StaticServer::StaticServer(std::string root, int port) : root_(std::move(root)) {
    if (port < 0 || port > 65535) throw Error("view --port " + std::to_string(port) + ": expected 0 (any free port) to 65535");
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw Error(std::string("view: cannot open a socket: ") + std::strerror(errno));
    const int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(std::uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd_, 64) != 0) {
        const int err = errno;
        ::close(fd_);
        throw Error("view --port " + std::to_string(port) + ": cannot listen on 127.0.0.1:" + std::to_string(port) + ": " +
                    std::strerror(err));
    }
    socklen_t n = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
}

StaticServer::~StaticServer() {
    if (fd_ >= 0) ::close(fd_);
}

void StaticServer::serve(const std::atomic<bool>& stop) {
    while (!stop) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, 200) <= 0) continue;
        const int c = ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
        if (c < 0) continue;
        std::thread(handle, c, root_).detach();
    }
}

} // namespace tprobe::cli
