// The bake command's settings, options and summary, shared by `tprobe bake` (cmd_bake.cpp) and
// the cluster launcher `tprobe-mpi bake` (mpi/tprobe_mpi.cpp), which differ only in how the
// probes get traced.
#pragma once

#include "command.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/scene.hpp>

#include <functional>
#include <string>

namespace tprobe::cli {

struct BakeCommand {
    std::string scene_path, out, levels, shard;
    int level_ratio = 0; // 0: the scene's
    BakeOptions opt;
    bool quiet = false, denoise = false;
    DenoiseOptions dn;
};

// Registers every option of `bake` but --shard (which tprobe-mpi does not take).
void add_bake_options(CLI::App* cmd, BakeCommand* c, Common& common);

// How the probes get traced: fills the volume and returns true, or returns false in a process
// that does not write the volume (an MPI rank other than 0).
using Baker = std::function<bool(const Scene&, const BakeOptions&, ProbeVolume&, BakeStats&)>;

// Loads the scene with the command's overrides, bakes (or bakes a shard), denoises, writes, prints.
int run_bake(const BakeCommand& c, const Baker& baker);

void remove_checkpoint(const BakeOptions& opt); // the output is written: the checkpoint is spent
void print_bake_summary(const std::string& scene_path, const Scene& scene, const BakeOptions& opt, const ProbeVolume& vol,
                        const BakeStats& st, const DenoiseStats* dn, const std::string& out);

} // namespace tprobe::cli
