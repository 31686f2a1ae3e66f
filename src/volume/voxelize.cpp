// Mesh → narrow-band level set, interior mask and maximal radius (see voxelize.h).
#include "topomatch/voxelize.h"
#include "topomatch/errors.h"
#include "huge_vector.h"

#include <nanoflann.hpp>
#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

namespace topomatch {
namespace {

/// The mesh as OpenVDB takes it: float points relative to `origin` (float precision for meshes
/// far from the world origin; the grid's transform carries the offset back) and triangles.
struct Soup {
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
};

Soup soup(const Mesh& mesh, const Eigen::Vector3d& origin) {
    Soup s;
    s.points.resize(mesh.vertices.size());
    for (std::size_t i = 0; i < s.points.size(); ++i) {
        const Eigen::Vector3d p = mesh.vertices[i] - origin;
        s.points[i] = openvdb::Vec3s(float(p.x()), float(p.y()), float(p.z()));
    }
    s.triangles.resize(mesh.faces.size());
    for (std::size_t f = 0; f < s.triangles.size(); ++f)
        s.triangles[f] = openvdb::Vec3I(mesh.faces[f][0], mesh.faces[f][1], mesh.faces[f][2]);
    return s;
}

using TriangleAdapter = openvdb::tools::QuadAndTriangleDataAdapter<openvdb::Vec3s, openvdb::Vec3I>;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using IndexLeaf = openvdb::Int32Tree::LeafNodeType;
using MaskLeaf = openvdb::BoolTree::LeafNodeType;

/// The mesh in index space as the widening reads it: OpenVDB's adapter, and each triangle's
/// bounding sphere about its centroid (its distance minus the radius bounds the triangle's
/// distance from below).
struct IndexMesh {
    const TriangleAdapter* mesh;
    std::vector<openvdb::Vec4d> spheres; // centre, radius
    explicit IndexMesh(const TriangleAdapter& m) : mesh(&m), spheres(m.polygonCount()) {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, spheres.size()), [&](const auto& r) {
            openvdb::Vec3d p[3];
            for (std::size_t t = r.begin(); t < r.end(); ++t) {
                for (std::size_t k = 0; k < 3; ++k) mesh->getIndexSpacePoint(t, k, p[k]);
                const openvdb::Vec3d c = (p[0] + p[1] + p[2]) / 3.0;
                const double r2 = std::max({(p[0] - c).lengthSqr(), (p[1] - c).lengthSqr(), (p[2] - c).lengthSqr()});
                spheres[t] = openvdb::Vec4d(c.x(), c.y(), c.z(), std::sqrt(r2));
            }
        });
    }
    /// A triangle number (the mesher's index grid holds −1 where it recorded none).
    bool valid(std::int32_t t) const { return t >= 0 && std::size_t(t) < spheres.size(); }
    /// Squared index-space distance from voxel centre ijk to triangle t, computed as OpenVDB's
    /// mesher computes it (its closest point, the same corner order), so equal inputs give equal bits.
    double squared(std::int32_t t, const openvdb::Coord& ijk) const {
        openvdb::Vec3d a, b, c, uvw;
        const openvdb::Vec3d p(ijk.x(), ijk.y(), ijk.z());
        mesh->getIndexSpacePoint(std::size_t(t), 0, a);
        mesh->getIndexSpacePoint(std::size_t(t), 1, b);
        mesh->getIndexSpacePoint(std::size_t(t), 2, c);
        return (p - openvdb::math::closestPointOnTriangleToPoint(a, c, b, p, uvw)).lengthSqr();
    }
    /// A lower bound of the distance from voxel centre ijk to triangle t.
    double below(std::int32_t t, const openvdb::Coord& ijk) const {
        const openvdb::Vec4d& s = spheres[std::size_t(t)];
        const openvdb::Vec3d d(s[0] - ijk.x(), s[1] - ijk.y(), s[2] - ijk.z());
        return d.length() - s[3];
    }
};

