// tprobe-mpi: the bake on a cluster, one MPI rank per node (or per socket), e.g.
//   mpirun -np 8 tprobe-mpi bake scene.json -o scene.vdb --checkpoint ckpt
// takes the options of `tprobe bake` (bake_command.hpp) and writes the volume a single-process
// bake writes, byte for byte, for any number of ranks (docs/cluster.md).
//
// Every rank loads the scene and places the probes (placement is deterministic and cheap next to
// tracing). Rank 0 hands tiles (BakeOptions::tile_probes consecutive probes) out one at a time to
// whichever rank asks, traces tiles itself on a second thread, gathers every result, saves the
// checkpoints, and finally refines, writes the volume and prints the summary. A rank that dies
// takes the job down (MPI's default); rank 0's last checkpoint holds every tile gathered until
// then, and the same command with --resume continues from it. Only rank 0's main thread calls MPI
// (MPI_THREAD_FUNNELED).
#include "../bake_command.hpp"
#include "../print.hpp"

#include <tprobe/error.hpp>
#include <tprobe/threads.hpp>
#include <tprobe/version.hpp>

#include <CLI/CLI.hpp>
#include <mpi.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

namespace {

using namespace tprobe;

constexpr int kTagRequest = 1, kTagAssign = 2;
constexpr long long kNoTile = -1;

// Fault injection for the tests (tests/test_cluster.cpp): TPROBE_MPI_TEST_EXIT="R:S" makes rank R
// exit abruptly, without a word to the others, at its first tile boundary S seconds or more into
// tracing: a node lost mid-bake.
bool test_exit_due(int rank, std::chrono::steady_clock::time_point start) {
    static const char* s = std::getenv("TPROBE_MPI_TEST_EXIT");
    int r = -1;
    double after = 0;
    return s && std::sscanf(s, "%d:%lf", &r, &after) == 2 && r == rank &&
           std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= after;
}

// The tiles still to trace, claimed by rank 0's own worker and handed to the others.
class TileQueue {
  public:
    explicit TileQueue(const TiledBake& bake) {
        for (std::uint64_t t = 0; t < bake.tile_count(); ++t)
            if (!bake.tile_done(t)) todo_.push_back(t);
    }
    long long claim() {
        std::lock_guard<std::mutex> lock(mu_);
        return next_ < todo_.size() ? (long long)todo_[next_++] : kNoTile;
    }

