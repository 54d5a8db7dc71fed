#include "tprobe/output_paths.hpp"

#include "tprobe/error.hpp"

#include <cerrno>
#include <climits>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <sys/stat.h>
#include <unistd.h>

namespace tprobe {

namespace {

std::string folder_of(const std::string& path) {
    const auto slash = path.find_last_of('/');
    if (slash == std::string::npos) return ".";
    return slash == 0 ? "/" : path.substr(0, slash);
}

const char* kind_of(mode_t m) {
    if (S_ISREG(m)) return "a regular file";
    if (S_ISDIR(m)) return "a folder";
    if (S_ISCHR(m)) return "a character device";
    if (S_ISBLK(m)) return "a block device";
    if (S_ISFIFO(m)) return "a FIFO (named pipe)";
    if (S_ISSOCK(m)) return "a socket";
    return "not a regular file";
}

std::string quoted(const NamedPath& p) {
    return p.role + " '" + p.path + "'";
}

// Creates and removes an empty file in `folder`: the one test that answers for read-only mounts,
// /proc, permissions and missing folders alike, whoever runs the command.
void probe_folder(const std::string& folder, const NamedPath& named) {
    struct stat st {};
    if (::stat(folder.c_str(), &st) != 0)
        throw Error(quoted(named) + ": its folder '" + folder + "' does not exist (" + std::strerror(errno) + "); nothing was written");
    if (!S_ISDIR(st.st_mode)) throw Error(quoted(named) + ": '" + folder + "' is not a folder; nothing was written");
    const std::string probe = folder + "/.tprobe-write-test." + std::to_string(::getpid());
    const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0) {
        const int err = errno;
        if (err != EEXIST)
            throw Error(quoted(named) + ": cannot create a file in '" + folder + "' (" + std::strerror(err) + "); nothing was written");
        return; // a test file of this process is there already: the folder takes files
    }
    ::close(fd);
    ::unlink(probe.c_str());
}

struct FileId {
    bool exists = false;
    dev_t dev = 0;
    ino_t ino = 0;
};

FileId id_of(const std::string& path) {
    struct stat st {};
    FileId id;
    if (::stat(path.c_str(), &st) == 0) id.exists = true, id.dev = st.st_dev, id.ino = st.st_ino;
    return id;
}

std::string absolute_of(const std::string& path) {
    std::error_code ec;
    const auto p = std::filesystem::weakly_canonical(std::filesystem::absolute(path, ec), ec);
    return ec ? path : p.string();
}

} // namespace

std::string output_target(const std::string& path) {
    std::string p = path;
    for (int hop = 0;; ++hop) {
        struct stat st {};
        if (::lstat(p.c_str(), &st) != 0) {
            if (errno == ENOENT || errno == ENOTDIR) return p; // a new file (its folder is checked where it is created)
            throw Error(path + ": cannot inspect the output path (" + std::strerror(errno) + ")");
        }
        if (S_ISREG(st.st_mode)) return p;
        if (!S_ISLNK(st.st_mode))
            throw Error(path + (p == path ? "" : " (a link to '" + p + "')") + " is " + kind_of(st.st_mode) +
                        ": tprobe writes an output by renaming a finished file over its path, which would replace it; give a "
                        "regular file's path");
        if (hop >= 40) throw Error(path + ": too many levels of symbolic links");
        char buf[PATH_MAX];
        const ssize_t n = ::readlink(p.c_str(), buf, sizeof buf - 1);
        if (n < 0) throw Error(path + ": cannot read the symbolic link '" + p + "' (" + std::strerror(errno) + ")");
        const std::string to(buf, size_t(n));
        p = !to.empty() && to[0] == '/' ? to : folder_of(p) + "/" + to;
    }
}

void check_output_paths(const std::vector<NamedPath>& inputs, const std::vector<NamedPath>& outputs) {
    std::vector<std::string> targets;
    for (const NamedPath& out : outputs) {
        if (out.path.empty()) throw Error(out.role + ": an empty path");
        std::string target;
        try {
            target = output_target(out.path);
        } catch (const Error& e) {
            throw Error(out.role + ": " + e.what());
        }
        const FileId oid = id_of(target);
        const std::string oabs = absolute_of(target);
        for (const NamedPath& in : inputs) {
            if (in.path.empty()) continue;
            const FileId iid = id_of(in.path);
            const bool same = (oid.exists && iid.exists && oid.dev == iid.dev && oid.ino == iid.ino) || oabs == absolute_of(in.path);
            if (same)
                throw Error(quoted(out) + " is also " + in.role + " ('" + in.path +
                            "'), an input of this command, which would overwrite it; "
                            "give another output path");
        }
        for (size_t k = 0; k < targets.size(); ++k) {
            const FileId kid = id_of(targets[k]);
            if (targets[k] == oabs || (oid.exists && kid.exists && oid.dev == kid.dev && oid.ino == kid.ino))
                throw Error(quoted(out) + " and " + quoted(outputs[k]) +
                            " name the same file: one output would be lost; give each its own path");
        }
        targets.push_back(oabs);
        probe_folder(folder_of(target), out);
    }
}

void check_output_folder(const NamedPath& folder) {
    if (folder.path.empty()) throw Error(folder.role + ": an empty path");
    std::string p = folder.path;
    while (p.size() > 1 && p.back() == '/')
        p.pop_back();
    struct stat st {};
    if (::stat(p.c_str(), &st) == 0) {
        if (!S_ISDIR(st.st_mode)) throw Error(quoted(folder) + " is " + kind_of(st.st_mode) + ", not a folder");
        probe_folder(p, folder);
        return;
    }
    // Not there yet: the nearest existing ancestor must be a folder that takes a new entry.
    std::string up = p;
    for (;;) {
        const std::string parent = folder_of(up);
        if (::stat(parent.c_str(), &st) == 0) {
            if (!S_ISDIR(st.st_mode)) throw Error(quoted(folder) + ": '" + parent + "' is not a folder");
            probe_folder(parent, folder);
            return;
        }
        if (parent == up || parent == "." || parent == "/") throw Error(quoted(folder) + ": no existing folder above it");
        up = parent;
    }
}

} // namespace tprobe