/// The nearest triangles of the band's voxels around one 8³ leaf (10³: the leaf and one voxel of
/// halo), copied out of the trees once per leaf; −1 where a voxel is not in the band.
struct Halo {
    std::int32_t t[10][10][10];
    void gather(const openvdb::tree::ValueAccessor<const openvdb::FloatTree>& dist,
                const openvdb::tree::ValueAccessor<const openvdb::Int32Tree>& index, const openvdb::Coord& origin) {
        std::fill(&t[0][0][0], &t[0][0][0] + 1000, -1);
        // Along one axis, the halo coordinates (0..9) that the leaf at offset d (−1, 0, 1) covers.
        const auto span = [](int d, int& lo, int& hi) {
            lo = d < 0 ? 0 : d > 0 ? 9 : 1;
            hi = d < 0 ? 0 : d > 0 ? 9 : 8;
        };
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dz = -1; dz <= 1; ++dz) {
                    const openvdb::Coord o = origin.offsetBy(8 * dx, 8 * dy, 8 * dz);
                    const FloatLeaf* band = dist.probeConstLeaf(o);
                    const IndexLeaf* nearest = band ? index.probeConstLeaf(o) : nullptr;
                    if (!nearest) continue;
                    int x0, x1, y0, y1, z0, z1;
                    span(dx, x0, x1), span(dy, y0, y1), span(dz, z0, z1);
                    for (int x = x0; x <= x1; ++x)
                        for (int y = y0; y <= y1; ++y)
                            for (int z = z0; z <= z1; ++z) {
                                const openvdb::Index n =
                                    IndexLeaf::coordToOffset(openvdb::Coord((x + 7) & 7, (y + 7) & 7, (z + 7) & 7));
                                if (band->isValueOn(n) && nearest->isValueOn(n)) t[x][y][z] = nearest->getValue(n);
                            }
                }
    }
};

/// A voxel the widening measured: offset in its leaf, signed value, nearest triangle.
struct Widened {
    openvdb::Index offset;
    float value;
    std::int32_t triangle;
};

