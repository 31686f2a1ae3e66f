// topomatch/voxelize.h — mesh → sparse signed distance grid (the first pipeline stage).
//
// voxelize() turns a triangle mesh into an OpenVDB FloatGrid level set `sdf` (GRID_LEVEL_SET,
// world units unless the shape is tiny or huge (see `unit`), negative inside): a narrow band of
// `band` voxels on either side of the surface, inactive beyond it (−background inside), as
// Houdini and Blender expect of a level set, and a BoolGrid `interior` of every voxel inside.
// Open meshes (scans, TOPKIDS) are closed first by capping every boundary loop, so the inside
// is found by OpenVDB's flood fill without leaking through holes; self-intersecting closed
// meshes give the union of their volumes. It also measures the maximal radius rho (the largest
// distance from an interior voxel centre to the mesh), which the field of both sides uses,
// without filling the interior: an exact squared-distance transform of the interior mask bounds
// every voxel's distance to within two voxels, and the few voxels that can hold the maximum get
// their exact distance to the mesh's surface triangles (a k-d tree of their centroids; the
// triangles a self-intersecting mesh leaves inside the solid are no surface and are skipped).
//
// The voxel size is either given or chosen so that the interior holds about `target_voxels`
// voxels (h = cbrt(volume / N)).
//
//   topomatch::VoxelizeOptions opt; opt.target_voxels = 2000000;
//   topomatch::Voxelization vox = topomatch::voxelize(mesh, opt);
//   double rho = vox.rho;
#pragma once

#include "topomatch/defaults.h"
#include "topomatch/mesh.h"

#include <openvdb/openvdb.h>

#include <cstddef>

namespace topomatch {

struct VoxelizeOptions {
    double voxel_size = 0.0;            ///< world units; 0 = derive from target_voxels
    std::size_t target_voxels = defaults::voxels; ///< interior voxels wanted when voxel_size is 0
    int band = 3;                       ///< voxels of distance kept on each side of the surface
    bool cap_holes = true;              ///< close boundary loops before voxelizing
    /// Refuse (InputError) before voxelizing when about kVoxelizeBytesPerVoxel per interior
    /// voxel, plus 4 bytes per voxel of the bounding box (the distance transform), would exceed
    /// this many bytes; 0 = no limit.
    std::size_t max_memory = 0;
};

/// Peak memory of voxelizing per interior voxel, rounded up from the 8M-voxel ball.
constexpr std::size_t kVoxelizeBytesPerVoxel = 80;

struct Voxelization {
    /// Narrow-band level set. Its transform and values are in grid units: world = unit × grid
    /// (unit is 1 unless the voxels are tiny or huge, see gridUnit).
    openvdb::FloatGrid::Ptr sdf;
    /// Every voxel inside the surface (sdf < 0), as voxels (no tiles), with sdf's transform.
    openvdb::BoolGrid::Ptr interior;
    double unit = 1.0;                  ///< world units per grid unit, a power of two
    double voxel_size = 0.0;            ///< world units
    std::size_t interior_voxels = 0;    ///< voxels with sdf < 0
    double rho = 0.0;                   ///< maximal radius: the largest distance of an interior voxel centre to the mesh, world units
    double mesh_volume = 0.0;           ///< |signed volume| of the (capped) mesh
    std::size_t capped_holes = 0;       ///< boundary loops closed before voxelizing
};

/// The grid unit for voxels of about this world size: 1 when it lies in [2^-8, 2^10], otherwise
/// the power of two nearest to it, so that grid voxels are about 1 (OpenVDB cannot represent
/// voxels below about 1.4e-5, and float fields want values near 1). voxelize() calls it with the
/// given voxel size, or with extent / 128.
double gridUnit(double voxelSize);

/// Voxel size giving about `target` interior voxels for this mesh; 0 when its faces enclose no
/// volume (InputError for a target of 0).
double voxelSizeForTarget(const Mesh& mesh, std::size_t target);

/// Mesh → narrow-band level set, interior mask and maximal radius. Throws InputError for
/// meshes without volume.
Voxelization voxelize(const Mesh& mesh, const VoxelizeOptions& options = {});

/// The interior voxels of a level set (sdf < 0, tiles included) as a BoolGrid of voxels.
openvdb::BoolGrid::Ptr interiorMask(const openvdb::FloatGrid& sdf);

/// Surface {value = iso} of any scalar grid, with inside = value > iso, faces outward
/// (OpenVDB's volumeToMesh at adaptivity 0; levels.cpp). For a level set pass its negation's
/// convention: use `insideBelow = true`. Vertices are in world units: unit × the grid's
/// transform (Field::unit).
Mesh meshIsosurface(const openvdb::FloatGrid& grid, double iso, bool insideBelow = false, double unit = 1.0);

} // namespace topomatch
