// topomatch/field.h — the curvature-sensitive distance field v (design §2), deflation or inflation.
//
// solveField() solves  -Δv + v/ρ² = 1/ρ²  with v = 0 on the surface, on the voxels of one side
// of a Voxelization: the interior (Side::Inner, deflation) or the exterior inside the shape's
// bounding box grown by `padding` × its largest extent (Side::Outer, inflation, zero-flux
// Neumann on the box). The 7-point stencil is assembled once on a flat index of the active
// voxels; neighbours across the surface carry the Dirichlet condition at the sub-voxel crossing
// θ = φ_i/(φ_i − φ_j) read from the level set (ghost-fluid, symmetric). The SPD system is solved
// by conjugate gradients preconditioned with a geometric multigrid V-cycle (Solver::Multigrid, the
// default) or with Jacobi, parallel with TBB and deterministic for any thread count (reductions
// go through fixed-size blocks summed in order).
//
//   topomatch::Field f = topomatch::solveField(vox, {topomatch::Side::Inner});
//   // f.density: v on the domain voxels (fog volume), f.vmax, f.iterations, f.residual
#pragma once

#include "topomatch/defaults.h"
#include "topomatch/voxelize.h"

#include <functional>
#include <string>

namespace topomatch {

/// Preconditioner of the conjugate-gradient solve.
enum class Solver { Multigrid, Jacobi };

/// "multigrid" or "jacobi".
const char* solverName(Solver solver);
/// The solver called `name`: InputError "NAME: expected multigrid or jacobi" for another.
Solver parseSolver(const std::string& name);

struct FieldOptions {
    Side side = Side::Inner;
    double padding = defaults::padding;     ///< outer side: box margin as a fraction of the largest extent
    double tolerance = defaults::tolerance; ///< relative residual |b - Av| / |b|
    int max_iterations = 20000;
    Solver solver = Solver::Multigrid;
    /// Refuse (InputError) before allocating when the solve would need more than this many
    /// bytes (estimated at kFieldBytesPerVoxel per unknown); 0 = no limit.
    std::size_t max_memory = 0;
    /// Called now and then with (iteration, relative residual); may be empty.
    std::function<void(int, double)> on_iteration;
};

/// Peak memory of the field stage per unknown, measured: 122–137 B on the ball (8M inner),
/// teapot 379 (8.9M outer) and woman 16 (37.6M outer); rounded up.
constexpr std::size_t kFieldBytesPerVoxel = 150;

/// Memory this machine can still give: MemAvailable of /proc/meminfo (0 if unknown).
std::size_t availableMemory();

struct Field {
    Side side = Side::Inner;
    double unit = 1.0;              ///< world units per grid unit (Voxelization::unit)
    double voxel_size = 0.0;        ///< world units, as rho
    double rho = 0.0;
    double vmax = 0.0;
    std::size_t active_voxels = 0;  ///< unknowns of the solve (voxels of the domain)
    int iterations = 0;
    double residual = 0.0;          ///< final relative residual
    Solver solver = Solver::Multigrid;
    int multigrid_levels = 1;       ///< levels of the multigrid hierarchy (1 for Jacobi)
    openvdb::FloatGrid::Ptr sdf;    ///< the level set of the input (shared with the Voxelization)
    openvdb::FloatGrid::Ptr density;///< v on the domain voxels, background 0, GRID_FOG_VOLUME
};

/// World position of the centre of voxel (0, 0, 0) of the field's grids: voxel ijk lies at
/// origin + voxel_size × ijk. voxelize() puts it at the centre of the mesh's bounding box.
Eigen::Vector3d fieldOrigin(const Field& field);

/// Solves the field on one side of the voxelized shape.
Field solveField(const Voxelization& vox, const FieldOptions& options = {});

/// What checkPreconditioner() measures of the multigrid V-cycle M on random vectors u, v.
struct PreconditionerCheck {
    double asymmetry = 0.0;      ///< max |u·Mv − v·Mu| / sqrt(u·Mu · v·Mv); 0 for symmetric M
    double min_rayleigh = 0.0;   ///< min u·Mu / u·u; > 0 for positive definite M
    int levels = 0;
};

/// Diagnostic for tests and benchmarks: CG needs a symmetric positive definite preconditioner,
/// and a defect there shows only as slow convergence on some grids.
PreconditionerCheck checkPreconditioner(const Voxelization& vox, const FieldOptions& options, int samples = 4);

/// Writes FIELD.vdb: grids `sdf` (level set) and `density` (v, fog volume), with metadata
/// rho, vmax, side, voxel_size, unit (on the file and on the density grid). Atomic.
void writeField(const std::string& path, const Field& field);

/// Reads a file written by writeField; throws InputError naming the file and the problem.
Field readField(const std::string& path);

} // namespace topomatch