/// Widens the mesher's level set of half-width `narrow` (world units, 2 voxels) to `band`
/// voxels, as OpenVDB's mesher would widen it itself, at a fraction of the cost: its own
/// widening compares every new voxel with every triangle near the voxel's leaf. First the
/// voxels the mesher measured and trimmed at `narrow` get their value back. Then, layer by
/// layer, a voxel next to the band takes the nearest of its 26 neighbours' triangles (nearest
/// bounding sphere first, stopping when no sphere can be nearer) and the sign the flood fill
/// gave it, and joins the band when nearer than `band` voxels; only voxels that can have
/// neighbours within the band grow the next layer. Each layer reads only the state before it,
/// so the result does not depend on the thread count. Last, the mesher's smoothing (offset,
/// one renormalisation step, minimum with the input; it evens out overlapping parts) runs on
/// the whole band with OpenVDB's own operators, and the band is trimmed to `band` voxels.
/// `index` must come from the same meshToVolume call, run with DISABLE_RENORMALIZATION.
void widenBand(openvdb::FloatTree& dist, openvdb::Int32Tree& index, const IndexMesh& mesh, float h, float narrow,
               int band) {
    using openvdb::Coord;
    const float width = float(band) * h;
    // 1. Voxels the mesher measured and trimmed at its narrower band (|value| >= narrow).
    {
        std::vector<IndexLeaf*> leaves;
        index.getNodes(leaves);
        std::vector<std::vector<Widened>> found(leaves.size());
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()), [&](const auto& r) {
            openvdb::tree::ValueAccessor<const openvdb::FloatTree> d(dist);
            for (std::size_t l = r.begin(); l < r.end(); ++l) {
                const FloatLeaf* dleaf = d.probeConstLeaf(leaves[l]->origin());
                for (auto it = leaves[l]->cbeginValueOn(); it; ++it) {
                    if ((dleaf && dleaf->isValueOn(it.pos())) || !mesh.valid(*it)) continue;
                    // The mesher's value: h·√(float d²) (mesh_to_volume_internal::TransformValues).
                    // The trim turned off only |value| >= narrow; anything else is left to the layers.
                    // Beyond the band it stays in until the last trim, as in the mesher.
                    const float u = h * std::sqrt(float(mesh.squared(*it, it.getCoord())));
                    if (u < narrow) continue;
                    const bool inside = (dleaf ? dleaf->getValue(it.pos()) : d.getValue(it.getCoord())) < 0.f;
                    found[l].push_back({it.pos(), inside ? -u : u, *it});
                }
            }
        });
        openvdb::tree::ValueAccessor<openvdb::FloatTree> d(dist);
        for (std::size_t l = 0; l < leaves.size(); ++l)
            for (const Widened& w : found[l]) d.setValueOn(leaves[l]->offsetToGlobalCoord(w.offset), w.value);
    }
    // 2. Layers outward.
    openvdb::BoolTree front(dist, false, openvdb::TopologyCopy());
    for (bool first = true;; first = false) {
        openvdb::tools::dilateActiveValues(front, 1, openvdb::tools::NN_FACE_EDGE_VERTEX, openvdb::tools::IGNORE_TILES,
                                           /*threaded=*/false);
        // The first layer: every voxel next to the band and not in it (the voxels the mesher
        // removed as self-intersections left `index` too). Each voxel measured then goes into
        // `index`, so later layers skip it.
        if (first) front.topologyDifference(dist);
        else front.topologyDifference(index);
        std::vector<MaskLeaf*> leaves;
        front.getNodes(leaves);
        if (leaves.empty()) break;
        std::vector<std::vector<Widened>> found(leaves.size());
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()), [&](const auto& r) {
            openvdb::tree::ValueAccessor<const openvdb::FloatTree> d(dist);
            openvdb::tree::ValueAccessor<const openvdb::Int32Tree> ix(index);
            Halo halo;
            std::pair<double, std::int32_t> near[27];
            for (std::size_t l = r.begin(); l < r.end(); ++l) {
                if (leaves[l]->isEmpty()) continue;
                halo.gather(d, ix, leaves[l]->origin());
                for (auto it = leaves[l]->cbeginValueOn(); it; ++it) {
                    const Coord local = MaskLeaf::offsetToLocalCoord(it.pos()), ijk = it.getCoord();
                    int n = 0;
                    for (int dx = 0; dx <= 2; ++dx)
                        for (int dy = 0; dy <= 2; ++dy)
                            for (int dz = 0; dz <= 2; ++dz) {
                                const std::int32_t t = halo.t[local.x() + dx][local.y() + dy][local.z() + dz];
                                if (!mesh.valid(t) || std::any_of(near, near + n, [t](const auto& e) { return e.second == t; }))
                                    continue;
                                near[n++] = {mesh.below(t, ijk), t};
                            }
                    if (n == 0) continue;
                    std::sort(near, near + n);
                    double best = std::numeric_limits<double>::infinity();
                    std::int32_t tri = -1;
                    for (int k = 0; k < n; ++k) {
                        const double lb = near[k].first;
                        if (lb > 0 && lb * lb > best * (1 + 1e-12) + 1e-12) break;
                        const double s = mesh.squared(near[k].second, ijk);
                        if (s < best || (s == best && near[k].second < tri)) best = s, tri = near[k].second;
                    }
                    // The mesher's widening value: float(√d²)·h (ExpandNarrowband::computeDistance).
                    const float u = float(std::sqrt(best)) * h;
                    found[l].push_back({it.pos(), d.getValue(ijk) < 0.f ? -u : u, tri});
                }
            }
        });
        openvdb::BoolTree seeds(false);
        {
            openvdb::tree::ValueAccessor<openvdb::FloatTree> d(dist);
            openvdb::tree::ValueAccessor<openvdb::Int32Tree> ix(index);
            openvdb::tree::ValueAccessor<openvdb::BoolTree> next(seeds);
            for (std::size_t l = 0; l < leaves.size(); ++l)
                for (const Widened& w : found[l]) {
                    const Coord ijk = leaves[l]->offsetToGlobalCoord(w.offset);
                    ix.setValueOn(ijk, w.triangle); // measured, in the band or beyond it
                    if (!(std::abs(w.value) < width)) continue;
                    d.setValueOn(ijk, w.value);
                    if (std::abs(w.value) + h < width) next.setValueOn(ijk);
                }
        }
        if (seeds.empty()) break;
        front.clear();
        front.merge(seeds);
    }
    // 3. The mesher's smoothing and trimming (meshToVolume's last steps), on the whole band.
    openvdb::tools::changeLevelSetBackground(dist, width);
    {
        namespace mi = openvdb::tools::mesh_to_volume_internal;
        std::vector<FloatLeaf*> nodes;
        dist.getNodes(nodes);
        std::unique_ptr<float[]> buffer{new float[FloatLeaf::SIZE * nodes.size()]};
        const float offset = float(0.8 * h);
        const tbb::blocked_range<std::size_t> all(0, nodes.size());
        tbb::parallel_for(all, mi::OffsetValues<openvdb::FloatTree>(nodes, -offset));
        tbb::parallel_for(all, mi::Renormalize<openvdb::FloatTree>(dist, nodes, buffer.get(), h));
        tbb::parallel_for(all, mi::MinCombine<openvdb::FloatTree>(nodes, buffer.get()));
        tbb::parallel_for(all, mi::OffsetValues<openvdb::FloatTree>(nodes, offset - mi::Tolerance<float>::epsilon()));
        tbb::parallel_for(all, mi::InactivateValues<openvdb::FloatTree>(nodes, width, width));
    }
    openvdb::tools::pruneLevelSet(dist);
}

