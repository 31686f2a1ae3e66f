// The deflation/inflation field: stencil assembly on the domain voxels and a parallel PCG solve.
#include "topomatch/field.h"
#include "topomatch/io.h"
#include "huge_vector.h"

#include <openvdb/tools/Interpolation.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <memory>
#include <numeric>
#include <unordered_map>

namespace topomatch {

std::size_t availableMemory() {
    std::ifstream in("/proc/meminfo");
    std::string key;
    std::size_t kb = 0;
    while (in >> key >> kb) {
        if (key == "MemAvailable:") return kb * 1024;
        in.ignore(256, '\n');
    }
    return 0;
}

namespace {

using Vec = HugeVector<double>;

using openvdb::Coord;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using LeafMask = FloatLeaf::NodeMaskType;

constexpr double kThetaMin = 0.01; // closest sub-voxel boundary distance, in voxels
const Coord kDirs[6] = {Coord(-1, 0, 0), Coord(1, 0, 0), Coord(0, -1, 0),
                        Coord(0, 1, 0),  Coord(0, 0, -1), Coord(0, 0, 1)};

/// The unknown number of every voxel of a domain, -1 elsewhere: 512 numbers per 8³ block and a
/// hash of the block origins. (An OpenVDB tree did this before; around the grid's origin each
/// tree allocated eight 270 KB root-octant nodes, and on coarse levels their page faults cost
/// more than the rest of building the level.)
class BlockIndex {
public:
    struct Block {
        std::int32_t v[FloatLeaf::SIZE];
        std::int32_t getValue(const Coord& c) const { return v[FloatLeaf::coordToOffset(c)]; }
    };
    /// What LeafCache reads through (the interface of a ValueAccessor that it uses).
    class Accessor {
    public:
        explicit Accessor(const BlockIndex& index) : index_(&index) {}
        const Block* probeConstLeaf(const Coord& c) const { return index_->block(c); }
        std::int32_t getValue(const Coord& c) const {
            const Block* b = index_->block(c);
            return b ? b->getValue(c) : -1;
        }

    private:
        const BlockIndex* index_;
    };

    void build(const std::vector<Coord>& origin, const std::vector<LeafMask>& mask,
               const std::vector<std::size_t>& offset) {
        blocks_.resize(origin.size());
        where_.clear();
        where_.reserve(origin.size());
        for (std::size_t b = 0; b < origin.size(); ++b) where_.emplace(key(origin[b]), std::uint32_t(b));
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, origin.size()), [&](const auto& r) {
            for (std::size_t b = r.begin(); b < r.end(); ++b) {
                std::fill(std::begin(blocks_[b].v), std::end(blocks_[b].v), -1);
                std::int32_t k = std::int32_t(offset[b]);
                for (auto it = mask[b].beginOn(); it; ++it) blocks_[b].v[it.pos()] = k++;
            }
        });
    }
    /// The block holding voxel c, or null.
    const Block* block(const Coord& c) const {
        const auto it = where_.find(key(c));
        return it == where_.end() ? nullptr : &blocks_[it->second];
    }

private:
    static std::uint64_t key(const Coord& c) { // block coordinates, 21 bits each
        const auto part = [](int v) { return std::uint64_t(std::uint32_t(v >> 3) & 0x1FFFFFu); };
        return (part(c.x()) << 42) | (part(c.y()) << 21) | part(c.z());
    }
    HugeVector<Block> blocks_;
    std::unordered_map<std::uint64_t, std::uint32_t> where_;
};

/// How LeafCache reads a source: an OpenVDB tree through a ValueAccessor, or a BlockIndex.
template <class Source>
struct LeafSource {
    using Accessor = openvdb::tree::ValueAccessor<const Source>;
    using Leaf = typename Source::LeafNodeType;
    using Value = typename Source::ValueType;
};
template <>
struct LeafSource<BlockIndex> {
    using Accessor = BlockIndex::Accessor;
    using Leaf = BlockIndex::Block;
    using Value = std::int32_t;
};

/// Values of a tree around one 8³ block: the 27 leaves of its 3×3×3 neighbourhood are probed
/// once per block, so neighbour lookups do not thrash a ValueAccessor's one-leaf cache.
template <class Source>
class LeafCache {
public:
    using LeafT = typename LeafSource<Source>::Leaf;
    using ValueT = typename LeafSource<Source>::Value;
    explicit LeafCache(const Source& source) : acc_(source) {}
    void centre(const Coord& origin) {
        origin_ = origin;
        int k = 0;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dz = -1; dz <= 1; ++dz)
                    leaves_[k++] = acc_.probeConstLeaf(origin + Coord(dx * 8, dy * 8, dz * 8));
    }
    ValueT get(const Coord& c) {
        const int dx = ((c.x() - origin_.x()) >> 3) + 1, dy = ((c.y() - origin_.y()) >> 3) + 1,
                  dz = ((c.z() - origin_.z()) >> 3) + 1;
        if (unsigned(dx) < 3u && unsigned(dy) < 3u && unsigned(dz) < 3u)
            if (const LeafT* l = leaves_[dx * 9 + dy * 3 + dz]) return l->getValue(c);
        return acc_.getValue(c);
    }

private:
    typename LeafSource<Source>::Accessor acc_;
    const LeafT* leaves_[27] = {};
    Coord origin_;
};

/// The domain: 8³ blocks with a mask of the voxels that are unknowns, numbered block by block.
struct Domain {
    std::vector<Coord> origin;
    std::vector<LeafMask> mask;
    std::vector<std::size_t> offset; // first unknown of each block
    std::size_t size = 0;
    std::shared_ptr<BlockIndex> index; // unknown number of each voxel, -1 elsewhere

    void finish() {
        offset.resize(origin.size());
        size = 0;
        for (std::size_t b = 0; b < origin.size(); ++b) {
            offset[b] = size;
            size += mask[b].countOn();
        }
        index = std::make_shared<BlockIndex>();
        index->build(origin, mask, offset);
    }
};

