// tprobe-mpi: the bake on a cluster, one MPI rank per node (or per socket), e.g.
//   mpirun -np 8 tprobe-mpi bake scene.json -o scene.vdb --checkpoint ckpt
// takes the options of `tprobe bake` (bake_command.hpp) and writes the volume a single-process
// bake writes, byte for byte, for any number of ranks (docs/cluster.md).
//
// Every rank loads the scene and places the probes (placement is deterministic). Rank 0 hands
// tiles (BakeOptions::tile_probes consecutive probes) out one at a time to whichever rank asks,
// traces tiles itself on a second thread, gathers every result and saves the checkpoints; then,
// level by level, finds the probes lighting-driven refinement adds and hands them out in batches
// the same way; finally it writes the volume and prints the summary. A rank that dies
// takes the job down (MPI's default); rank 0's last checkpoint holds every tile gathered until
// then, and the same command with --resume continues from it. Only rank 0's main thread calls MPI
// (MPI_THREAD_FUNNELED).
#include "../bake_command.hpp"
#include "../options.hpp"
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
#include <type_traits>
#include <unistd.h>
#include <vector>

namespace {

using namespace tprobe;

constexpr int kTagRequest = 1, kTagAssign = 2;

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

static_assert(std::is_trivially_copyable<ProbeRecord>::value, "refinement batches travel as raw records");

// Messages. A worker's request carries what it finished: {kind, id} then the results (kind 1: a
// tile's results from trace_tile, layers included; kind 2: a refinement batch's records, traced,
// then their layers from refinement_layers). An assignment is {kind, id} then, for kind 2, the
// batch's records to trace; kind 0 stops the worker.
enum Kind : long long { kNothing = 0, kTile = 1, kBatch = 2 };
struct Head {
    long long kind = kNothing, id = 0;
};

std::string message(Head h, const char* payload = nullptr, std::size_t bytes = 0) {
    std::string m(reinterpret_cast<const char*>(&h), sizeof h);
    if (bytes) m.append(payload, bytes);
    return m;
}

// Receives one message of `tag` from `source` (any) whatever its size.
std::string receive(int source, int tag, int* from) {
    MPI_Status st;
    MPI_Probe(source, tag, MPI_COMM_WORLD, &st);
    int bytes = 0;
    MPI_Get_count(&st, MPI_BYTE, &bytes);
    std::string m(std::size_t(bytes), '\0');
    MPI_Recv(m.data(), bytes, MPI_BYTE, st.MPI_SOURCE, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (m.size() < sizeof(Head)) throw Error("tprobe-mpi: a malformed message from rank " + std::to_string(st.MPI_SOURCE));
    if (from) *from = st.MPI_SOURCE;
    return m;
}

Head head_of(const std::string& m) {
    Head h;
    std::memcpy(&h, m.data(), sizeof h);
    return h;
}

void send(int rank, const std::string& m) {
    MPI_Send(m.data(), int(m.size()), MPI_BYTE, rank, kTagAssign, MPI_COMM_WORLD);
}

// Rank 0: runs phases of jobs (pass-1 tiles, then each refinement level's batches), each job
// handed to whichever worker asks or claimed by rank 0's own tracing thread.
class Coordinator {
  public:
    Coordinator(TiledBake& bake, int ranks, const BakeOptions& opt) : bake_(bake), ranks_(ranks), opt_(opt) {}

    // Jobs 0..count-1; assignment(j) is what a worker gets, local(j) does job j here, store(m)
    // takes a worker's finished job.
    template <typename Assign, typename Local, typename Store> void run(std::size_t count, Assign assignment, Local local, Store store) {
        std::atomic<std::size_t> next{0};
        std::atomic<bool> failed{false};
        std::string error;
        std::thread here([&] {
            try {
                const auto start = std::chrono::steady_clock::now();
                for (std::size_t j; (j = next++) < count;) {
                    local(j);
                    if (test_exit_due(0, start)) _exit(3);
                }
            } catch (const std::exception& e) {
                error = e.what();
                failed.store(true);
            }
        });
        std::size_t outstanding = 0;
        auto give = [&](int rank) {
            const std::size_t j = next++;
            if (j >= count) return false;
            send(rank, assignment(j));
            ++outstanding;
            return true;
        };
        while (!idle_.empty() && give(idle_.back()))
            idle_.pop_back();
        auto last_save = std::chrono::steady_clock::now();
        while (!failed.load() && (next.load() < count || outstanding > 0)) {
            int ready = 0;
            MPI_Iprobe(MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &ready, MPI_STATUS_IGNORE);
            const auto now = std::chrono::steady_clock::now();
            if (checkpointing_ && std::chrono::duration<double>(now - last_save).count() >= opt_.checkpoint_seconds) {
                bake_.save_checkpoint();
                last_save = now;
            }
            if (!ready) {
                std::this_thread::sleep_for(std::chrono::microseconds(200));
                continue;
            }
            int from = 0;
            const std::string m = receive(MPI_ANY_SOURCE, kTagRequest, &from);
            if (head_of(m).kind != kNothing) store(m), --outstanding;
            if (!give(from)) idle_.push_back(from);
        }
        here.join();
        if (failed.load()) throw Error("tprobe-mpi: rank 0: " + error);
    }

    // Every worker's last request answered with a stop.
    void stop_workers() {
        std::vector<char> stopped(std::size_t(ranks_), 0);
        for (int r : idle_)
            send(r, message(Head{})), stopped[std::size_t(r)] = 1;
        for (int r = 1; r < ranks_; ++r)
            if (!stopped[std::size_t(r)]) {
                receive(r, kTagRequest, nullptr); // its first request, not yet read
                send(r, message(Head{}));
            }
        idle_.clear();
    }

    void checkpointing(bool on) { checkpointing_ = on && !opt_.checkpoint_dir.empty(); }

  private:
    TiledBake& bake_;
    int ranks_;
    const BakeOptions& opt_;
    std::vector<int> idle_; // workers waiting for a job
    bool checkpointing_ = false;
};

void coordinate(TiledBake& bake, int ranks, const BakeOptions& opt, BakeStats& stats) {
    Coordinator co(bake, ranks, opt);
    std::vector<std::uint64_t> todo;
    for (std::uint64_t t = 0; t < bake.tile_count(); ++t)
        if (!bake.tile_done(t)) todo.push_back(t);
    co.checkpointing(true);
    co.run(
        todo.size(),
        [&](std::size_t j) {
            return message(Head{kTile, (long long)todo[j]});
        },
        [&](std::size_t j) { bake.trace_tile(todo[j]); },
        [&](const std::string& m) { bake.store_tile(std::uint64_t(head_of(m).id), m.substr(sizeof(Head))); });
    co.checkpointing(false);
    if (!opt.checkpoint_dir.empty() && bake.refinement_top() > 0) bake.save_checkpoint(); // a crash while refining resumes here
    // Refinement: rank 0 finds each level's new probes, every rank traces batches of them.
    const std::size_t batch = opt.tile_probes;
    for (int level = bake.refinement_top(); level >= 1; --level) {
        std::vector<ProbeRecord> add = bake.refinement_candidates(level);
        const std::size_t jobs = (add.size() + batch - 1) / batch;
        auto range = [&](std::size_t j) { return std::min(batch, add.size() - j * batch); };
        // A worker's batch's layers, stored once every batch is back: storing them gives the probes
        // slots of the volume, which must not grow while rank 0's own batches are traced into it.
        std::vector<std::string> remote_layers(jobs);
        std::vector<char> remote(jobs, 0);
        co.run(
            jobs,
            [&](std::size_t j) {
                return message(Head{kBatch, (long long)j}, reinterpret_cast<const char*>(&add[j * batch]), range(j) * sizeof(ProbeRecord));
            },
            [&](std::size_t j) { bake.estimate(&add[j * batch], range(j)); },
            [&](const std::string& m) {
                const std::size_t j = std::size_t(head_of(m).id);
                if (j >= jobs || m.size() < sizeof(Head) + range(j) * sizeof(ProbeRecord))
                    throw Error("tprobe-mpi: a malformed refinement batch");
                std::memcpy(static_cast<void*>(&add[j * batch]), m.data() + sizeof(Head), range(j) * sizeof(ProbeRecord));
                remote_layers[j] = m.substr(sizeof(Head) + range(j) * sizeof(ProbeRecord));
                remote[j] = 1;
            });
        for (std::size_t j = 0; j < jobs; ++j)
            if (remote[j]) bake.store_refinement_layers(&add[j * batch], range(j), remote_layers[j]);
        bake.add_refined(level, add, stats);
    }
    co.stop_workers();
}

// Ranks 1..N-1: ask for a job, do it, send its results with the next request.
void work(TiledBake& bake, int rank) {
    std::string reply = message(Head{});
    const auto start = std::chrono::steady_clock::now();
    for (;;) {
        MPI_Send(reply.data(), int(reply.size()), MPI_BYTE, 0, kTagRequest, MPI_COMM_WORLD);
        std::string m = receive(0, kTagAssign, nullptr);
        const Head h = head_of(m);
        if (h.kind == kNothing) return;
        if (h.kind == kTile) {
            reply = message(h) + bake.trace_tile(std::uint64_t(h.id));
        } else {
            const std::size_t n = (m.size() - sizeof(Head)) / sizeof(ProbeRecord);
            std::vector<ProbeRecord> probes(n);
            std::memcpy(static_cast<void*>(probes.data()), m.data() + sizeof(Head), n * sizeof(ProbeRecord));
            bake.estimate(probes.data(), n);
            reply = message(h, reinterpret_cast<const char*>(probes.data()), n * sizeof(ProbeRecord)) +
                    bake.refinement_layers(probes.data(), n);
        }
        if (test_exit_due(rank, start)) _exit(3);
    }
}

bool bake_over_mpi(const Scene& scene, const BakeOptions& opt, ProbeVolume& vol, BakeStats& stats, int rank, int ranks) {
    TiledBake bake(scene, opt, stats);
    // Every rank must be baking the same thing: the same scene file and settings everywhere (the
    // key names the layers too, whose group names make it long: its length goes first).
    const std::string& key = bake.key();
    unsigned long long root_size = key.size();
    MPI_Bcast(&root_size, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
    std::string root_key = key;
    root_key.resize(std::size_t(root_size), '\0');
    MPI_Bcast(root_key.data(), int(root_key.size()), MPI_CHAR, 0, MPI_COMM_WORLD);
    if (root_key != key)
        throw Error("tprobe-mpi: rank " + std::to_string(rank) + " is baking " + key + " but rank 0 " + root_key +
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
    coordinate(bake, ranks, opt, stats);
    MPI_Reduce(&rays, &others, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, 0, MPI_COMM_WORLD);
    stats.seconds_trace = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    vol = bake.finish(stats, /*refine=*/false); // refined above, over every rank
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
    CLI::App app{"tprobe-mpi: tprobe's bake over MPI ranks (mpirun -np N tprobe-mpi bake ...; see docs/cluster.md)", "tprobe-mpi"};
    app.require_subcommand(1);
    app.set_version_flag("--version", std::string("tprobe-mpi ") + tool_version());
    cli::Common common;
    app.add_option("--threads", common.threads, "worker threads per rank (default: all cores)")->check(cli::whole_in(0, 4096));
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
        status = rank == 0 ? (app.exit(e) == 0 ? 0 : 1) : 1;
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