/// The narrow-band level set: `band` voxels of distance on each side of the surface, the inside
/// found by OpenVDB's sign flood fill (inactive values −background there). OpenVDB's mesher
/// makes the first two voxels, widenBand the rest.
openvdb::FloatGrid::Ptr levelSet(const Soup& s, const Eigen::Vector3d& origin, double h, int band) {
    auto xf = openvdb::math::Transform::createLinearTransform(h);
    // Index-space corners, rounded to float as OpenVDB's own mesh-to-volume entry points do.
    std::vector<openvdb::Vec3s> corners(s.points.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, corners.size()), [&](const auto& r) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
            const openvdb::Vec3d q = xf->worldToIndex(openvdb::Vec3d(s.points[i]));
            corners[i] = openvdb::Vec3s(float(q.x()), float(q.y()), float(q.z()));
        }
    });
    const TriangleAdapter adapter(corners, s.triangles);
    openvdb::Int32Grid nearest(openvdb::Int32(openvdb::util::INVALID_IDX));
    openvdb::util::NullInterrupter never;
    openvdb::FloatGrid::Ptr grid;
    if (band <= 2) {
        grid = openvdb::tools::meshToVolume<openvdb::FloatGrid>(never, adapter, *xf, float(band), float(band));
    } else {
        // The mesher's smoothing waits for the whole band (widenBand applies it).
        grid = openvdb::tools::meshToVolume<openvdb::FloatGrid>(never, adapter, *xf, 2.f, 2.f,
                                                                openvdb::tools::DISABLE_RENORMALIZATION, &nearest);
        widenBand(grid->tree(), nearest.tree(), IndexMesh(adapter), float(h), 2.f * float(h), band);
    }
    grid->transform().postTranslate(openvdb::Vec3d(origin.x(), origin.y(), origin.z()));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName("sdf");
    return grid;
}

/// The most negative value of the band: how deep the interior reaches, up to the band's width.
float minimum(const openvdb::FloatTree& tree) {
    openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(tree);
    return tbb::parallel_reduce(
        leaves.leafRange(), std::numeric_limits<float>::max(),
        [](const auto& range, float m) {
            for (auto leaf = range.begin(); leaf; ++leaf)
                for (auto it = leaf->cbeginValueOn(); it; ++it) m = std::min(m, *it);
            return m;
        },
        [](float a, float b) { return std::min(a, b); });
}