/// The interior voxels, from the voxelization's mask (a BoolTree of voxels, no tiles).
Domain innerDomain(const openvdb::BoolTree& interior) {
    Domain d;
    for (auto leaf = interior.cbeginLeaf(); leaf; ++leaf) {
        const LeafMask& m = leaf->getValueMask();
        if (m.isOff()) continue;
        d.origin.push_back(leaf->origin());
        d.mask.push_back(m);
    }
    d.finish();
    return d;
}

Domain outerDomain(const openvdb::FloatTree& sdf, const openvdb::CoordBBox& box) {
    Domain d;
    const int dim = int(FloatLeaf::DIM);
    auto alignDown = [dim](int v) { return v & ~(dim - 1); };
    std::vector<Coord> blocks;
    for (int x = alignDown(box.min().x()); x <= box.max().x(); x += dim)
        for (int y = alignDown(box.min().y()); y <= box.max().y(); y += dim)
            for (int z = alignDown(box.min().z()); z <= box.max().z(); z += dim) blocks.emplace_back(x, y, z);
    std::vector<LeafMask> masks(blocks.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size()), [&](const auto& r) {
        openvdb::tree::ValueAccessor<const openvdb::FloatTree> acc(sdf);
        for (std::size_t b = r.begin(); b < r.end(); ++b) {
            const FloatLeaf* leaf = acc.probeConstLeaf(blocks[b]);
            const bool tileOutside = leaf ? false : acc.getValue(blocks[b]) >= 0.f;
            LeafMask& m = masks[b];
            for (openvdb::Index n = 0; n < FloatLeaf::SIZE; ++n) {
                const Coord ijk = blocks[b] + FloatLeaf::offsetToLocalCoord(n);
                if (!box.isInside(ijk)) continue;
                if (leaf ? leaf->getValue(n) >= 0.f : tileOutside) m.setOn(n);
            }
        }
    });
    for (std::size_t b = 0; b < blocks.size(); ++b)
        if (!masks[b].isOff()) {
            d.origin.push_back(blocks[b]);
            d.mask.push_back(masks[b]);
        }
    d.finish();
    return d;
}

/// A 7-point operator  (A v)_i = diag_i v_i - Σ_j v_j  over in-domain neighbours j.
/// Rows are scaled by h², so off-diagonals are -1 and diag = #neighbours + Σ 1/θ + h²/ρ².
struct Stencil {
    std::size_t n = 0;
    HugeVector<std::int32_t> nbr; // 6 per unknown, -1 for none
    Vec diag;
};

/// φ at the centre of a cell of multigrid level k: the level set itself at k = 0, trilinear
/// samples at the centres of the 2^k-sized cells above that.
class PhiAt {
public:
    PhiAt(const openvdb::FloatTree& sdf, int level) : acc_(sdf), cache_(sdf), level_(level) {}
    void centre(const Coord& blockOrigin) {
        if (level_ == 0) cache_.centre(blockOrigin);
    }
    double operator()(const Coord& c) {
        if (level_ == 0) return cache_.get(c);
        const double s = double(1 << level_), o = (s - 1.0) / 2.0;
        const openvdb::Vec3d x(c.x() * s + o, c.y() * s + o, c.z() * s + o);
        return openvdb::tools::BoxSampler::sample(acc_, x);
    }

private:
    openvdb::tree::ValueAccessor<const openvdb::FloatTree> acc_;
    LeafCache<openvdb::FloatTree> cache_;
    int level_;
};

/// Assembles the operator of one level. A neighbour outside the domain is a Dirichlet
/// boundary at the sub-voxel crossing θ when the sign of φ changes towards it, and a
/// zero-flux (Neumann) boundary beyond the outer box. Coarse levels hold every parent of a
/// finer cell (so the grid transfers need no special cases); a coarse cell whose centre lies
/// beyond the surface is decoupled and held at the boundary value 0, and its neighbours see the
/// surface at the crossing between the two centres, as on the finest level.
Stencil assemble(const Domain& dom, const openvdb::FloatTree& sdf, int level, Side side, double h, double rho) {
    Stencil A;
    A.n = dom.size;
    A.nbr.resize(6 * A.n); // every entry is written below
    A.diag.resize(A.n);
    const double screen = (h * h) / (rho * rho);
    // On coarse levels φ is a trilinear sample: taken once per cell here, then reused by the
    // cell and by its neighbours (the same values, an eighth of the samples).
    HugeVector<double> phiCell(level > 0 ? dom.size : 0);
    if (level > 0)
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, dom.origin.size()), [&](const auto& r) {
            PhiAt phi(sdf, level);
            for (std::size_t b = r.begin(); b < r.end(); ++b) {
                std::size_t i = dom.offset[b];
                for (auto it = dom.mask[b].beginOn(); it; ++it, ++i)
                    phiCell[i] = phi(dom.origin[b] + FloatLeaf::offsetToLocalCoord(it.pos()));
            }
        });
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, dom.origin.size()), [&](const auto& r) {
        LeafCache<BlockIndex> idx(*dom.index);
        PhiAt phi(sdf, level);
        auto inDomain = [side](double phi) { return side == Side::Inner ? phi < 0.0 : phi >= 0.0; };
        auto crossingTheta = [](double phiI, double phiN) {
            const double a = std::abs(phiI), c = std::abs(phiN);
            return std::max(a + c > 0.0 ? a / (a + c) : 1.0, kThetaMin);
        };
        for (std::size_t b = r.begin(); b < r.end(); ++b) {
            idx.centre(dom.origin[b]);
            phi.centre(dom.origin[b]);
            std::size_t i = dom.offset[b];
            for (auto it = dom.mask[b].beginOn(); it; ++it, ++i) {
                const Coord ijk = dom.origin[b] + FloatLeaf::offsetToLocalCoord(it.pos());
                double diag = screen;
                const double phiI = level > 0 ? phiCell[i] : phi(ijk);
                std::int32_t* nbrI = &A.nbr[6 * i];
                std::fill(nbrI, nbrI + 6, -1);
                if (!inDomain(phiI)) {
                    // A coarse cell centred beyond the surface: its value is the boundary's, 0.
                    A.diag[i] = screen + 1.0 / kThetaMin;
                    continue;
                }
                for (int d = 0; d < 6; ++d) {
                    const Coord nb = ijk + kDirs[d];
                    const int j = idx.get(nb);
                    if (j >= 0) {
                        if (level > 0) {
                            const double phiN = phiCell[std::size_t(j)];
                            if (!inDomain(phiN)) { // the surface passes between the two centres
                                diag += 1.0 / crossingTheta(phiI, phiN);
                                continue;
                            }
                        }
                        nbrI[d] = j;
                        diag += 1.0;
                        continue;
                    }
                    const double phiN = phi(nb);
                    if (side == Side::Outer && phiN >= 0.0) continue; // beyond the box: Neumann
                    diag += inDomain(phiN) ? 1.0 : 1.0 / crossingTheta(phiI, phiN);
                }
                A.diag[i] = diag;
            }
        }
    });
    return A;
}

