// tprobe: the checks a command's output paths pass before any work starts.
//
// Every output reaches the disk through a temporary file renamed over its path (atomic: a failed
// command leaves the previous file as it was). That rules out three kinds of path, refused here
// with a message naming the option and the path:
//   - an output that is one of the command's inputs (`bake r.json -o r.json`): the same file
//     after symbolic links are followed (same device and inode), or the same path;
//   - two outputs of one command on one path (`export v.vdb -o x --atlas x`): one would be lost;
//   - a path that exists and is not a regular file (a device such as /dev/null, a FIFO, a socket,
//     a folder): the rename would replace it. A symbolic link is followed: the file it names is
//     written, and the link stays.
// and one more that would only fail after the work: the output's folder must exist and take a
// new file (checked by creating and removing an empty temporary there).
#pragma once

#include <string>
#include <vector>

namespace tprobe {

struct NamedPath {
    std::string path;
    std::string role; // how the user named it: "--output", "the scene", "--atlas", ...
};

// Throws tprobe::Error on the first output that breaks a rule above.
void check_output_paths(const std::vector<NamedPath>& inputs, const std::vector<NamedPath>& outputs);

// An output folder that may not exist yet (sweep -o DIR): it must be a folder if it exists, and
// otherwise its nearest existing ancestor must be a folder that takes new entries.
void check_output_folder(const NamedPath& folder);

// The file an output path names: `path` itself, or the end of its chain of symbolic links.
// Throws tprobe::Error if that file exists and is not a regular file, or the chain loops.
std::string output_target(const std::string& path);

} // namespace tprobe
