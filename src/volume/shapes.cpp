// Shapes made by the project: exact parametric meshes and meshed implicit solids.
#include "topomatch/shapes.h"
#include "topomatch/voxelize.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>
#include <map>

namespace topomatch {

Mesh subdivideMidpoints(Mesh m, int times, const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& place) {
    for (int s = 0; s < times; ++s) {
        std::map<std::pair<int, int>, int> mid;
        auto midpoint = [&](int a, int b) {
            const auto key = std::minmax(a, b);
            auto it = mid.find(key);
            if (it != mid.end()) return it->second;
            const Eigen::Vector3d p = 0.5 * (m.vertices[std::size_t(a)] + m.vertices[std::size_t(b)]);
            m.vertices.push_back(place ? place(p) : p);
            return mid[key] = int(m.vertices.size()) - 1;
        };
        std::vector<std::array<int, 3>> faces;
        faces.reserve(4 * m.faces.size());
        for (const auto& f : m.faces) {
            const int ab = midpoint(f[0], f[1]), bc = midpoint(f[1], f[2]), ca = midpoint(f[2], f[0]);
            faces.push_back({f[0], ab, ca});
            faces.push_back({f[1], bc, ab});
            faces.push_back({f[2], ca, bc});
            faces.push_back({ab, bc, ca});
        }
        m.faces.swap(faces);
    }
    return m;
}

Mesh makeSphere(double radius, int subdivisions) {
    const double t = (1.0 + std::sqrt(5.0)) / 2.0;
    Mesh m;
    m.vertices = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                  {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    m.faces = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
               {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
               {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
    for (auto& p : m.vertices) p.normalize();
    m = subdivideMidpoints(m, subdivisions, [](const Eigen::Vector3d& p) { return Eigen::Vector3d(p.normalized()); });
    for (auto& p : m.vertices) p *= radius;
    return m;
}

Mesh makeTorus(double R, double r, int nu, int nv) {
    Mesh m;
    for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
            const double u = 2.0 * M_PI * i / nu, v = 2.0 * M_PI * j / nv;
            m.vertices.emplace_back((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u),
                                    r * std::sin(v));
        }
    auto id = [&](int i, int j) { return ((i + nu) % nu) * nv + (j + nv) % nv; };
    for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
            const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
            m.faces.push_back({a, b, c});
            m.faces.push_back({a, c, d});
        }
    return m;
}

Mesh meshImplicit(const std::function<double(const Eigen::Vector3d&)>& f, const Eigen::Vector3d& lo,
                  const Eigen::Vector3d& hi, double h) {
    openvdb::initialize();
    const Eigen::Vector3i n = ((hi - lo) / h).array().ceil().cast<int>() + 2;
    auto grid = openvdb::FloatGrid::create(float(3.0 * h));
    grid->setTransform(openvdb::math::Transform::createLinearTransform(h));
    grid->transform().postTranslate(openvdb::Vec3d(lo.x() - h, lo.y() - h, lo.z() - h));
    // Fill 8³ blocks in parallel, then add them to the tree in a fixed order.
    using Leaf = openvdb::FloatTree::LeafNodeType;
    std::vector<openvdb::Coord> origins;
    for (int x = 0; x < n.x(); x += 8)
        for (int y = 0; y < n.y(); y += 8)
            for (int z = 0; z < n.z(); z += 8) origins.emplace_back(x, y, z);
    std::vector<Leaf*> leaves(origins.size());
    const auto& xf = grid->transform();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, origins.size()), [&](const auto& r) {
        for (std::size_t b = r.begin(); b < r.end(); ++b) {
            auto* leaf = new Leaf(origins[b], float(3.0 * h), false);
            for (openvdb::Index k = 0; k < Leaf::SIZE; ++k) {
                const openvdb::Coord ijk = origins[b] + Leaf::offsetToLocalCoord(k);
                if (ijk.x() >= n.x() || ijk.y() >= n.y() || ijk.z() >= n.z()) continue;
                const openvdb::Vec3d w = xf.indexToWorld(ijk);
                leaf->setValueOn(k, float(f(Eigen::Vector3d(w.x(), w.y(), w.z()))));
            }
            leaves[b] = leaf;
        }
    });
    for (auto* leaf : leaves) grid->tree().addLeaf(leaf);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    return largestComponent(meshIsosurface(*grid, 0.0, true));
}

