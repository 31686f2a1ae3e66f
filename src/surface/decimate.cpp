// Quadric-error edge collapses onto existing vertices, with the link condition and no flips.
#include "topomatch/decimate.h"

#include "quad_heap.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

namespace topomatch {

namespace {

/// Symmetric 4×4 quadric, upper triangle.
struct Quadric {
    double a[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    void addPlane(const Eigen::Vector3d& n, double d, double w) {
        const double p[4] = {n.x(), n.y(), n.z(), d};
        int k = 0;
        for (int i = 0; i < 4; ++i)
            for (int j = i; j < 4; ++j) a[k++] += w * p[i] * p[j];
    }
    void add(const Quadric& q) {
        for (int k = 0; k < 10; ++k) a[k] += q.a[k];
    }
    double at(const Eigen::Vector3d& v) const {
        const double p[4] = {v.x(), v.y(), v.z(), 1.0};
        double s = 0.0;
        int k = 0;
        for (int i = 0; i < 4; ++i)
            for (int j = i; j < 4; ++j, ++k) s += (i == j ? 1.0 : 2.0) * a[k] * p[i] * p[j];
        return s;
    }
};

Decimation unchanged(const Mesh& mesh, std::string why = {}) {
    Decimation d;
    d.short_of_target = std::move(why);
    d.mesh = mesh;
    d.original.resize(mesh.vertices.size());
    std::iota(d.original.begin(), d.original.end(), 0);
    d.representative = d.original;
    return d;
}

/// A collapse of `from` onto `to` at quadric cost `cost`; ordered by cost, then the vertices.
/// An edge is queued once, in its cheaper direction, and `deferred` says that the other
/// direction is due when this one comes up: its key is never smaller, so queueing it then
/// hands out the same sequence as queueing both at once, from a queue half the size.
struct Candidate {
    double cost;
    int from;
    std::uint32_t bits; // `to`, and `deferred` in the high bit
    int to() const { return int(bits & 0x7fffffffu); }
    bool deferred() const { return (bits >> 31) != 0; }
    bool operator<(const Candidate& o) const {
        if (cost != o.cost) return cost < o.cost;
        if (from != o.from) return from < o.from;
        return to() < o.to();
    }
};

/// The coarse mesh of the vertices still `alive` and the faces still alive, each input vertex
/// represented by the survivor its chain of `parent`s (collapsed onto) ends at.
Decimation survivors(const Mesh& mesh, const std::vector<char>& alive, const std::vector<int>& parent,
                     const std::vector<std::array<int, 3>>& faces, const std::vector<char>& faceAlive) {
    const std::size_t n = mesh.vertices.size();
    Decimation d;
    d.decimated = true;
    std::vector<int> coarse(n, -1);
    for (std::size_t v = 0; v < n; ++v)
        if (alive[v]) {
            coarse[v] = int(d.original.size());
            d.original.push_back(int(v));
            d.mesh.vertices.push_back(mesh.vertices[v]);
        }
    d.representative.resize(n);
    for (std::size_t v = 0; v < n; ++v) {
        int u = int(v);
        while (coarse[std::size_t(u)] < 0) u = parent[std::size_t(u)];
        d.representative[v] = coarse[std::size_t(u)];
    }
    for (std::size_t f = 0; f < faces.size(); ++f)
        if (faceAlive[f])
            d.mesh.faces.push_back({coarse[std::size_t(faces[f][0])], coarse[std::size_t(faces[f][1])], coarse[std::size_t(faces[f][2])]});
    return d;
}

/// Boundary vertices (on an edge with one face) and vertices on an edge with more than two
/// faces (locked: kept as they are), into `boundary` and `locked`.
void markBoundary(const std::vector<std::array<int, 3>>& faces, std::vector<char>& boundary, std::vector<char>& locked) {
    std::vector<std::pair<int, int>> edges;
    for (const auto& t : faces)
        for (int k = 0; k < 3; ++k) edges.emplace_back(std::min(t[k], t[(k + 1) % 3]), std::max(t[k], t[(k + 1) % 3]));
    std::sort(edges.begin(), edges.end());
    for (std::size_t i = 0; i < edges.size();) {
        std::size_t j = i;
        while (j < edges.size() && edges[j] == edges[i]) ++j;
        if (j - i == 1) boundary[std::size_t(edges[i].first)] = boundary[std::size_t(edges[i].second)] = 1;
        if (j - i > 2) locked[std::size_t(edges[i].first)] = locked[std::size_t(edges[i].second)] = 1;
        i = j;
    }
}

/// Locks the vertices whose faces make more than one fan (faces sharing an edge at the vertex).
void lockPinchedVertices(const std::vector<std::array<int, 3>>& faces, const std::vector<std::vector<int>>& around,
                         std::vector<char>& locked) {
    for (std::size_t v = 0; v < around.size(); ++v) {
        const auto& fs = around[v];
        std::vector<int> root(fs.size());
        std::iota(root.begin(), root.end(), 0);
        const auto find = [&](int x) {
            while (root[std::size_t(x)] != x) x = root[std::size_t(x)] = root[std::size_t(root[std::size_t(x)])];
            return x;
        };
        for (std::size_t p = 0; p < fs.size(); ++p)
            for (std::size_t q = p + 1; q < fs.size(); ++q) {
                int shared = 0;
                for (int x : faces[std::size_t(fs[p])])
                    for (int y : faces[std::size_t(fs[q])])
                        shared += x == y && std::size_t(x) != v;
                if (shared > 0) root[std::size_t(find(int(p)))] = find(int(q));
            }
        int fans = 0;
        for (std::size_t p = 0; p < fs.size(); ++p) fans += find(int(p)) == int(p);
        if (fans > 1) locked[v] = 1;
    }
}

/// The state of one run of collapses: faces as they stand, which vertices and faces are alive,
/// the quadrics and the queue of candidate collapses.
class Collapses {
public:
    Collapses(const Mesh& mesh, bool lockPinched) : mesh_(mesh), n_(mesh.vertices.size()) {
        faces_ = mesh.faces;
        faceAlive_.assign(faces_.size(), 1);
        alive_.assign(n_, 1);
        boundary_.assign(n_, 0);
        locked_.assign(n_, 0);
        around_.resize(n_); // faces at each vertex (dead ones dropped lazily)
        for (std::size_t f = 0; f < faces_.size(); ++f)
            for (int v : faces_[f]) around_[std::size_t(v)].push_back(int(f));
        markBoundary(faces_, boundary_, locked_);
        if (lockPinched) lockPinchedVertices(faces_, around_, locked_);
        // Positions relative to the bounding-box centre: a quadric's plane offsets d = -n·p square
        // to |p|², which cancels catastrophically for shapes far from the origin.
        const auto [lo, hi] = bounds(mesh);
        const Eigen::Vector3d centre = 0.5 * (lo + hi);
        P_ = mesh.vertices;
        for (auto& p : P_) p -= centre;
        Q_.resize(n_);
        for (const auto& t : faces_) {
            const Eigen::Vector3d c = (P_[t[1]] - P_[t[0]]).cross(P_[t[2]] - P_[t[0]]);
            const double len = c.norm();
            if (len <= 0.0) continue;
            const Eigen::Vector3d nrm = c / len;
            for (int v : t) Q_[std::size_t(v)].addPlane(nrm, -nrm.dot(P_[t[0]]), 0.5 * len);
        }
        parent_.assign(n_, -1);
        heap_.reserve(8 * n_);
        remaining_ = n_;
    }