/// Deterministic parallel reductions: fixed blocks, partial sums added in block order.
constexpr std::size_t kBlock = 16384;

template <class F>
double blockSum(std::size_t n, F&& partial) {
    const std::size_t nb = (n + kBlock - 1) / kBlock;
    std::vector<double> part(nb, 0.0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb), [&](const auto& r) {
        for (std::size_t b = r.begin(); b < r.end(); ++b)
            part[b] = partial(b * kBlock, std::min(n, (b + 1) * kBlock));
    });
    return std::accumulate(part.begin(), part.end(), 0.0);
}

template <class F>
void blockFor(std::size_t n, F&& body) {
    const std::size_t nb = (n + kBlock - 1) / kBlock;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb), [&](const auto& r) {
        for (std::size_t b = r.begin(); b < r.end(); ++b) body(b * kBlock, std::min(n, (b + 1) * kBlock));
    });
}

template <class T>
inline double applyRow(const Stencil& A, const T* x, std::size_t i) {
    const std::int32_t* nb = &A.nbr[6 * i];
    double v = A.diag[i] * double(x[i]);
    for (int d = 0; d < 6; ++d)
        if (nb[d] >= 0) v -= double(x[nb[d]]);
    return v;
}

double dot(const Vec& a, const Vec& b) {
    return blockSum(a.size(), [&](std::size_t s, std::size_t e) {
        double t = 0.0;
        for (std::size_t i = s; i < e; ++i) t += a[i] * b[i];
        return t;
    });
}

/// Geometric multigrid V-cycle, used as the preconditioner of CG. Level k+1 has one cell per
/// 2×2×2 cells of level k (all parents of level-k cells), its operator re-discretised with φ
/// sampled at the coarse centres. Prolongation P is cell-centred trilinear; restriction is
/// ½Pᵀ (the factor makes the re-discretised h²-scaled coarse operator match PᵀAP); beyond a
/// Neumann wall P extends the cell's own value and R carries the same weights back. With
/// red-black Gauss-Seidel before (red, black) and after (black, red) the coarse correction the
/// V-cycle is symmetric positive definite (checkPreconditioner() measures it). Both transfers
/// are gathers, which keeps every result independent of the thread count.
class Multigrid {
public:
    /// `box`: the finest level's box on the outer side (Neumann walls), empty on the inner side.
    Multigrid(const Domain& fine, const Stencil& fineA, const openvdb::FloatTree& sdf, Side side, double h,
              double rho, const openvdb::CoordBBox& box) {
        levels_.reserve(kMaxLevels); // Level::A points into the vector's elements
        levels_.emplace_back();
        levels_[0].A = &fineA;
        setup(levels_[0], fine);
        const Domain* dom = &fine;
        while (dom->size > kCoarsest && levels_.size() < kMaxLevels) {
            const int k = int(levels_.size());
            Level c;
            c.dom = std::make_unique<Domain>(coarsen(*dom));
            if (c.dom->size == dom->size) break;
            c.ownA = assemble(*c.dom, sdf, k, side, h * double(1 << k), rho);
            c.A = &c.ownA;
            const openvdb::CoordBBox cbox =
                box.empty() ? box
                            : openvdb::CoordBBox(Coord(box.min().x() >> k, box.min().y() >> k, box.min().z() >> k),
                                                 Coord(box.max().x() >> k, box.max().y() >> k, box.max().z() >> k));
            link(*dom, c, cbox);
            setup(c, *c.dom);
            levels_.push_back(std::move(c));
            levels_.back().A = &levels_.back().ownA;
            dom = levels_.back().dom.get();
        }
    }

    std::size_t levels() const { return levels_.size(); }

    /// z = M⁻¹ r.
    void apply(const Vec& r, Vec& z) {
        Level& L = levels_[0];
        blockFor(r.size(), [&](std::size_t a, std::size_t e) {
            for (std::size_t i = a; i < e; ++i) L.b[i] = Real(r[i]);
        });
        vcycle(0);
        blockFor(r.size(), [&](std::size_t a, std::size_t e) {
            for (std::size_t i = a; i < e; ++i) z[i] = double(L.x[i]);
        });
    }

private:
    // Single precision inside the preconditioner: half the memory traffic of double and the
    // same iteration counts; the outer CG iterates in double.
    using Real = float;
    static constexpr int kZero = -1, kMirror = -2;
    static constexpr std::size_t kCoarsest = 2000;
    static constexpr std::size_t kMaxLevels = 12;
    // Two symmetric red-black sweeps before and after the coarse correction: 2 beat 1 and 3 on
    // time (teapot 379 outer at 8.9M voxels: 19 / 14 / 12 iterations).
    static constexpr int kSweeps = 2;

    struct Level {
        const Stencil* A = nullptr;
        Stencil ownA;
        std::unique_ptr<Domain> dom;          // coarse levels only
        HugeVector<std::int32_t> children;   // 8 per cell: cells of the finer level (-1 none)
        HugeVector<std::int32_t> nbr27;      // 27 per cell: this level's cells at offsets -1..1
        HugeVector<Real> inv, x, b, r;
        HugeVector<std::int32_t> colour[2]; // cells with even / odd x+y+z
        bool mirrors = false;              // the outer side: cells can have neighbours beyond a wall
    };