/// Squared distances along one line (Felzenszwalb & Huttenlocher's lower envelope of
/// parabolas): d[q] = min_p (q − p)² + f[p] over the finite f[p]; f stays infinite without any.
void distanceLine(const double* f, int n, double* d, int* v, double* z) {
    constexpr double inf = std::numeric_limits<double>::infinity();
    int k = -1;
    for (int q = 0; q < n; ++q) {
        if (f[q] == inf) continue;
        const double fq = f[q] + double(q) * double(q);
        double s = -inf;
        while (k >= 0) {
            const int p = v[k];
            s = (fq - (f[p] + double(p) * double(p))) / (2.0 * double(q - p));
            if (s > z[k]) break;
            --k;
        }
        ++k;
        v[k] = q;
        z[k] = k == 0 ? -inf : s;
        z[k + 1] = inf;
    }
    if (k < 0) {
        for (int q = 0; q < n; ++q) d[q] = inf;
        return;
    }
    for (int q = 0, j = 0; q < n; ++q) {
        while (z[j + 1] < double(q)) ++j;
        const double dq = double(q - v[j]);
        d[q] = dq * dq + f[v[j]];
    }
}

/// Closest distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
double pointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
    const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return (p - a).norm();
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return (p - b).norm();
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + ab * (d1 / (d1 - d3)))).norm();
    const Eigen::Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return (p - c).norm();
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + ac * (d2 / (d2 - d6)))).norm();
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).norm();
    const double denom = 1.0 / (va + vb + vc);
    return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

/// Triangle centroids for nanoflann.
struct Centroids {
    std::vector<Eigen::Vector3d> c;
    std::size_t kdtree_get_point_count() const { return c.size(); }
    double kdtree_get_pt(std::size_t i, std::size_t d) const { return c[i][int(d)]; }
    template <class B> bool kdtree_get_bbox(B&) const { return false; }
};
using CentroidTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Centroids>, Centroids, 3, std::size_t>;

/// The largest distance from an interior voxel centre to the mesh, in voxels. Every voxel's
/// distance D to the nearest voxel centre outside is exact (three separable passes over the
/// interior's box); the true distance d to the surface lies in [D − 2, D] (the segment to that
/// centre crosses the surface, and every surface point has a centre outside within two
/// voxels), so only the voxels with D ≥ max D − 2 can hold the maximum. Those get d exactly
/// from the triangles whose centroid lies within D + (the largest centroid-to-corner distance).
/// The parts: deepestVoxels() (the distance transform and the voxels with D ≥ max D − 2),
/// surfaceTriangles(), then the exact distances from a tree of the surface triangles' centroids.
double maximalRadiusVoxels(const openvdb::BoolTree& interior, const Soup& s, double h);

/// The voxels that can hold the maximal radius, each with its D.
struct DeepVoxels {
    std::vector<openvdb::Coord> coords;
    std::vector<double> reach; // D, in voxels
};

