// A sampling profiler for the benchmarks: which loaded object the process's CPU time is spent in.
// SIGPROF fires every millisecond of process CPU time, or at the kernel's tick where that is
// coarser (setitimer's ITIMER_PROF, counted over all threads; the kernel delivers it to the
// thread whose time ran out). The handler records the interrupted instruction's address, and
// afterwards each address is attributed to the executable segment of the object that holds it
// (dl_iterate_phdr): the benchmark's executable (tprobe, linked statically), Embree, the C and
// maths libraries, or anything else. Time in the kernel is charged to the user instruction that
// entered it.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#if defined(__linux__) && (defined(__x86_64__) || defined(__aarch64__))
#define TPROBE_BENCH_PROFILER 1
#include <link.h>
#include <signal.h>
#include <sys/time.h>
#include <ucontext.h>
#endif

namespace bench {

struct ProfileSplit {
    std::uint64_t samples = 0;
    double embree = 0, tprobe = 0, libc = 0, other = 0; // shares of the samples
};

class SamplingProfiler {
  public:
    SamplingProfiler(std::size_t capacity = std::size_t(1) << 22) {
#ifdef TPROBE_BENCH_PROFILER
        pcs().assign(capacity, 0);
        count().store(0);
#else
        (void)capacity;
#endif
    }
    // Starts or resumes sampling, adding to the samples so far (false where this platform has no
    // profiler: then split() has no samples).
    bool resume() {
#ifdef TPROBE_BENCH_PROFILER
        struct sigaction sa;
        std::memset(&sa, 0, sizeof sa);
        sa.sa_sigaction = &on_sample;
        sa.sa_flags = SA_SIGINFO | SA_RESTART;
        sigemptyset(&sa.sa_mask);
        if (sigaction(SIGPROF, &sa, nullptr) != 0) return false;
        const itimerval every_ms{{0, 1000}, {0, 1000}};
        return setitimer(ITIMER_PROF, &every_ms, nullptr) == 0;
#else
        return false;
#endif
    }
    void stop() {
#ifdef TPROBE_BENCH_PROFILER
        const itimerval off{{0, 0}, {0, 0}};
        setitimer(ITIMER_PROF, &off, nullptr);
        signal(SIGPROF, SIG_IGN); // a signal still pending must not end the process
#endif
    }
    ProfileSplit split() const {
        ProfileSplit s;
#ifdef TPROBE_BENCH_PROFILER
        std::vector<Segment> segs;
        dl_iterate_phdr(&collect_segments, &segs);
        const std::size_t n = std::min(count().load(), pcs().size());
        std::uint64_t by[4] = {0, 0, 0, 0};
        for (std::size_t i = 0; i < n; ++i) {
            const std::uintptr_t pc = pcs()[i];
            int kind = 3;
            for (const Segment& g : segs)
                if (pc >= g.begin && pc < g.end) {
                    kind = g.kind;
                    break;
                }
            ++by[kind];
        }
        s.samples = n;
        if (n) {
            s.embree = double(by[0]) / double(n);
            s.tprobe = double(by[1]) / double(n);
            s.libc = double(by[2]) / double(n);
            s.other = double(by[3]) / double(n);
        }
#endif
        return s;
    }

  private:
#ifdef TPROBE_BENCH_PROFILER
    struct Segment {
        std::uintptr_t begin, end;
        int kind; // 0 Embree, 1 the executable, 2 libc/libm, 3 other
    };
    static std::vector<std::uintptr_t>& pcs() {
        static std::vector<std::uintptr_t> v;
        return v;
    }
    static std::atomic<std::size_t>& count() {
        static std::atomic<std::size_t> c{0};
        return c;
    }
    static void on_sample(int, siginfo_t*, void* context) {
        const auto* uc = static_cast<const ucontext_t*>(context);
#if defined(__x86_64__)
        const auto pc = std::uintptr_t(uc->uc_mcontext.gregs[REG_RIP]);
#else
        const auto pc = std::uintptr_t(uc->uc_mcontext.pc);
#endif
        const std::size_t i = count().fetch_add(1, std::memory_order_relaxed);
        if (i < pcs().size()) pcs()[i] = pc; // sized before the timer starts: no allocation here
    }
    static int collect_segments(dl_phdr_info* info, size_t, void* data) {
        auto& segs = *static_cast<std::vector<Segment>*>(data);
        const std::string name = info->dlpi_name ? info->dlpi_name : "";
        const std::string base = name.substr(name.find_last_of('/') == std::string::npos ? 0 : name.find_last_of('/') + 1);
        int kind = 3;
        if (name.empty())
            kind = 1; // the executable itself
        else if (base.rfind("libembree", 0) == 0)
            kind = 0;
        else if (base.rfind("libc.so", 0) == 0 || base.rfind("libm.so", 0) == 0 || base.rfind("libmvec", 0) == 0)
            kind = 2;
        for (int k = 0; k < info->dlpi_phnum; ++k) {
            const auto& ph = info->dlpi_phdr[k];
            if (ph.p_type == PT_LOAD && (ph.p_flags & PF_X))
                segs.push_back(
                    {std::uintptr_t(info->dlpi_addr + ph.p_vaddr), std::uintptr_t(info->dlpi_addr + ph.p_vaddr + ph.p_memsz), kind});
        }
        return 0;
    }
#endif
};

} // namespace bench