    /// Parents of every cell, as blocks: each fine 8³ block maps into one 4³ quarter of a coarse
    /// block, so the coarse masks are ORs of at most 8 fine blocks (grouped by a sort, in
    /// parallel, deterministic).
    static Domain coarsen(const Domain& f) {
        const std::size_t nb = f.origin.size();
        auto parentBlock = [](const Coord& o) { return Coord((o.x() >> 1) & ~7, (o.y() >> 1) & ~7, (o.z() >> 1) & ~7); };
        std::vector<std::size_t> order(nb);
        std::iota(order.begin(), order.end(), std::size_t(0));
        std::vector<Coord> parent(nb);
        for (std::size_t b = 0; b < nb; ++b) parent[b] = parentBlock(f.origin[b]);
        std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
            return parent[a] < parent[b] || (!(parent[b] < parent[a]) && a < b);
        });
        std::vector<std::size_t> groupStart;
        for (std::size_t k = 0; k < nb; ++k)
            if (k == 0 || parent[order[k]] != parent[order[k - 1]]) groupStart.push_back(k);
        groupStart.push_back(nb);
        Domain d;
        const std::size_t ng = groupStart.size() - 1;
        d.origin.resize(ng);
        d.mask.resize(ng);
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ng), [&](const auto& r) {
            for (std::size_t g = r.begin(); g < r.end(); ++g) {
                const Coord po = parent[order[groupStart[g]]];
                d.origin[g] = po;
                LeafMask m;
                for (std::size_t k = groupStart[g]; k < groupStart[g + 1]; ++k) {
                    const std::size_t b = order[k];
                    for (auto it = f.mask[b].beginOn(); it; ++it) {
                        const Coord c = f.origin[b] + FloatLeaf::offsetToLocalCoord(it.pos());
                        m.setOn(FloatLeaf::coordToOffset(Coord(c.x() >> 1, c.y() >> 1, c.z() >> 1)));
                    }
                }
                d.mask[g] = m;
            }
        });
        d.finish();
        return d;
    }

    /// Children and 27-neighbourhoods of the cells of coarse level `c`. A missing neighbour is
    /// kZero beyond the surface (the boundary value) and kMirror beyond a Neumann wall of the box,
    /// where the transfers extend the cell's own value instead.
    static void link(const Domain& fine, Level& c, const openvdb::CoordBBox& box) {
        const Domain& cd = *c.dom;
        c.children.resize(8 * cd.size); // every entry is written below
        c.nbr27.resize(27 * cd.size);
        c.mirrors = !box.empty();
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cd.origin.size()), [&](const auto& r) {
            const BlockIndex& fi = *fine.index;
            LeafCache<BlockIndex> ci(*cd.index);
            for (std::size_t b = r.begin(); b < r.end(); ++b) {
                ci.centre(cd.origin[b]);
                std::size_t i = cd.offset[b];
                for (auto it = cd.mask[b].beginOn(); it; ++it, ++i) {
                    const Coord I = cd.origin[b] + FloatLeaf::offsetToLocalCoord(it.pos());
                    // The 8 children share one fine leaf (2I is even).
                    const Coord first(2 * I.x(), 2 * I.y(), 2 * I.z());
                    const auto* leaf = fi.block(first);
                    for (int o = 0; o < 8; ++o) {
                        const Coord ch(first.x() + (o >> 2), first.y() + ((o >> 1) & 1), first.z() + (o & 1));
                        c.children[8 * i + o] = leaf ? leaf->getValue(ch) : -1;
                    }
                    int k = 0;
                    for (int dx = -1; dx <= 1; ++dx)
                        for (int dy = -1; dy <= 1; ++dy)
                            for (int dz = -1; dz <= 1; ++dz) {
                                const Coord N = I + Coord(dx, dy, dz);
                                int j = ci.get(N);
                                if (j < 0) j = (!box.empty() && !box.isInside(N)) ? kMirror : kZero;
                                c.nbr27[27 * i + k++] = j;
                            }
                }
            }
        });
    }

    static void setup(Level& L, const Domain& dom) {
        const std::size_t n = L.A->n;
        L.inv.resize(n);
        for (std::size_t i = 0; i < n; ++i) L.inv[i] = Real(1.0 / L.A->diag[i]);
        // Written before they are read: b by apply() or restrictTo(), x by the first half-sweep
        // from zero and the one after it (the cells of one colour have neighbours of the other
        // only), r by the residual.
        L.x.resize(n), L.b.resize(n), L.r.resize(n);
        // Colour lists block by block: counts, offsets, then a parallel fill.
        const std::size_t nb = dom.origin.size();
        std::vector<std::size_t> count[2] = {std::vector<std::size_t>(nb + 1, 0), std::vector<std::size_t>(nb + 1, 0)};
        auto parity = [&](std::size_t b, openvdb::Index pos) {
            const Coord c = dom.origin[b] + FloatLeaf::offsetToLocalCoord(pos);
            return (c.x() + c.y() + c.z()) & 1;
        };
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb), [&](const auto& r) {
            for (std::size_t b = r.begin(); b < r.end(); ++b)
                for (auto it = dom.mask[b].beginOn(); it; ++it) ++count[parity(b, it.pos())][b + 1];
        });
        for (int c = 0; c < 2; ++c) {
            for (std::size_t b = 0; b < nb; ++b) count[c][b + 1] += count[c][b];
            L.colour[c].resize(count[c][nb]);
        }
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb), [&](const auto& r) {
            for (std::size_t b = r.begin(); b < r.end(); ++b) {
                std::size_t next[2] = {count[0][b], count[1][b]};
                std::size_t i = dom.offset[b];
                for (auto it = dom.mask[b].beginOn(); it; ++it, ++i) {
                    const int c = parity(b, it.pos());
                    L.colour[c][next[c]++] = std::int32_t(i);
                }
            }
        });
    }

    static int n27(int dx, int dy, int dz) { return (dx + 1) * 9 + (dy + 1) * 3 + (dz + 1); }

    /// Total weight that child o of a cell takes from the cell itself through mirrored
    /// (beyond-the-wall) neighbours, given the cell's 27-neighbourhood.
    static Real mirrorWeight(const std::int32_t* nb, int o) {
        const int sx = (o >> 2) ? 1 : -1, sy = ((o >> 1) & 1) ? 1 : -1, sz = (o & 1) ? 1 : -1;
        double w = 0.0;
        for (int q = 1; q < 8; ++q) {
            const int ex = q >> 2, ey = (q >> 1) & 1, ez = q & 1;
            if (nb[n27(ex * sx, ey * sy, ez * sz)] == kMirror)
                w += (ex ? 0.25 : 0.75) * (ey ? 0.25 : 0.75) * (ez ? 0.25 : 0.75);
        }
        return Real(w);
    }

    /// One non-zero entry of Pᵀ seen from a coarse cell J: the child `child` of the neighbour
    /// J + d (d = `neighbour` in the 27-table) interpolates from J with `weight`.
    struct Tap {
        int neighbour, child;
        Real weight;
    };

    /// The 64 taps: per axis, J's own two children weigh 3/4 and the near child of each
    /// neighbour 1/4 (the far child does not see J).
    static const std::vector<Tap>& restrictionTaps() {
        static const std::vector<Tap> taps = [] {
            std::vector<Tap> t;
            for (int dx = -1; dx <= 1; ++dx)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dz = -1; dz <= 1; ++dz)
                        for (int o = 0; o < 8; ++o) {
                            const int oc[3] = {o >> 2, (o >> 1) & 1, o & 1}, dd[3] = {dx, dy, dz};
                            double w = 1.0;
                            for (int ax = 0; ax < 3; ++ax) {
                                if (dd[ax] == 0) w *= 0.75;
                                else if ((dd[ax] == -1) == (oc[ax] == 1)) w *= 0.25;
                                else w = 0.0;
                            }
                            if (w > 0.0) t.push_back({n27(dx, dy, dz), o, Real(w)});
                        }
            return t;
        }();
        return taps;
    }

    /// One Gauss-Seidel half-sweep over the cells of one colour: their neighbours all have the
    /// other colour, so the cells update independently (in parallel, in place, deterministic).
    static void relax(Level& L, int colour, bool fromZero) {
        const Stencil& A = *L.A;
        const auto& cells = L.colour[colour];
        blockFor(cells.size(), [&](std::size_t a, std::size_t e) {
            for (std::size_t k = a; k < e; ++k) {
                const std::size_t i = std::size_t(cells[k]);
                if (fromZero) {
                    L.x[i] = L.b[i] * L.inv[i];
                    continue;
                }
                const std::int32_t* nb = &A.nbr[6 * i];
                Real s = L.b[i];
                for (int d = 0; d < 6; ++d)
                    if (nb[d] >= 0) s += L.x[nb[d]];
                L.x[i] = s * L.inv[i];
            }
        });
    }

    /// Symmetric red-black Gauss-Seidel: pre-smoothing red then black, post-smoothing black
    /// then red (the adjoint), so the V-cycle stays symmetric.
    static void smooth(Level& L, int sweeps, bool pre, bool fromZero) {
        for (int s = 0; s < sweeps; ++s) {
            const int first = pre ? 0 : 1;
            relax(L, first, fromZero && s == 0);
            relax(L, 1 - first, false);
        }
    }

    static void restrictTo(Level& L, Level& C) {
        // b_c = ½ Pᵀ r: gather over the children of the 27 neighbours that face each coarse cell.
        // The taps come neighbour by neighbour: each neighbour's children are looked up once.
        const auto& taps = restrictionTaps();
        static const std::array<std::size_t, 28> first = [&] {
            std::array<std::size_t, 28> f{};
            for (const Tap& t : taps) ++f[std::size_t(t.neighbour) + 1];
            for (std::size_t k = 0; k < 27; ++k) f[k + 1] += f[k];
            return f;
        }();
        blockFor(C.A->n, [&](std::size_t a, std::size_t e) {
            for (std::size_t J = a; J < e; ++J) {
                Real sum = 0;
                const std::int32_t* nb = &C.nbr27[27 * J];
                for (std::size_t k = 0; k < 27; ++k) {
                    const int K = nb[k];
                    if (K < 0) continue;
                    const std::int32_t* ch = &C.children[8 * std::size_t(K)];
                    for (std::size_t t = first[k]; t < first[k + 1]; ++t) {
                        const int f = ch[taps[t].child];
                        if (f >= 0) sum += taps[t].weight * L.r[f];
                    }
                }
                // Beyond a wall the prolongation reuses J's own value: the transpose adds those
                // weights of J's children here.
                for (int o = 0; o < 8 && C.mirrors; ++o) {
                    const int f = C.children[8 * J + o];
                    if (f < 0) continue;
                    const Real w = mirrorWeight(nb, o);
                    if (w != 0) sum += w * L.r[f];
                }
                C.b[J] = Real(0.5) * sum;
            }
        });
    }

    static void prolongAdd(Level& L, Level& C) {
        // x += P e: each fine cell interpolates from its parent and the 7 cells towards it.
        blockFor(C.A->n, [&](std::size_t a, std::size_t e) {
            for (std::size_t I = a; I < e; ++I)
                for (int o = 0; o < 8; ++o) {
                    const int f = C.children[8 * I + o];
                    if (f < 0) continue;
                    const int sx = (o >> 2) ? 1 : -1, sy = ((o >> 1) & 1) ? 1 : -1, sz = (o & 1) ? 1 : -1;
                    Real v = 0;
                    for (int q = 0; q < 8; ++q) {
                        const int ex = q >> 2, ey = (q >> 1) & 1, ez = q & 1;
                        int K = C.nbr27[27 * I + n27(ex * sx, ey * sy, ez * sz)];
                        if (K == kMirror) K = int(I);
                        if (K < 0) continue;
                        const Real w = Real((ex ? 0.25 : 0.75) * (ey ? 0.25 : 0.75) * (ez ? 0.25 : 0.75));
                        v += w * C.x[K];
                    }
                    L.x[f] += v;
                }
        });
    }

    void vcycle(std::size_t k) {
        Level& L = levels_[k];
        const Stencil& A = *L.A;
        if (k + 1 == levels_.size()) {
            coarsestSolve(L);
            return;
        }
        smooth(L, kSweeps, true, true);
        blockFor(A.n, [&](std::size_t a, std::size_t e) {
            for (std::size_t i = a; i < e; ++i) L.r[i] = Real(double(L.b[i]) - applyRow(A, L.x.data(), i));
        });
        Level& C = levels_[k + 1];
        restrictTo(L, C);
        vcycle(k + 1);
        prolongAdd(L, C);
        smooth(L, kSweeps, false, false);
    }

    /// Jacobi-PCG to a tight tolerance on the few coarsest unknowns.
    static void coarsestSolve(Level& L) {
        const Stencil& A = *L.A;
        const std::size_t n = A.n;
        std::vector<double> x(n, 0.0), r(L.b.begin(), L.b.end()), z(n), p(n), q(n);
        for (std::size_t i = 0; i < n; ++i) z[i] = r[i] * L.inv[i];
        p = z;
        double rz = 0.0, bb = 0.0;
        for (std::size_t i = 0; i < n; ++i) rz += r[i] * z[i], bb += r[i] * r[i];
        if (bb == 0.0) {
            std::fill(L.x.begin(), L.x.end(), Real(0));
            return;
        }
        for (int it = 0; it < 2000; ++it) {
            double pq = 0.0;
            for (std::size_t i = 0; i < n; ++i) q[i] = applyRow(A, p.data(), i), pq += p[i] * q[i];
            const double alpha = rz / pq;
            double rr = 0.0, rzNew = 0.0;
            for (std::size_t i = 0; i < n; ++i) {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                z[i] = r[i] * L.inv[i];
                rr += r[i] * r[i], rzNew += r[i] * z[i];
            }
            if (rr <= 1e-20 * bb) break;
            const double beta = rzNew / rz;
            rz = rzNew;
            for (std::size_t i = 0; i < n; ++i) p[i] = z[i] + beta * p[i];
        }
        for (std::size_t i = 0; i < n; ++i) L.x[i] = Real(x[i]);
    }

    std::vector<Level> levels_;
};