DeepVoxels deepestVoxels(const openvdb::BoolTree& interior) {
    openvdb::CoordBBox box;
    interior.evalActiveVoxelBoundingBox(box);
    box.expand(1); // a layer of outside voxels all round
    const openvdb::Coord lo = box.min(), dim = box.dim();
    const std::size_t nx = std::size_t(dim.x()), ny = std::size_t(dim.y()), nz = std::size_t(dim.z());
    constexpr double inf = std::numeric_limits<double>::infinity();
    HugeVector<float> g(nx * ny * nz, 0.f);
    const auto at = [&](const openvdb::Coord& c) {
        return (std::size_t(c.x() - lo.x()) * ny + std::size_t(c.y() - lo.y())) * nz + std::size_t(c.z() - lo.z());
    };
    {
        openvdb::tree::LeafManager<const openvdb::BoolTree> leaves(interior);
        leaves.foreach([&](const openvdb::BoolTree::LeafNodeType& leaf, std::size_t) {
            for (auto it = leaf.cbeginValueOn(); it; ++it) g[at(it.getCoord())] = std::numeric_limits<float>::infinity();
        });
    }
    // Along z first: the voxels outside are 0 and the inside infinite, so each voxel's squared
    // distance is that to the nearest outside voxel of its line, found by two sweeps.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nx * ny, 64), [&](const auto& r) {
        for (std::size_t l = r.begin(); l < r.end(); ++l) {
            float* line = &g[l * nz];
            std::ptrdiff_t last = -1; // the nearest outside voxel so far
            for (std::size_t q = 0; q < nz; ++q) {
                if (line[q] == 0.f) last = std::ptrdiff_t(q);
                else if (last >= 0) line[q] = float((std::ptrdiff_t(q) - last) * (std::ptrdiff_t(q) - last));
            }
            last = -1;
            for (std::size_t q = nz; q-- > 0;) {
                if (line[q] == 0.f) last = std::ptrdiff_t(q);
                else if (last >= 0) line[q] = std::min(line[q], float((last - std::ptrdiff_t(q)) * (last - std::ptrdiff_t(q))));
            }
        }
    });
    // Then along y and x: the lower envelope of parabolas.
    const auto pass = [&](std::size_t lines, std::size_t n, std::size_t stride, const auto& start) {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, lines, 64), [&](const auto& r) {
            std::vector<double> f(n), d(n), z(n + 1);
            std::vector<int> v(n);
            for (std::size_t l = r.begin(); l < r.end(); ++l) {
                const std::size_t s0 = start(l);
                bool inside = false;
                for (std::size_t q = 0; q < n; ++q) {
                    const float x = g[s0 + q * stride];
                    f[q] = std::isinf(x) ? inf : double(x);
                    inside = inside || x != 0.f;
                }
                if (!inside) continue; // all outside: all 0
                distanceLine(f.data(), int(n), d.data(), v.data(), z.data());
                for (std::size_t q = 0; q < n; ++q) g[s0 + q * stride] = float(d[q]);
            }
        });
    };
    pass(nx * nz, ny, nz, [&](std::size_t l) { return (l / nz) * ny * nz + l % nz; });            // along y
    pass(ny * nz, nx, ny * nz, [&](std::size_t l) { return l; });                                 // along x
    // Squared distances of voxel centres are whole numbers: exact in float up to 2^24.
    const float best = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, g.size(), 1 << 16), 0.f,
        [&](const auto& r, float m) {
            for (std::size_t i = r.begin(); i < r.end(); ++i) m = std::max(m, g[i]);
            return m;
        },
        [](float a, float b) { return std::max(a, b); });
    const double cut = std::max(0.0, std::sqrt(double(best)) - 2.0);
    // Only voxels with D² ≥ (cut − 1)² can pass the test below; the test itself is on D.
    const float near = float(std::floor(std::max(0.0, cut - 1.0) * std::max(0.0, cut - 1.0)));
    std::vector<std::vector<std::pair<openvdb::Coord, double>>> found(nx);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nx), [&](const auto& r) {
        for (std::size_t x = r.begin(); x < r.end(); ++x)
            for (std::size_t y = 0; y < ny; ++y)
                for (std::size_t z = 0; z < nz; ++z) {
                    const float g2 = g[(x * ny + y) * nz + z];
                    if (g2 < near || g2 == 0.f) continue;
                    const double d = std::sqrt(double(g2));
                    if (d >= cut && d > 0.0)
                        found[x].push_back({openvdb::Coord(lo.x() + int(x), lo.y() + int(y), lo.z() + int(z)), d});
                }
    });
    DeepVoxels deep;
    for (const auto& row : found)
        for (const auto& [c, d] : row) deep.coords.push_back(c), deep.reach.push_back(d);
    return deep;
}