namespace {
double capsuleDistance(const Eigen::Vector3d& p, const Capsule& c) {
    const Eigen::Vector3d ab = c.b - c.a;
    const double len2 = ab.squaredNorm();
    const double s = len2 > 0.0 ? std::clamp((p - c.a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    return (p - (c.a + s * ab)).norm() - c.radius;
}
double torusDistance(const Eigen::Vector3d& p, double R, double r) {
    const double q = std::hypot(p.x(), p.y()) - R;
    return std::hypot(q, p.z()) - r;
}
} // namespace

std::vector<Capsule> figureCapsules(bool glued) { return figureCapsules(glued ? FigurePose::HandsOnHips : FigurePose::Free); }

std::vector<Capsule> figureCapsules(FigurePose pose) {
    using V = Eigen::Vector3d;
    const double leg = 0.09, arm = 0.07;
    std::vector<Capsule> c = {
        {V(0, 0, 0.9), V(0, 0, 1.45), 0.17},   // torso
        {V(0, 0, 1.6), V(0, 0, 1.65), 0.12},   // head
        {V(-0.1, 0, 0.9), V(-0.15, 0, 0.0), leg}, // legs
        {V(0.1, 0, 0.9), V(0.15, 0, 0.0), leg},
    };
    if (pose == FigurePose::HandsOnHips) {
        c.push_back({V(-0.2, 0, 1.4), V(-0.42, 0, 1.1), arm}); // upper arms
        c.push_back({V(0.2, 0, 1.4), V(0.42, 0, 1.1), arm});
        c.push_back({V(-0.42, 0, 1.1), V(-0.2, 0, 0.8), arm}); // forearms onto the hips
        c.push_back({V(0.42, 0, 1.1), V(0.2, 0, 0.8), arm});
    } else if (pose == FigurePose::ArmsAlongTorso) {
        // Straight down the torso's sides (its surface at |x| = 0.17), each arm's axis 0.22 out:
        // sunk 0.02 into the torso from the shoulder to below the hips' top.
        c.push_back({V(-0.2, 0, 1.4), V(-0.22, 0, 1.1), arm}); // upper arms
        c.push_back({V(0.2, 0, 1.4), V(0.22, 0, 1.1), arm});
        c.push_back({V(-0.22, 0, 1.1), V(-0.22, 0, 0.78), arm}); // forearms
        c.push_back({V(0.22, 0, 1.1), V(0.22, 0, 0.78), arm});
    } else {
        c.push_back({V(-0.2, 0, 1.4), V(-0.5, 0, 1.05), arm});
        c.push_back({V(0.2, 0, 1.4), V(0.5, 0, 1.05), arm});
        c.push_back({V(-0.5, 0, 1.05), V(-0.55, 0, 0.7), arm});
        c.push_back({V(0.5, 0, 1.05), V(0.55, 0, 0.7), arm});
    }
    c.push_back({V(-0.15, 0, 0.0), V(-0.15, 0.22, 0.0), leg}); // feet, forward, as thick as the legs: they last as long
    c.push_back({V(0.15, 0, 0.0), V(0.15, 0.22, 0.0), leg});
    c.push_back({V(0, 0.1, 1.6), V(0, 0.19, 1.58), 0.045}); // nose
    // A tail. Feet and nose sit on ends that are round about the limb's axis, so a half turn
    // that also spins them about that axis is still an isometry; a limb on the torso's back,
    // between the hips, has no place in front to go to.
    c.push_back({V(0, -0.1, 0.85), V(0, -0.38, 0.5), leg});
    return c;
}

FigurePart figurePartOf(const Eigen::Vector3d& p, const std::vector<Capsule>& capsules) {
    std::size_t best = 0;
    double bestD = 1e300;
    for (std::size_t k = 0; k < capsules.size() && k < std::size_t(FigurePartCount); ++k) {
        const double d = std::abs(capsuleDistance(p, capsules[k]));
        if (d < bestD) bestD = d, best = k;
    }
    return FigurePart(best);
}

std::vector<int> figureCorrespondence(const Mesh& from, bool fromGlued, const Mesh& to, bool toGlued, bool mirrored) {
    const auto pose = [](bool glued) { return glued ? FigurePose::HandsOnHips : FigurePose::Free; };
    return figureCorrespondence(from, pose(fromGlued), to, pose(toGlued), mirrored);
}

std::vector<int> figureCorrespondence(const Mesh& from, FigurePose fromPose, const Mesh& to, FigurePose toPose, bool mirrored) {
    using V = Eigen::Vector3d;
    const auto ca = figureCapsules(fromPose), cb = figureCapsules(toPose);
    // A capsule's axis and a frame across it: y made perpendicular to the axis (x where the
    // axis runs along y).
    struct Frame {
        V a, d, u, w;
        double length;
    };
    const auto frame = [](const Capsule& c) {
        Frame f;
        f.a = c.a;
        f.length = (c.b - c.a).norm();
        f.d = (c.b - c.a) / std::max(f.length, 1e-12);
        const V ref = std::abs(f.d.y()) < 0.9 ? V::UnitY() : V::UnitX();
        f.u = (ref - ref.dot(f.d) * f.d).normalized();
        f.w = f.d.cross(f.u);
        return f;
    };
    std::vector<int> out(from.vertices.size());
    for (std::size_t v = 0; v < from.vertices.size(); ++v) {
        const V& p = from.vertices[v];
        const std::size_t k = std::size_t(figurePartOf(p, ca));
        const Frame fa = frame(ca[k]), fb = frame(cb[k]);
        const double t = (p - fa.a).dot(fa.d);
        const V across = p - fa.a - t * fa.d;
        const double tb = t <= 0.0 ? t : t >= fa.length ? fb.length + (t - fa.length) : t * fb.length / fa.length;
        V q = fb.a + tb * fb.d + across.dot(fa.u) * fb.u + across.dot(fa.w) * fb.w;
        if (mirrored) q.x() = -q.x();
        std::size_t best = 0;
        double bestD = std::numeric_limits<double>::infinity();
        for (std::size_t w = 0; w < to.vertices.size(); ++w) {
            const double d = (to.vertices[w] - q).squaredNorm();
            if (d < bestD) bestD = d, best = w;
        }
        out[v] = int(best);
    }
    return out;
}

FigurePart mirroredPart(FigurePart part) {
    switch (part) {
    case LeftLeg: return RightLeg;
    case RightLeg: return LeftLeg;
    case LeftUpperArm: return RightUpperArm;
    case RightUpperArm: return LeftUpperArm;
    case LeftForearm: return RightForearm;
    case RightForearm: return LeftForearm;
    case LeftFoot: return RightFoot;
    case RightFoot: return LeftFoot;
    default: return part;
    }
}

Mesh makeCapsuleUnion(const std::vector<Capsule>& caps, double h) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (const auto& c : caps) {
        lo = lo.cwiseMin(c.a.cwiseMin(c.b) - Eigen::Vector3d::Constant(c.radius));
        hi = hi.cwiseMax(c.a.cwiseMax(c.b) + Eigen::Vector3d::Constant(c.radius));
    }
    auto f = [&](const Eigen::Vector3d& p) {
        double d = 1e300;
        for (const auto& c : caps) d = std::min(d, capsuleDistance(p, c));
        return d;
    };
    return meshImplicit(f, lo, hi, h);
}

Mesh makeDoubleTorus(double R, double r, double h) {
    const double a = 0.8 * R;
    auto f = [&](const Eigen::Vector3d& p) {
        return std::min(torusDistance(p - Eigen::Vector3d(-a, 0, 0), R, r),
                        torusDistance(p - Eigen::Vector3d(a, 0, 0), R, r));
    };
    const Eigen::Vector3d ext(a + R + r, R + r, r);
    return meshImplicit(f, -ext, ext, h);
}

} // namespace topomatch
