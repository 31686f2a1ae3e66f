// Mesh → narrow-band level set with a filled interior (OpenVDB meshToVolume).
#include "topomatch/voxelize.h"
#include "topomatch/io.h"

#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/parallel_reduce.h>

#include <cmath>
#include <cstdio>
#include <limits>

namespace topomatch {
namespace {

struct Count {
    std::size_t interior = 0;
    float minValue = std::numeric_limits<float>::max();
};

Count countInterior(const openvdb::FloatTree& tree) {
    openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(tree);
    // Integer count and a min: both exact and order-independent, so the reduction is deterministic.
    return tbb::parallel_reduce(
        leaves.leafRange(), Count{},
        [](const auto& range, Count c) {
            for (auto leaf = range.begin(); leaf; ++leaf)
                for (auto it = leaf->cbeginValueOn(); it; ++it)
                    if (*it < 0.f) {
                        ++c.interior;
                        c.minValue = std::min(c.minValue, *it);
                    }
            return c;
        },
        [](Count a, const Count& b) {
            a.interior += b.interior;
            a.minValue = std::min(a.minValue, b.minValue);
            return a;
        });
}

openvdb::FloatGrid::Ptr levelSet(const Mesh& mesh, const Eigen::Vector3d& origin, double h, int exBand) {
    // Points relative to `origin` keep float precision for meshes far from the world origin;
    // the grid's transform carries the offset back.
    std::vector<openvdb::Vec3s> pts(mesh.vertices.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
        const Eigen::Vector3d p = mesh.vertices[i] - origin;
        pts[i] = openvdb::Vec3s(float(p.x()), float(p.y()), float(p.z()));
    }
    std::vector<openvdb::Vec3I> tris(mesh.faces.size());
    for (std::size_t f = 0; f < tris.size(); ++f)
        tris[f] = openvdb::Vec3I(mesh.faces[f][0], mesh.faces[f][1], mesh.faces[f][2]);
    auto xf = openvdb::math::Transform::createLinearTransform(h);
    auto grid = openvdb::tools::meshToSignedDistanceField<openvdb::FloatGrid>(
        *xf, pts, tris, {}, float(exBand), std::numeric_limits<float>::max());
    // Work in world units: the tools return distances in world units already; move the grid.
    grid->transform().postTranslate(openvdb::Vec3d(origin.x(), origin.y(), origin.z()));
    grid->tree().voxelizeActiveTiles();
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName("sdf");
    return grid;
}

} // namespace

double gridUnit(double voxelSize) {
    if (!(voxelSize > 0.0) || !std::isfinite(voxelSize)) return 1.0;
    if (voxelSize >= 0x1p-8 && voxelSize <= 0x1p10) return 1.0;
    return std::exp2(std::round(std::log2(voxelSize)));
}

double voxelSizeForTarget(const Mesh& mesh, std::size_t target) {
    if (target < 1) throw InputError("voxel target must be positive");
    const double vol = std::abs(signedVolume(mesh));
    const auto [lo, hi] = bounds(mesh);
    const double extent = (hi - lo).maxCoeff();
    if (!(vol > 0.0) || !(extent > 0.0)) return 0.0;
    // A mesh with inconsistent orientation can report a tiny signed volume; the voxelizer
    // corrects the size from the voxels it finds.
    return std::cbrt(vol / double(target));
}

Voxelization voxelize(const Mesh& input, const VoxelizeOptions& opt) {
    openvdb::initialize();
    Mesh mesh = input;
    Voxelization out;
    if (opt.cap_holes) out.capped_holes = capHoles(mesh);
    auto [lo, hi] = bounds(mesh);
    double extent = (hi - lo).maxCoeff();
    if (!(extent > 0.0) || !std::isfinite(extent)) throw InputError("mesh has no extent (all vertices coincide)");
    // OpenVDB refuses transforms whose voxels are below about 1.4e-5 (ScaleMap's determinant
    // test), and float distances lose range far from 1: shapes whose voxels would fall outside
    // [2^-8, 2^10] are voxelized in a frame scaled by a power of two, which is exact. From here
    // on, lengths are in grid units.
    const double unit = gridUnit(opt.voxel_size > 0.0 ? opt.voxel_size : extent / 128.0);
    if (unit != 1.0) {
        for (auto& p : mesh.vertices) p /= unit;
        lo /= unit, hi /= unit, extent /= unit;
    }
    const Eigen::Vector3d origin = 0.5 * (lo + hi);
    const double volume = std::abs(signedVolume(mesh));
    out.mesh_volume = volume * unit * unit * unit;

    double h = opt.voxel_size / unit;
    const bool fixedSize = h > 0.0;
    if (!fixedSize) {
        h = voxelSizeForTarget(mesh, opt.target_voxels);
        // Orientation-independent fallback: a coarse voxelization measures the volume.
        if (!(h > 0.0) || h < extent * 1e-4) {
            const double h0 = extent / 128.0;
            const Count c0 = countInterior(levelSet(mesh, origin, h0, 1)->tree());
            if (c0.interior == 0 || -c0.minValue < 1.5 * h0)
                throw InputError("mesh encloses no volume (flat, or thinner than 1/100 of its size)");
            h = std::cbrt(double(c0.interior) * h0 * h0 * h0 / double(opt.target_voxels));
        }
    }
    if (opt.max_memory > 0) {
        const double expected = fixedSize ? volume / (h * h * h) : double(opt.target_voxels);
        const double bytes = expected * double(kVoxelizeBytesPerVoxel);
        if (bytes > double(opt.max_memory)) {
            char msg[200];
            std::snprintf(msg, sizeof msg,
                          "voxelizing needs about %.3g GB for %.0f million interior voxels, more than the %.3g GB "
                          "allowed (use fewer --voxels or raise --max-memory)",
                          bytes / 1e9, expected / 1e6, double(opt.max_memory) / 1e9);
            throw InputError(msg);
        }
    }
    if (extent / h > 8192.0) {
        char msg[200];
        std::snprintf(msg, sizeof msg, "voxel size %.4g is too small for a shape of extent %.4g (at most 8192 voxels across)",
                      h * unit, extent * unit);
        throw InputError(msg);
    }

    auto grid = levelSet(mesh, origin, h, opt.exterior_band);
    Count c = countInterior(grid->tree());
    if (!fixedSize && c.interior > 0) {
        // The surface volume and the voxel count disagree when the orientation is inconsistent
        // or the mesh self-intersects: correct the size once.
        const double ratio = double(c.interior) / double(opt.target_voxels);
        if (ratio < 0.8 || ratio > 1.25) {
            h *= std::cbrt(ratio);
            grid = levelSet(mesh, origin, h, opt.exterior_band);
            c = countInterior(grid->tree());
        }
    }
    // Voxels "inside" a zero-thickness sheet lie within half a voxel of it: a real interior
    // reaches deeper than that.
    if (c.interior == 0 || -double(c.minValue) < 1.5 * h) {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "mesh encloses no volume at voxel size %.4g (flat, or open with holes that could not be closed)",
                      h * unit);
        throw InputError(msg);
    }
    out.sdf = grid;
    out.unit = unit;
    out.voxel_size = h * unit;
    out.interior_voxels = c.interior;
    out.rho = -double(c.minValue) * unit;
    return out;
}

} // namespace topomatch
