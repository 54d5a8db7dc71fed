#!/usr/bin/env python3
# Groups a `perf record` profile of a bake by what the functions do (docs/measurements.md,
# "Where tprobe's time goes"):  python3 bench/profile_groups.py PERF.data
import re, subprocess, sys
data = sys.argv[1]
out = subprocess.run(["perf","report","-i",data,"--no-children","--sort","dso,sym","--stdio"],capture_output=True,text=True).stdout
cats = [
 ("Embree", lambda d,s: "embree" in d),
 ("kernel", lambda d,s: "kernel" in d),
 ("environment (picks, texels, escapes)", lambda d,s: re.search(r"EnvironmentLight|atan|acos|finish_escape|escaped", s)),
 ("accumulation (T-vector, SH L2, variances, emitter variate)", lambda d,s: re.search(r"add_sample|add_probe_sample|EmitterBatch|finish\b|Welford", s)),
 ("light sampling (emitters, delta lights)", lambda d,s: re.search(r"sample_emitter|sample_probe_emitter|direct_light|queue_probe_samples|queue_probe_emitter_samples|probe_emitters|Spherical", s)),
 ("vertex shading (shade, BSDF, albedo, hit point)", lambda d,s: re.search(r"::shade|DiffuseVertices|continue_path|surface_albedo|hit_point|Glossy|spawn|sincos|cosine", s)),
 ("sample set-up (streams, directions, paths added)", lambda d,s: re.search(r"trace_round|DirectionSampler|ProbeWavefront::add|ProbeWavefront::run|Rng|fibonacci|_M_default_append|emplace_back|memset|memmove|memcpy", s)),
 ("ray queues (stream fill, shadow queues)", lambda d,s: re.search(r"intersect_many|occluded_many|queue_shadow|resolve_shadows|finish_paths|prefetch", s)),
]
tot = {}
total = 0.0
for line in out.splitlines():
    m = re.match(r"\s+([0-9.]+)%\s+(\S+)\s+\[(.)\]\s+(.*)", line)
    if not m: continue
    pct, dso, _, sym = float(m.group(1)), m.group(2), m.group(3), m.group(4)
    total += pct
    for name, f in cats:
        if f(dso, sym):
            tot[name] = tot.get(name, 0) + pct; break
    else:
        tot["other (" + dso + ")"] = tot.get("other (" + dso + ")", 0) + pct
for k, v in sorted(tot.items(), key=lambda kv: -kv[1]):
    if v >= 0.5: print("%5.1f%%  %s" % (v, k))