    std::size_t remaining() const { return remaining_; }
    bool queueEmpty() const { return heap_.empty(); }

    /// Every edge queued again; `keepThree` false lets vertices with three neighbours move.
    void queueAll(bool keepThree) {
        keepThree_ = keepThree;
        for (int v = 0; v < int(n_); ++v) {
            if (!alive_[std::size_t(v)]) continue;
            neighbours(v, ring_);
            for (int w : ring_)
                if (w > v) push(v, w);
        }
    }

    /// The next candidate off the queue, collapsed if it is current and allowed.
    void step() {
        // Most entries go out of date before they come up: each collapse queues the edges
        // at its vertex again (85 % of what a run on a 320K-vertex mesh hands out is out of
        // date). Once the entries queued since the last sweep are half the queue, those out
        // of date are dropped in one pass rather than sifted out one by one: a pop deep in a
        // queue of a million entries is mostly cache misses (a quarter less time here). An
        // out-of-date entry never becomes current again (a change at either vertex queues
        // the edge anew at its cost then), so the current ones come up in the same order.
        if (pushed_ > heap_.size() / 2 + 4096) {
            heap_.compact([&](const Candidate& e) {
                return alive_[std::size_t(e.from)] && alive_[std::size_t(e.to())] && cost(e.from, e.to()) == e.cost;
            });
            pushed_ = 0;
        }
        const Candidate c = heap_.pop();
        const int a = c.from, b = c.to();
        // A candidate is out of date when a collapse into one of its vertices changed the
        // quadrics since: its cost is no longer the current one, and the edge was queued again
        // then. (One whose cost came out the same is the twin of the current candidate, which
        // has the same key.) A current one brings its edge's other direction, still at the
        // cost it had when queued.
        if (!alive_[std::size_t(a)] || !alive_[std::size_t(b)] || cost(a, b) != c.cost) return;
        if (c.deferred()) heap_.push({cost(b, a), b, std::uint32_t(a)}), ++pushed_;
        if (allowed(a, b)) collapse(a, b);
    }