  private:
    std::mutex mu_;
    std::vector<std::uint64_t> todo_;
    std::size_t next_ = 0;
};

// Rank 0: serves tile requests on this thread, traces on another. Returns once every tile is in.
void coordinate(TiledBake& bake, int ranks, const BakeOptions& opt) {
    TileQueue queue(bake);
    std::atomic<bool> local_failed{false};
    std::string local_error;
    std::thread local([&] {
        try {
            const auto start = std::chrono::steady_clock::now();
            for (long long t; (t = queue.claim()) != kNoTile;) {
                bake.trace_tile(std::uint64_t(t));
                if (test_exit_due(0, start)) _exit(3);
            }
        } catch (const std::exception& e) {
            local_error = e.what();
            local_failed.store(true);
        }
    });
    auto last_save = std::chrono::steady_clock::now(), last_progress = last_save;
    int active = ranks - 1;
    std::vector<char> buf;
    while (active > 0) {
        int ready = 0;
        MPI_Status st;
        MPI_Iprobe(MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &ready, &st);
        const auto now = std::chrono::steady_clock::now();
        if (!opt.checkpoint_dir.empty() && std::chrono::duration<double>(now - last_save).count() >= opt.checkpoint_seconds) {
            bake.save_checkpoint();
            last_save = now;
        }
        if (opt.progress && std::chrono::duration<double>(now - last_progress).count() >= 0.25) last_progress = now;
        if (local_failed.load()) break;
        if (!ready) {
            std::this_thread::sleep_for(std::chrono::microseconds(500));
            continue;
        }
        int bytes = 0;
        MPI_Get_count(&st, MPI_BYTE, &bytes);
        buf.resize(std::size_t(bytes));
        MPI_Recv(buf.data(), bytes, MPI_BYTE, st.MPI_SOURCE, kTagRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        long long done_tile = kNoTile;
        if (buf.size() < sizeof done_tile) throw Error("tprobe-mpi: a malformed message from rank " + std::to_string(st.MPI_SOURCE));
        std::memcpy(&done_tile, buf.data(), sizeof done_tile);
        if (done_tile != kNoTile) bake.store_tile(std::uint64_t(done_tile), std::string(buf.data() + sizeof done_tile, buf.size() - sizeof done_tile));
        long long next = queue.claim();
        MPI_Send(&next, 1, MPI_LONG_LONG, st.MPI_SOURCE, kTagAssign, MPI_COMM_WORLD);
        if (next == kNoTile) --active;
    }
    local.join();
    if (local_failed.load()) throw Error("tprobe-mpi: rank 0: " + local_error);
}

// Ranks 1..N-1: ask for a tile, trace it, send its results with the next request.
void work(TiledBake& bake, int rank) {
    std::string msg(sizeof(long long), '\0');
    long long done_tile = kNoTile;
    const auto start = std::chrono::steady_clock::now();
    for (;;) {
        std::memcpy(msg.data(), &done_tile, sizeof done_tile);
        MPI_Send(msg.data(), int(msg.size()), MPI_BYTE, 0, kTagRequest, MPI_COMM_WORLD);
        long long t = kNoTile;
        MPI_Recv(&t, 1, MPI_LONG_LONG, 0, kTagAssign, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        if (t == kNoTile) return;
        const std::string results = bake.trace_tile(std::uint64_t(t));
        if (test_exit_due(rank, start)) _exit(3);
        msg.resize(sizeof(long long));
        msg += results;
        done_tile = t;
    }
}

bool bake_over_mpi(const Scene& scene, const BakeOptions& opt, ProbeVolume& vol, BakeStats& stats, int rank, int ranks) {
    TiledBake bake(scene, opt, stats);
    // Every rank must be baking the same thing: the same scene file and settings everywhere.
    std::string key = bake.key();
    key.resize(512, '\0');
    std::string root_key = key;
    MPI_Bcast(root_key.data(), int(root_key.size()), MPI_CHAR, 0, MPI_COMM_WORLD);
    if (root_key != key)
        throw Error("tprobe-mpi: rank " + std::to_string(rank) + " is baking " + bake.key() + " but rank 0 " + root_key.c_str() +
                    ": every rank needs the same scene file and options");
    unsigned long long rays = 0, others = 0; // the rays every rank traced, for the summary
    if (rank != 0) {
        work(bake, rank);
        rays = bake.rays_traced();
        MPI_Reduce(&rays, &others, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, 0, MPI_COMM_WORLD);
        return false;
    }
    if (opt.resume) stats.resumed_probes = bake.resume();
    const auto t0 = std::chrono::steady_clock::now();
    coordinate(bake, ranks, opt);
    MPI_Reduce(&rays, &others, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, 0, MPI_COMM_WORLD);
    stats.seconds_trace = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    vol = bake.finish(stats);
    stats.rays_traced += others;
    return true;
}

} // namespace

int main(int argc, char** argv) {
    int provided = 0;
    MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
    int rank = 0, ranks = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    CLI::App app{"tprobe-mpi: tprobe's bake over MPI ranks (mpirun -np N tprobe-mpi bake ...; see docs/cluster.md)"};
    app.require_subcommand(1);
    app.set_version_flag("--version", std::string("tprobe-mpi ") + tool_version());
    cli::Common common;
    app.add_option("--threads", common.threads, "worker threads per rank (default: all cores)")->check(CLI::NonNegativeNumber);
    auto c = std::make_shared<cli::BakeCommand>();
    CLI::App* cmd = app.add_subcommand("bake", "bake a scene's probes into a .vdb volume, tiles shared among the MPI ranks");
    cli::add_bake_options(cmd, c.get(), common);
    int status = 0;
    try {
        app.parse(argc, argv);
        if (provided < MPI_THREAD_FUNNELED) throw Error("tprobe-mpi: the MPI library does not support threads (MPI_THREAD_FUNNELED)");
        const ThreadLimit limit(common.threads);
        if (rank != 0) c->quiet = true;
        status = cli::run_bake(*c, [&](const Scene& scene, const BakeOptions& opt, ProbeVolume& vol, BakeStats& st) {
            return bake_over_mpi(scene, opt, vol, st, rank, ranks);
        });
        if (rank == 0 && !c->quiet) std::printf("ranks      %d\n", ranks);
    } catch (const CLI::ParseError& e) {
        status = rank == 0 ? app.exit(e) : 1;
        if (e.get_exit_code() == 0) {
            MPI_Finalize();
            return 0;
        }
        MPI_Abort(MPI_COMM_WORLD, status);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tprobe-mpi: rank %d: %s\n", rank, e.what());
        MPI_Abort(MPI_COMM_WORLD, 1); // the other ranks would wait for this one forever
    }
    MPI_Finalize();
    return status;
}