struct SolveResult {
    Vec x;
    int iterations = 0;
    double residual = 0.0;
};

/// Preconditioned conjugate gradients on A x = b, b constant; `precond(r, z)` computes z = M⁻¹r.
template <class Precond>
SolveResult pcg(const Stencil& A, double bValue, const FieldOptions& opt, Precond&& precond) {
    const std::size_t n = A.n;
    SolveResult res;
    res.x.assign(n, 0.0);
    const double bnorm = std::sqrt(double(n)) * std::abs(bValue);
    if (n == 0 || bnorm == 0.0) return res;
    Vec r(n, bValue), z(n), p(n), q(n);
    precond(r, z);
    p = z;
    double rz = dot(r, z);
    double rel = 1.0;
    int it = 0;
    while (it < opt.max_iterations) {
        const double pq = blockSum(n, [&](std::size_t a, std::size_t e) {
            double s = 0.0;
            for (std::size_t i = a; i < e; ++i) {
                q[i] = applyRow(A, p.data(), i);
                s += p[i] * q[i];
            }
            return s;
        });
        const double alpha = rz / pq;
        const double rr = blockSum(n, [&](std::size_t a, std::size_t e) {
            double s = 0.0;
            for (std::size_t i = a; i < e; ++i) {
                res.x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                s += r[i] * r[i];
            }
            return s;
        });
        ++it;
        rel = std::sqrt(rr) / bnorm;
        if (opt.on_iteration) opt.on_iteration(it, rel);
        if (rel <= opt.tolerance) break;
        precond(r, z);
        const double rzNew = dot(r, z);
        const double beta = rzNew / rz;
        rz = rzNew;
        blockFor(n, [&](std::size_t a, std::size_t e) {
            for (std::size_t i = a; i < e; ++i) p[i] = z[i] + beta * p[i];
        });
    }
    res.iterations = it;
    res.residual = rel;
    return res;
}