    /// The coarse mesh as it stands.
    Decimation survivors() const { return topomatch::survivors(mesh_, alive_, parent_, faces_, faceAlive_); }

private:
    static constexpr double kTurn = 0.5;
    static constexpr double kSliver = 0.1;

    void neighbours(int v, std::vector<int>& out) {
        out.clear();
        auto& fs = around_[std::size_t(v)];
        fs.erase(std::remove_if(fs.begin(), fs.end(), [&](int f) { return !faceAlive_[std::size_t(f)]; }), fs.end());
        for (int f : fs)
            for (int w : faces_[std::size_t(f)])
                if (w != v) out.push_back(w);
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
    }

    double cost(int from, int to) const {
        Quadric q = Q_[std::size_t(from)];
        q.add(Q_[std::size_t(to)]);
        return q.at(P_[std::size_t(to)]);
    }

    /// Both directions of edge uv (a boundary vertex is never moved), the cheaper one queued.
    void push(int u, int v) {
        if (locked_[std::size_t(u)] || locked_[std::size_t(v)]) return; // non-manifold: kept as it is
        bool uv = !boundary_[std::size_t(u)], vu = !boundary_[std::size_t(v)];
        if (!uv && !vu) return;
        Candidate a{uv ? cost(u, v) : 0.0, u, std::uint32_t(v)}, b{vu ? cost(v, u) : 0.0, v, std::uint32_t(u)};
        if (!uv || (vu && b < a)) std::swap(a, b), std::swap(uv, vu);
        if (vu) a.bits |= 0x80000000u;
        heap_.push(a);
        ++pushed_;
    }

    /// Whether a may move onto b: they are neighbours, neither keeps its three neighbours, the
    /// link condition holds and no face turns over, collapses or becomes a sliver.
    bool allowed(int a, int b) {
        neighbours(a, ring_);
        if (!std::binary_search(ring_.begin(), ring_.end(), b)) return false;
        neighbours(b, ringB_);
        if ((keepThree_ && ring_.size() <= 3) || ringB_.size() <= 3) return false;
        // Link condition: the common neighbours are exactly the vertices opposite the edge.
        common_.clear();
        std::set_intersection(ring_.begin(), ring_.end(), ringB_.begin(), ringB_.end(), std::back_inserter(common_));
        int opposite = 0;
        for (int f : around_[std::size_t(a)]) {
            const auto& t = faces_[std::size_t(f)];
            if (t[0] == b || t[1] == b || t[2] == b) ++opposite;
        }
        if (opposite != 2 || common_.size() != 2) return false;
        // No face may turn over or collapse when a moves onto b.
        for (int f : around_[std::size_t(a)]) {
            const auto& t = faces_[std::size_t(f)];
            if (t[0] == b || t[1] == b || t[2] == b) continue;
            Eigen::Vector3d p[3], q[3];
            for (int k = 0; k < 3; ++k) p[k] = q[k] = P_[std::size_t(t[k])];
            for (int k = 0; k < 3; ++k)
                if (t[k] == a) q[k] = P_[std::size_t(b)];
            const Eigen::Vector3d before = (p[1] - p[0]).cross(p[2] - p[0]), after = (q[1] - q[0]).cross(q[2] - q[0]);
            const double la = after.norm(), lb = before.norm();
            // Not turned by more than ~60°, and no sliver: fast marching loses accuracy on
            // needle triangles (2·area / longest side² ≥ 0.1, about a 6° smallest angle).
            const double longest =
                std::max({(q[1] - q[0]).squaredNorm(), (q[2] - q[1]).squaredNorm(), (q[0] - q[2]).squaredNorm()});
            if (la <= 1e-12 * lb || before.dot(after) <= kTurn * la * lb || la < kSliver * longest) return false;
        }
        return true;
    }