/// Which triangles (of `points`, in voxel units) lie on the surface of the solid: a
/// self-intersecting mesh or overlapping parts leave triangles inside it, which are no
/// boundary. A surface triangle has a voxel outside among the 27 around its centroid; an inner
/// one, more than a voxel deep, has none.
std::vector<char> surfaceTriangles(const openvdb::BoolTree& interior, const Soup& s,
                                   const std::vector<Eigen::Vector3d>& points) {
    const auto corner = [&](unsigned i) -> const Eigen::Vector3d& { return points[i]; };
    std::vector<char> onSurface(s.triangles.size(), 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, s.triangles.size(), 256), [&](const auto& r) {
        openvdb::tree::ValueAccessor<const openvdb::BoolTree> inside(interior);
        for (std::size_t k = r.begin(); k < r.end(); ++k) {
            const auto& t = s.triangles[k];
            const Eigen::Vector3d m = (corner(t.x()) + corner(t.y()) + corner(t.z())) / 3.0;
            const openvdb::Coord centre(int(std::lround(m.x())), int(std::lround(m.y())), int(std::lround(m.z())));
            for (int dx = -1; dx <= 1 && !onSurface[k]; ++dx)
                for (int dy = -1; dy <= 1 && !onSurface[k]; ++dy)
                    for (int dz = -1; dz <= 1 && !onSurface[k]; ++dz)
                        onSurface[k] = !inside.isValueOn(centre + openvdb::Coord(dx, dy, dz));
        }
    });
    return onSurface;
}