/// The unknowns of one side, and the Neumann box on the outer side (empty on the inner side).
Domain sideDomain(const Voxelization& vox, const FieldOptions& opt, openvdb::CoordBBox& box) {
    if (!vox.sdf) throw std::invalid_argument("solveField: empty voxelization");
    if (!(vox.rho > 0.0)) throw InputError("shape has no interior (maximal radius 0)");
    if (!(opt.padding >= 0.0)) throw InputError("padding must be non-negative");
    const openvdb::FloatTree& sdf = vox.sdf->tree();
    box = openvdb::CoordBBox();
    auto require = [&](double unknowns) {
        const double bytes = unknowns * double(kFieldBytesPerVoxel);
        if (opt.max_memory > 0 && bytes > double(opt.max_memory)) {
            char msg[256];
            std::snprintf(msg, sizeof msg,
                          "the %s field needs about %.3g GB for %.3gM voxels, more than the %.3g GB allowed "
                          "(use fewer --voxels, a smaller --padding, or raise --max-memory)",
                          sideName(opt.side), bytes / 1e9, unknowns / 1e6, double(opt.max_memory) / 1e9);
            throw MemoryLimitError(msg);
        }
    };
    if (opt.side == Side::Inner) {
        require(double(vox.interior_voxels));
        return innerDomain(vox.interior ? vox.interior->tree() : interiorMask(*vox.sdf)->tree());
    }
    sdf.evalActiveVoxelBoundingBox(box);
    const openvdb::Coord dim = box.dim();
    const int pad = int(std::ceil(opt.padding * double(std::max({dim.x(), dim.y(), dim.z()}))));
    box.expand(pad);
    require(double(box.volume()) - double(vox.interior_voxels));
    return outerDomain(sdf, box);
}

} // namespace

PreconditionerCheck checkPreconditioner(const Voxelization& vox, const FieldOptions& opt, int samples) {
    openvdb::CoordBBox box;
    const Domain dom = sideDomain(vox, opt, box);
    const openvdb::FloatTree& sdf = vox.sdf->tree();
    const Stencil A = assemble(dom, sdf, 0, opt.side, vox.voxel_size, vox.rho);
    Multigrid mg(dom, A, sdf, opt.side, vox.voxel_size, vox.rho, box);
    PreconditionerCheck c;
    c.levels = int(mg.levels());
    c.min_rayleigh = std::numeric_limits<double>::infinity();
    std::uint64_t state = 0x9E3779B97F4A7C15ull; // fixed-seed xorshift: reproducible vectors
    auto next = [&] {
        state ^= state << 13, state ^= state >> 7, state ^= state << 17;
        return double(state >> 11) / double(1ull << 53) - 0.5;
    };
    for (int k = 0; k < samples; ++k) {
        Vec u(A.n), v(A.n), Mu(A.n), Mv(A.n);
        for (auto& x : u) x = next();
        for (auto& x : v) x = next();
        mg.apply(u, Mu);
        mg.apply(v, Mv);
        const double uMu = dot(u, Mu), vMv = dot(v, Mv);
        c.asymmetry = std::max(c.asymmetry, std::abs(dot(u, Mv) - dot(v, Mu)) / std::sqrt(std::abs(uMu * vMv)));
        c.min_rayleigh = std::min({c.min_rayleigh, uMu / dot(u, u), vMv / dot(v, v)});
    }
    return c;
}