    void collapse(int a, int b) {
        for (int f : around_[std::size_t(a)]) {
            auto& t = faces_[std::size_t(f)];
            if (t[0] == b || t[1] == b || t[2] == b) {
                faceAlive_[std::size_t(f)] = 0;
                continue;
            }
            for (int& v : t)
                if (v == a) v = b;
            around_[std::size_t(b)].push_back(f);
        }
        around_[std::size_t(a)].clear();
        alive_[std::size_t(a)] = 0;
        parent_[std::size_t(a)] = b;
        Q_[std::size_t(b)].add(Q_[std::size_t(a)]);
        --remaining_;
        // Only b's quadric changed (no vertex moves), so only the edges at b get new costs;
        // the others stay valid in the queue and are checked again when they come up.
        neighbours(b, ringB_);
        for (int w : ringB_) push(w, b);
    }

    const Mesh& mesh_;
    std::size_t n_;
    std::vector<std::array<int, 3>> faces_;
    std::vector<char> faceAlive_, alive_, boundary_, locked_;
    std::vector<std::vector<int>> around_;
    std::vector<Eigen::Vector3d> P_;
    std::vector<Quadric> Q_;
    std::vector<int> parent_;
    // Sifting through this queue is most of decimate()'s time: it holds every edge and queues
    // the edges at a collapsed-into vertex again, and most of what it hands out is out of date,
    // hence 16-byte candidates, one per edge, in a 4-ary heap.
    QuadHeap<Candidate> heap_;
    std::size_t pushed_ = 0; // entries queued since the last sweep of those out of date
    std::size_t remaining_ = 0;
    bool keepThree_ = true;
    std::vector<int> ring_, ringB_, common_;
};

} // namespace

Decimation decimate(const Mesh& mesh, std::size_t targetVertices, bool lockNonManifold, bool persist) {
    return std::move(decimate(mesh, std::vector<std::size_t>{targetVertices}, lockNonManifold, persist).front());
}

std::vector<Decimation> decimate(const Mesh& mesh, const std::vector<std::size_t>& targets, bool lockNonManifold,
                                 bool persist) {
    const std::size_t n = mesh.vertices.size();
    std::vector<Decimation> out(targets.size());
    // The sizes to reach by collapses, largest first; the others come back as they are.
    std::vector<std::size_t> due;
    for (std::size_t i = 0; i < targets.size(); ++i) {
        if (targets[i] >= n)
            out[i] = unchanged(mesh);
        else if (targets[i] < 4)
            out[i] = unchanged(mesh, "no closed surface has fewer than 4 vertices: " + std::to_string(targets[i]) +
                                         " asked for, the mesh kept as it was");
        else
            due.push_back(i);
    }
    if (due.empty()) return out;
    std::stable_sort(due.begin(), due.end(), [&](std::size_t a, std::size_t b) { return targets[a] > targets[b]; });
    const Topology topology = analyzeTopology(mesh);
    const auto allUnchanged = [&](const std::string& why) {
        for (std::size_t i : due) out[i] = unchanged(mesh, why);
        return out;
    };
    if (topology.vertices != n)
        return allUnchanged(std::to_string(n - topology.vertices) + " vertices in no face: the mesh kept as it was");
    if (!lockNonManifold && (topology.nonmanifold_edges > 0 || topology.nonmanifold_vertices > 0))
        return allUnchanged("non-manifold (and not asked to lock those vertices): the mesh kept as it was");

    Collapses run(mesh, topology.nonmanifold_vertices > 0);
    run.queueAll(true);
    // A vertex with three neighbours is not moved at first. On fine meshes (a TOPKIDS kid
    // subdivided twice and jittered, 137K vertices, stalled at 7.4K of the 1000 asked for)
    // such vertices pile up where collapses were refused and block their neighbours, and the
    // queue runs dry: with `persist`, every edge is then queued again with such vertices
    // allowed to move (their one remaining face is checked like any other; only a
    // tetrahedron would fold, and there b has three neighbours too), pass after pass while a
    // pass collapses anything.
    std::size_t atLastPass = n + 1;
    // Nothing in a collapse depends on the size asked for: the smaller copies are the same
    // run carried on, each the copy that run alone to its size would give.
    for (std::size_t i : due) {
        const std::size_t target = targets[i];
        while (run.remaining() > target) {
            if (run.queueEmpty()) {
                if (!persist || run.remaining() == atLastPass) break;
                atLastPass = run.remaining();
                run.queueAll(false);
                continue;
            }
            run.step();
        }
        out[i] = run.survivors();
        if (run.remaining() > target)
            out[i].short_of_target = "stopped at " + std::to_string(run.remaining()) + " of the " + std::to_string(target) +
                                     " vertices asked for: every collapse left would change the topology, turn or thin a "
                                     "face, or move a boundary vertex" +
                                     (persist ? std::string()
                                              : std::string(" or a vertex with three neighbours (persist lets those move)"));
    }
    return out;
}

} // namespace topomatch