double maximalRadiusVoxels(const openvdb::BoolTree& interior, const Soup& s, double h) {
    const DeepVoxels deep = deepestVoxels(interior);
    const std::vector<openvdb::Coord>& candidates = deep.coords;
    const std::vector<double>& reach = deep.reach;
    // Triangles in voxel units (the grid's index space before its translation); only those on
    // the surface of the solid count.
    std::vector<Eigen::Vector3d> points(s.points.size());
    for (std::size_t i = 0; i < points.size(); ++i)
        points[i] = Eigen::Vector3d(double(s.points[i].x()), double(s.points[i].y()), double(s.points[i].z())) / h;
    const auto corner = [&](unsigned i) -> const Eigen::Vector3d& { return points[i]; };
    const std::vector<char> onSurface = surfaceTriangles(interior, s, points);
    const bool any = std::find(onSurface.begin(), onSurface.end(), 1) != onSurface.end(); // else all
    std::vector<std::size_t> surface;
    std::vector<double> radius;
    for (std::size_t k = 0; k < s.triangles.size(); ++k) {
        if (any && !onSurface[k]) continue;
        const auto& t = s.triangles[k];
        const Eigen::Vector3d a = corner(t.x()), b = corner(t.y()), c = corner(t.z()), m = (a + b + c) / 3.0;
        surface.push_back(k);
        radius.push_back(std::max({(a - m).norm(), (b - m).norm(), (c - m).norm()}));
    }
    // A few large triangles (a capped hole's fan) would widen every search: they are measured
    // against every candidate instead, and the tree holds the others.
    std::vector<double> sorted = radius;
    std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
    const double large = std::max(4.0 * sorted[sorted.size() / 2], 1.0);
    Centroids cs;
    std::vector<std::size_t> treeTriangle, bigTriangle;
    double spread = 0.0;
    for (std::size_t j = 0; j < surface.size(); ++j) {
        if (radius[j] > large) {
            bigTriangle.push_back(surface[j]);
            continue;
        }
        const auto& t = s.triangles[surface[j]];
        cs.c.push_back((corner(t.x()) + corner(t.y()) + corner(t.z())) / 3.0);
        treeTriangle.push_back(surface[j]);
        spread = std::max(spread, radius[j]);
    }
    CentroidTree tree(3, cs, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    tree.buildIndex();
    std::vector<double> exact(candidates.size(), 0.0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, candidates.size(), 16), [&](const auto& r) {
        std::vector<std::pair<std::size_t, double>> found;
        for (std::size_t k = r.begin(); k < r.end(); ++k) {
            const openvdb::Coord& c = candidates[k];
            const Eigen::Vector3d q(c.x(), c.y(), c.z());
            const double radius = reach[k] + spread + 1e-6;
            found.clear();
            tree.radiusSearch(q.data(), radius * radius, found, nanoflann::SearchParams(32, 0.f, false));
            double d = reach[k]; // no triangle nearer than the voxel outside: keep that bound
            const auto measure = [&](std::size_t t) {
                const auto& tri = s.triangles[t];
                d = std::min(d, pointTriangleDistance(q, corner(tri.x()), corner(tri.y()), corner(tri.z())));
            };
            for (const auto& [j, unused] : found) measure(treeTriangle[j]);
            for (std::size_t t : bigTriangle) measure(t);
            exact[k] = d;
        }
    });
    double rho = 0.0;
    for (double d : exact) rho = std::max(rho, d);
    return rho;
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
    const Soup triangles = soup(mesh, origin);
    const double volume = std::abs(signedVolume(mesh));
    out.mesh_volume = volume * unit * unit * unit;

    double h = opt.voxel_size / unit;
    const bool fixedSize = h > 0.0;
    if (!fixedSize) {
        h = voxelSizeForTarget(mesh, opt.target_voxels);
        // Orientation-independent fallback: a coarse voxelization measures the volume.
        if (!(h > 0.0) || h < extent * 1e-4) {
            const double h0 = extent / 128.0;
            const auto coarse = levelSet(triangles, origin, h0, 2);
            const std::size_t inside = interiorMask(*coarse)->activeVoxelCount();
            if (inside == 0 || -minimum(coarse->tree()) < 1.5 * h0)
                throw InputError("mesh encloses no volume (flat, or thinner than 1/100 of its size)");
            h = std::cbrt(double(inside) * h0 * h0 * h0 / double(opt.target_voxels));
        }
    }
    if (opt.max_memory > 0) {
        const double expected = fixedSize ? volume / (h * h * h) : double(opt.target_voxels);
        // Beside the voxels: the distance transform's 4 bytes per voxel of the bounding box
        // (a thin diagonal rod's box is far larger than its interior).
        const Eigen::Vector3d cells = ((hi - lo) / h).array() + 3.0;
        const double bytes = expected * double(kVoxelizeBytesPerVoxel) + 4.0 * cells.prod();
        if (bytes > double(opt.max_memory)) {
            char msg[200];
            std::snprintf(msg, sizeof msg,
                          "voxelizing needs about %.3g GB for %.4g million interior voxels, more than the %.3g GB "
                          "allowed (use fewer --voxels or raise --max-memory)",
                          bytes / 1e9, expected / 1e6, double(opt.max_memory) / 1e9);
            throw MemoryLimitError(msg);
        }
    }
    if (extent / h > 8192.0) {
        char msg[200];
        std::snprintf(msg, sizeof msg, "voxel size %.4g is too small for a shape of extent %.4g (at most 8192 voxels across)",
                      h * unit, extent * unit);
        throw InputError(msg);
    }

    auto grid = levelSet(triangles, origin, h, opt.band);
    auto inside = interiorMask(*grid);
    std::size_t count = inside->activeVoxelCount();
    if (!fixedSize && count > 0) {
        // The surface volume and the voxel count disagree when the orientation is inconsistent
        // or the mesh self-intersects: correct the size once.
        const double ratio = double(count) / double(opt.target_voxels);
        if (ratio < 0.8 || ratio > 1.25) {
            h *= std::cbrt(ratio);
            grid = levelSet(triangles, origin, h, opt.band);
            inside = interiorMask(*grid);
            count = inside->activeVoxelCount();
        }
    }
    // Voxels "inside" a zero-thickness sheet lie within half a voxel of it: a real interior
    // reaches deeper than that.
    if (count == 0 || -double(minimum(grid->tree())) < 1.5 * h) {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "mesh encloses no volume at voxel size %.4g (flat, or open with holes that could not be closed)",
                      h * unit);
        throw InputError(msg);
    }
    out.sdf = grid;
    out.interior = inside;
    out.unit = unit;
    out.voxel_size = h * unit;
    out.interior_voxels = count;
    out.rho = maximalRadiusVoxels(inside->tree(), triangles, h) * h * unit;
    return out;
}

openvdb::BoolGrid::Ptr interiorMask(const openvdb::FloatGrid& sdf) {
    auto mask = openvdb::tools::sdfInteriorMask(sdf);
    mask->tree().voxelizeActiveTiles();
    mask->setTransform(sdf.transform().copy());
    return mask;
}

} // namespace topomatch