const char* solverName(Solver solver) { return solver == Solver::Jacobi ? "jacobi" : "multigrid"; }

Solver parseSolver(const std::string& name) {
    if (name == "multigrid") return Solver::Multigrid;
    if (name == "jacobi") return Solver::Jacobi;
    throw InputError(name + ": expected multigrid or jacobi");
}

Field solveField(const Voxelization& vox, const FieldOptions& opt) {
    openvdb::CoordBBox box; // outer side: the Neumann box
    const Domain dom = sideDomain(vox, opt, box);
    const openvdb::FloatTree& sdf = vox.sdf->tree();
    const double h = vox.voxel_size;
    const Stencil A = assemble(dom, sdf, 0, opt.side, h, vox.rho);
    const double b = (h * h) / (vox.rho * vox.rho);
    SolveResult s;
    int mgLevels = 1;
    if (opt.solver == Solver::Multigrid) {
        Multigrid mg(dom, A, sdf, opt.side, h, vox.rho, box);
        mgLevels = int(mg.levels());
        s = pcg(A, b, opt, [&](const Vec& r, Vec& z) { mg.apply(r, z); });
    } else {
        Vec inv(A.n);
        for (std::size_t i = 0; i < A.n; ++i) inv[i] = 1.0 / A.diag[i];
        s = pcg(A, b, opt, [&](const Vec& r, Vec& z) {
            blockFor(A.n, [&](std::size_t a, std::size_t e) {
                for (std::size_t i = a; i < e; ++i) z[i] = r[i] * inv[i];
            });
        });
    }

    Field f;
    f.side = opt.side;
    f.unit = vox.unit;
    f.voxel_size = h;
    f.rho = vox.rho;
    f.active_voxels = dom.size;
    f.iterations = s.iterations;
    f.residual = s.residual;
    f.solver = opt.solver;
    f.multigrid_levels = mgLevels;
    f.sdf = vox.sdf;
    f.vmax = s.x.empty() ? 0.0 : *std::max_element(s.x.begin(), s.x.end());

    auto tree = std::make_shared<openvdb::FloatTree>(0.f);
    for (std::size_t b = 0; b < dom.origin.size(); ++b) {
        auto* leaf = new FloatLeaf(dom.origin[b], 0.f, false);
        std::size_t i = dom.offset[b];
        for (auto it = dom.mask[b].beginOn(); it; ++it) leaf->setValueOn(it.pos(), float(s.x[i++]));
        tree->addLeaf(leaf);
    }
    f.density = openvdb::FloatGrid::create(tree);
    f.density->setTransform(vox.sdf->transform().copy());
    f.density->setGridClass(openvdb::GRID_FOG_VOLUME);
    f.density->setName("density");
    return f;
}

Eigen::Vector3d fieldOrigin(const Field& field) {
    if (!field.sdf) return Eigen::Vector3d::Zero();
    const openvdb::Vec3d o = field.sdf->transform().indexToWorld(openvdb::Vec3d(0.0, 0.0, 0.0));
    return Eigen::Vector3d(o.x(), o.y(), o.z()) * field.unit;
}

void writeField(const std::string& path, const Field& field) {
    openvdb::initialize();
    // Shallow copies (the trees shared) to carry this file's names and metadata.
    auto sdf = field.sdf->copy();
    sdf->setName("sdf");
    sdf->setGridClass(openvdb::GRID_LEVEL_SET);
    auto density = field.density->copy();
    openvdb::MetaMap meta;
    meta.insertMeta("rho", openvdb::DoubleMetadata(field.rho));
    meta.insertMeta("vmax", openvdb::DoubleMetadata(field.vmax));
    meta.insertMeta("side", openvdb::StringMetadata(sideName(field.side)));
    meta.insertMeta("voxel_size", openvdb::DoubleMetadata(field.voxel_size));
    // The grids' transforms and sdf values are in grid units: world = unit × grid.
    meta.insertMeta("unit", openvdb::DoubleMetadata(field.unit));
    meta.insertMeta("iterations", openvdb::Int32Metadata(field.iterations));
    meta.insertMeta("residual", openvdb::DoubleMetadata(field.residual));
    meta.insertMeta("creator", openvdb::StringMetadata("topomatch"));
    for (auto it = meta.beginMeta(); it != meta.endMeta(); ++it) density->insertMeta(it->first, *it->second);
    openvdb::GridPtrVec grids{sdf, density};
    writeAtomically(path, [&](const std::string& tmp) {
        openvdb::io::File file(tmp);
        // Active values only, uncompressed: readField refuses compressed grids (checkVdbLayout).
        // The 500K-voxel ball: 4.91 MB written in 0.04 s (OpenVDB's default, Blosc: 0.03 s).
        file.setCompression(openvdb::io::COMPRESS_ACTIVE_MASK);
        file.write(grids, meta);
        file.close();
    });
}

