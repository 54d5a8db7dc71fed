// tprobe: sparse probe placement ("model only what the scene requires").
// Candidates are the voxels of an OpenVDB narrow band within `band` spacings of any triangle
// (openvdb::tools::meshToUnsignedDistanceField: cost and memory follow the surface, never the
// bounding box). Each candidate then casts placement rays: one that sees too many back faces of
// one-sided surfaces is inside a solid or behind a wall; it is moved through the nearest such back
// face if that is within max_offset spacings (virtual offset), else marked invalid. The winding of
// a two-sided surface is inferred, not trusted: a part (scene object, OBJ shape, glTF primitive)
// whose back side is enclosed (a slab, a box) keeps its winding; a two-sided sheet faces the side
// where the rest of the scene is (the inside of a room), is open on both sides when both sides have
// scene (a wall between two rooms), and keeps its winding when neither has (a ground plane under
// open sky). So flipping a two-sided wall of a room changes nothing; a room closed on every side
// and wound to face out reads as a solid. A valid probe too close to a surface is pushed off it
// (off a two-sided sheet it lies on, to the sheet's open side). Finally each probe records which
// of its 26 neighbours it can see, and how far it sees along each of their directions.
#pragma once

#include "tprobe/bake.hpp"
#include "tprobe/probe_volume.hpp"
#include "tprobe/scene.hpp"
#include "trace/tracer.hpp"

#include <cstdint>

namespace tprobe {

// Spacing to use: the scene's, else the scene's diagonal / 16.
double choose_spacing(const Scene& scene);

// Levels to place: probes.levels, or for "auto" enough that filling the bounds [lo, hi] at the
// coarsest spacing costs at most 2% of level 0's candidates (or 64 probes).
int choose_levels(const Scene& scene, std::uint64_t level0_candidates, const Vec3d& lo, const Vec3d& hi, double h);

// Level 0: the grid points within probes.band spacings of a surface. Each coarser level (spacing
// times probes.level_ratio) covers the cells of the bounds that the finer levels cannot answer
// alone, within one of its cells of the finer level's probes; the top level covers the rest of the
// bounds. Every candidate then gets the validity test and virtual offset at its level's spacing.
// Returns the probes (payload empty), by level; stats.levels counts the levels that hold probes. Throws tprobe::Error before allocating
// when the estimated probe count exceeds max_probes, naming the estimate and the largest spacing that fits.
std::vector<ProbeRecord> place_probes(const Scene& scene, const Tracer& tracer, double spacing, std::uint64_t seed,
                                      std::uint64_t max_probes, PlacementStats& stats);

// Early rejection at level 0. A candidate whose closest triangle (the narrow band's polygon index)
// shows it its back side, as placement reads the triangle's winding, and whose distance to every
// surface rules out a virtual offset (distance + max(clearance, ray offset) > max_offset spacings:
// the distance is exact below 0.85 spacings, where OpenVDB voxelizes every triangle, and a lower
// bound beyond) casts its placement rays nearest the direction of that triangle first, and stops
// as soon as enough of them hit back faces to make it invalid. Such a candidate could only have
// come out invalid, unmoved and unrelocated, and it is recorded so (placed: the coarser levels see
// it as before); only its backface fraction is the lower bound that stopped it (the fewest
// back-face hits above backface_threshold). Any other candidate, and one whose ordered rays turn
// out not to be enough, goes through the full test. So validity, positions, offsets and every
// valid probe are the same with or without it.
struct PlacementControl {
    bool early_reject = true;
};
// What placement did, for tests and measurements: level-0 candidates tried by the early
// rejection, rejected by it, and placement rays cast over all levels (64 per full test pass).
struct PlacementCounts {
    std::uint64_t early_tried = 0, early_rejected = 0, placement_rays = 0;
};
std::vector<ProbeRecord> place_probes(const Scene& scene, const Tracer& tracer, double spacing, std::uint64_t seed,
                                      std::uint64_t max_probes, PlacementStats& stats, const PlacementControl& control,
                                      PlacementCounts* counts = nullptr);

// Lighting-driven refinement of one level (>= 1) of a traced volume: for each of its cells whose 8
// corners are valid probes of at least 16 samples with luma spreading by more than `threshold`
// ((max Y - min Y) / max Y) and by more than 3 standard errors of that difference (noise alone
// never refines: a 1-ray preview bake adds nothing),
// the lattice points of the next finer level inside the cell ((r + 1)^3 of them) that the volume
// lacks and that lie at least 1.3 of their spacings from every surface, validity-tested and offset
// like every candidate at their level's spacing (payload empty). So the cells that lookups on
// surfaces read stay as they were, and in open space a refined cell finds the finer level complete
// inside it; around it the finer level's presence falls off over one of its cells, so the
// hand-over stays seamless. The
// result depends only on the volume's probes and the scene, so it is the same for any thread count.
std::vector<ProbeRecord> refinement_probes(const Scene& scene, const Tracer& tracer, const ProbeVolume& vol, int level, double threshold,
                                           std::uint64_t seed);

// Sets ProbeRecord::visibility from segments between neighbouring probes' final positions, and
// ProbeRecord::free (the lookups' visibility data, visibility.hpp) from the 26 neighbour
// directions traced from each valid probe's final position.
void compute_visibility(ProbeVolume& vol, const Tracer& tracer);
// The same for probe n alone (its neighbours' positions and validity as they are now).
void compute_visibility(ProbeVolume& vol, const Tracer& tracer, std::size_t n);

} // namespace tprobe