namespace {

/// Walks a .vdb file's header, file metadata, grid descriptors and grid metadata (the layout
/// OpenVDB 10 writes)
/// and refuses lengths and offsets the file cannot hold: OpenVDB allocates what a damaged length
/// says before it finds the file too short (fuzzing: a 1 GB grid-type name, 6 GB resident).
void checkVdbLayout(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    in.seekg(0, std::ios::end);
    const std::uint64_t size = std::uint64_t(in.tellg());
    in.seekg(0);
    std::uint64_t at = 0;
    const auto bad = [&](const std::string& what) {
        return InputError(path + ": not a readable VDB file (" + what + " at byte " + std::to_string(at) + ")");
    };
    const auto read = [&](void* out, std::uint64_t n) {
        if (n > size - std::min(at, size)) throw bad("truncated");
        in.read(static_cast<char*>(out), std::streamsize(n));
        at += n;
    };
    const auto u32 = [&] {
        std::uint32_t v = 0;
        read(&v, 4);
        return v;
    };
    const auto skip = [&](std::uint64_t n, const char* what) {
        if (n > size - at) throw bad(std::string(what) + " longer than the file");
        in.seekg(std::streamoff(n), std::ios::cur);
        at += n;
    };
    std::int64_t magic = 0;
    read(&magic, 8);
    if (magic != 0x56444220) throw bad("no VDB magic number");
    const std::uint32_t version = u32();
    if (version < 220 || version > 300) throw bad("file format version " + std::to_string(version) + " not supported");
    u32(); // library major
    u32(); // library minor
    char offsets = 0;
    read(&offsets, 1);
    skip(36, "UUID");
    const std::uint32_t metas = u32();
    if (metas > (size - at) / 12) throw bad("metadata count");
    for (std::uint32_t k = 0; k < metas; ++k) {
        skip(u32(), "metadata name");
        skip(u32(), "metadata type");
        skip(u32(), "metadata value");
    }
    const std::uint32_t grids = u32();
    if (grids > (size - at) / 36) throw bad("grid count");
    if (!offsets) throw bad("no grid offsets (every file OpenVDB 10 writes has them)");
    for (std::uint32_t k = 0; k < grids; ++k) {
        skip(u32(), "grid name");
        skip(u32(), "grid type");
        skip(u32(), "grid instance parent");
        std::int64_t pos[3] = {};
        read(pos, sizeof pos);
        if (pos[0] < 0 || pos[0] > pos[1] || pos[1] > pos[2] || std::uint64_t(pos[2]) > size)
            throw bad("grid offsets outside the file");
        if (std::uint64_t(pos[2]) < at || std::uint64_t(pos[0]) < at) throw bad("grid ends before its descriptor");
        // The grid's own metadata (fuzzing: a 2 GB string there, 5.9 GB resident): it opens
        // the grid's data, after the compression flags, and ends before its tree.
        in.seekg(std::streamoff(pos[0]));
        at = std::uint64_t(pos[0]);
        const std::uint64_t end = std::uint64_t(pos[1]);
        const auto within = [&](std::uint64_t n, const char* what) {
            if (n > end - std::min(at, end)) throw bad(std::string("grid ") + what + " longer than its block");
            skip(n, what);
        };
        // Compression flags: only uncompressed grids are read. OpenVDB 10's bloscFromStream
        // reads a chunk of the size the file declares before comparing it with its buffer
        // (fuzzing: a heap overflow), Blosc itself trusts the compressed size in its own
        // header, and uncompressed values are read in the sizes the node masks give.
        if (version >= 222) {
            const std::uint32_t flags = u32();
            if (flags & ~std::uint32_t(openvdb::io::COMPRESS_ACTIVE_MASK))
                throw bad(std::string(flags & openvdb::io::COMPRESS_BLOSC ? "Blosc" : "ZIP or unknown") +
                          "-compressed grid (topomatch writes and reads uncompressed fields)");
        }
        const std::uint32_t gridMetas = u32();
        if (gridMetas > (end - std::min(at, end)) / 12) throw bad("grid metadata count");
        for (std::uint32_t m = 0; m < gridMetas; ++m) {
            within(u32(), "metadata name");
            within(u32(), "metadata type");
            within(u32(), "metadata value");
        }
        in.seekg(std::streamoff(pos[2])); // the next descriptor follows this grid
        at = std::uint64_t(pos[2]);
    }
}

} // namespace

Field readField(const std::string& path) {
    requireInputFile(path, "field file");
    openvdb::initialize();
    checkVdbLayout(path);
    Field f;
    openvdb::MetaMap::Ptr meta;
    openvdb::GridPtrVecPtr grids;
    try {
        openvdb::io::File file(path);
        file.open(false);
        meta = file.getMetadata();
        grids = file.getGrids();
        file.close();
    } catch (const std::bad_alloc&) {
        throw InputError(path + ": cannot read as a VDB file (a size in it is out of range)");
    } catch (const std::exception& e) {
        // OpenVDB quotes what it read: a damaged file can put a gigabyte of bytes into the
        // message (found by fuzzing). One short printable line is kept.
        std::string why;
        for (const char* c = e.what(); *c && why.size() < 160; ++c) why += std::isprint((unsigned char)*c) ? *c : '?';
        while (!why.empty() && why.back() == ' ') why.pop_back();
        throw InputError(path + ": cannot read as a VDB file (" + why + ")");
    }
    for (auto& g : *grids) {
        auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (!fg) continue;
        if (g->getName() == "sdf") f.sdf = fg;
        if (g->getName() == "density") f.density = fg;
    }
    if (!f.sdf || !f.density)
        throw InputError(path + ": not a topomatch field (float grids 'sdf' and 'density' expected)");
    try {
        f.rho = meta->metaValue<double>("rho");
        f.vmax = meta->metaValue<double>("vmax");
        f.voxel_size = meta->metaValue<double>("voxel_size");
        f.side = parseSide(meta->metaValue<std::string>("side"));
        if (auto m = (*meta)["iterations"]) f.iterations = meta->metaValue<int32_t>("iterations");
        if (auto m = (*meta)["residual"]) f.residual = meta->metaValue<double>("residual");
        if (auto m = (*meta)["unit"]) f.unit = meta->metaValue<double>("unit");
    } catch (const InputError&) {
        throw InputError(path + ": metadata 'side' is neither inner nor outer");
    } catch (const std::exception&) {
        throw InputError(path + ": metadata rho, vmax, side, voxel_size missing or of the wrong type");
    }
    if (!(f.rho > 0.0) || !(f.voxel_size > 0.0) || !std::isfinite(f.vmax) || gridUnit(f.unit) != f.unit)
        throw InputError(path + ": metadata rho/voxel_size/vmax/unit out of range");
    f.active_voxels = f.density->activeVoxelCount();
    return f;
}

} // namespace topomatch
