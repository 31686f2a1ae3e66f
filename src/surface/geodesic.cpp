// Fast marching on triangle meshes with planar unfolding, and edge Dijkstra for comparison.
#include "topomatch/geodesic.h"

#include "quad_heap.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace topomatch {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
} // namespace

/// Per-query state, reset lazily by generation stamps so local queries cost what they visit.
struct GeodesicSolver::Scratch {
    struct State {
        double dist = kInf;
        unsigned seen = 0, done = 0; // generation stamps: valid / accepted in this query
    };
    std::vector<State> state;
    QuadHeap<std::uint64_t> heap; // (float distance bits, vertex)
    unsigned gen = 0;
    void begin(std::size_t n) {
        if (state.size() != n) state.assign(n, State{}), gen = 0;
        if (++gen == 0) state.assign(n, State{}), gen = 1;
        heap.clear();
    }
    double get(int v) const { return state[v].seen == gen ? state[v].dist : kInf; }
    bool accepted(int v) const { return state[v].done == gen; }
    void accept(int v) { state[v].done = gen; }
    void set(int v, double d) { state[v].dist = d, state[v].seen = gen; }
    // Keys order by distance rounded to float (monotone, so the order is kept up to ties,
    // which go to the lower vertex), then by vertex: integer compares and no stale-entry
    // bookkeeping, as a vertex is accepted at its first pop, which carries its least key.
    void push(double d, int v) {
        const float f = float(d);
        std::uint32_t bits;
        std::memcpy(&bits, &f, sizeof bits);
        heap.push((std::uint64_t(bits) << 32) | std::uint32_t(v));
    }
    int top() const { return int(heap.top() & 0xffffffffu); }
    int pop() { return int(heap.pop() & 0xffffffffu); }
};

GeodesicSolver::Scratch& GeodesicSolver::localScratch() {
    thread_local Scratch s;
    return s;
}

namespace {
/// Breadth-first order of the vertices (component by component, from the lowest index), so
/// that a front's neighbours sit close together in memory.
std::vector<int> breadthFirstOrder(const Mesh& mesh, const VertexFaces& adjacency) {
    const int n = int(mesh.vertices.size());
    std::vector<int> order;
    order.reserve(std::size_t(n));
    std::vector<char> seen(std::size_t(n), 0);
    for (int root = 0; root < n; ++root) {
        if (seen[root]) continue;
        seen[root] = 1;
        order.push_back(root);
        for (std::size_t head = order.size() - 1; head < order.size(); ++head) {
            const int v = order[head];
            for (int k = adjacency.start[v]; k < adjacency.start[v + 1]; ++k)
                for (int w : mesh.faces[adjacency.faces[k]])
                    if (!seen[w]) seen[w] = 1, order.push_back(w);
        }
    }
    return order;
}
} // namespace

GeodesicSolver::GeodesicSolver(const Mesh& mesh, Method method) : method_(method) {
    const std::size_t n = mesh.vertices.size();
    for (const auto& t : mesh.faces)
        for (int v : t)
            if (v < 0 || std::size_t(v) >= n) throw std::invalid_argument("GeodesicSolver: face index out of range");
    const VertexFaces adjacency(mesh);
    original_ = breadthFirstOrder(mesh, adjacency);
    internal_.assign(n, 0);
    for (std::size_t i = 0; i < n; ++i) internal_[std::size_t(original_[i])] = int(i);
    double total = 0.0;
    for (const auto& t : mesh.faces)
        for (int k = 0; k < 3; ++k) total += (mesh.vertices[t[(k + 1) % 3]] - mesh.vertices[t[(k + 2) % 3]]).norm();
    slack_ = mesh.faces.empty() ? 0.0 : 2.0 * total / double(3 * mesh.faces.size());
    // Two corners per incident face, stored per (reordered) vertex so a march reads them in
    // sequence.
    start_.assign(n + 1, 0);
    corners_.reserve(2 * adjacency.faces.size());
    for (std::size_t i = 0; i < n; ++i) {
        const int v = original_[i];
        for (int k = adjacency.start[v]; k < adjacency.start[v + 1]; ++k) {
            const auto& t = mesh.faces[adjacency.faces[k]];
            const int iv = t[0] == v ? 0 : t[1] == v ? 1 : 2;
            for (int step = 1; step <= 2; ++step) {
                const int w = t[(iv + step) % 3], u = t[(iv + 3 - step) % 3];
                const Eigen::Vector3d &P = mesh.vertices[v], &W = mesh.vertices[w], &U = mesh.vertices[u];
                const double vw = (W - P).norm(), uw = (W - U).norm(), vu = (U - P).norm();
                double wx = 0.0, wy = 0.0;
                if (vu > 0.0) {
                    wx = (vw * vw - uw * uw + vu * vu) / (2.0 * vu);
                    wy = std::sqrt(std::max(0.0, vw * vw - wx * wx));
                }
                const Corner c{internal_[w], internal_[u], float(vw), float(vu), float(wx), float(wy)};
                corners_.push_back(c);
            }
        }
        start_[i + 1] = int(corners_.size());
    }
}

/// Distance at w through triangle (v, w, u) from the accepted values dv, du: the triangle
/// is unfolded with v at the origin and u on the +x axis (w at (wx, wy), wy > 0), and the
/// virtual point source at distances dv, du lies below the axis. Infinity where the straight
/// line from it to w would not cross the side vu: the march keeps the edge paths dv + |vw|
/// (and u's own expansion offered du + |uw|).
double GeodesicSolver::unfold(const Corner& c, double dv, double du) {
    const double vu = c.vu, wx = c.wx, wy = c.wy;
    if (vu <= 0.0 || wy <= 0.0) return kInf;
    const double sx = (dv * dv - du * du + vu * vu) * (0.5 / vu);
    const double sy2 = dv * dv - sx * sx;
    if (sy2 < 0.0) return kInf; // the two distances are not a point source's
    const double sy = -std::sqrt(sy2);
    // The line from the source (sx, sy) to w crosses the axis at x0 = sx + (wx - sx)(-sy)/(wy - sy);
    // 0 <= x0 <= vu, multiplied out by wy - sy > 0.
    const double cross = sx * wy - wx * sy;
    if (cross < 0.0 || cross > vu * (wy - sy)) return kInf;
    const double ex = wx - sx, ey = wy - sy;
    return std::sqrt(ex * ex + ey * ey);
}

template <class Accept>
void GeodesicSolver::march(Scratch& s, const std::vector<int>& sources, Accept&& accept) const {
    s.begin(internal_.size());
    for (int source : sources) {
        const int v = internal_[std::size_t(checked(source))];
        s.set(v, 0.0);
        s.push(0.0, v);
    }
    const bool fmm = method_ == Method::FastMarching;
    while (!s.heap.empty()) {
        const int v = s.pop();
        if (s.accepted(v)) continue;
        // The next vertex to leave the heap is most likely the present top: its corners are
        // fetched while this one is expanded (a march is mostly waiting on corner loads).
        if (!s.heap.empty()) {
            const char* next = reinterpret_cast<const char*>(corners_.data() + start_[s.top()]);
            for (int line = 0; line < 5; ++line) __builtin_prefetch(next + 64 * line);
        }
        const double dv = s.get(v);
        s.accept(v);
        const Visit visit = accept(original_[std::size_t(v)], dv);
        if (visit == Visit::Stop) return;
        if (visit == Visit::Skip) continue;
        for (int k = start_[v]; k < start_[v + 1]; ++k) {
            const Corner& c = corners_[std::size_t(k)];
            if (s.accepted(c.w)) continue;
            double nd = dv + c.vw;
            if (fmm && s.accepted(c.u)) nd = std::min(nd, unfold(c, dv, s.get(c.u)));
            if (nd < s.get(c.w)) {
                s.set(c.w, nd);
                s.push(nd, c.w);
            }
        }
    }
}

int GeodesicSolver::checked(int v) const {
    if (v < 0 || std::size_t(v) >= internal_.size()) throw std::out_of_range("GeodesicSolver: vertex out of range");
    return v;
}

std::vector<double> GeodesicSolver::distances(const std::vector<int>& sources, double radius) const {
    std::vector<double> d(internal_.size(), kInf);
    march(localScratch(), sources, [&](int v, double dv) {
        if (dv > radius) return Visit::Stop; // accepted in order: every later one is farther
        d[v] = dv;
        return Visit::Expand;
    });
    return d;
}

void GeodesicSolver::update(std::vector<double>& d, int source) const {
    if (d.size() != internal_.size()) throw std::invalid_argument("GeodesicSolver::update: wrong size");
    // Stop where an earlier source is closer by more than a band of a few edges: inside the
    // band this march still feeds the updates of the vertices just past the boundary between
    // the two sources' regions.
    march(localScratch(), {source}, [&](int v, double dv) {
        if (dv >= d[v] + slack_) return Visit::Skip;
        d[v] = std::min(d[v], dv);
        return Visit::Expand;
    });
}

double GeodesicSolver::distance(int from, const std::vector<int>& to) const {
    Scratch& s = localScratch();
    std::vector<int> wanted = to;
    std::sort(wanted.begin(), wanted.end());
    for (int v : wanted) checked(v);
    double found = kInf;
    march(s, {from}, [&](int v, double dv) {
        if (std::binary_search(wanted.begin(), wanted.end(), v)) {
            found = dv;
            return Visit::Stop;
        }
        return Visit::Expand;
    });
    return found;
}

DistanceRows GeodesicSolver::distanceRows(const std::vector<int>& sources, double radius) const {
    const std::size_t n = internal_.size();
    DistanceRows rows(Eigen::Index(sources.size()), Eigen::Index(n));
    for (int v : sources) checked(v);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, sources.size(), 1), [&](const auto& range) {
        for (std::size_t k = range.begin(); k != range.end(); ++k) {
            Scratch& s = localScratch();
            float* row = rows.row(Eigen::Index(k)).data();
            std::fill(row, row + n, std::numeric_limits<float>::infinity());
            march(s, {sources[k]}, [&](int v, double dv) {
                if (dv > radius) return Visit::Stop;
                row[v] = float(dv);
                return Visit::Expand;
            });
        }
    });
    return rows;
}

NearDistances GeodesicSolver::nearDistances(const std::vector<int>& sources, double radius) const {
    const std::size_t n = internal_.size();
    for (int v : sources) checked(v);
    // Each march lists what it reaches; the lists are then laid out by vertex, in source order.
    std::vector<std::vector<std::pair<int, float>>> reached(sources.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, sources.size(), 1), [&](const auto& range) {
        for (std::size_t k = range.begin(); k != range.end(); ++k) {
            auto& list = reached[k];
            march(localScratch(), {sources[k]}, [&](int v, double dv) {
                if (dv > radius) return Visit::Stop;
                list.emplace_back(v, float(dv));
                return Visit::Expand;
            });
        }
    });
    NearDistances out;
    out.sources = sources.size();
    out.start.assign(n + 1, 0);
    for (const auto& list : reached)
        for (const auto& e : list) ++out.start[std::size_t(e.first) + 1];
    for (std::size_t v = 0; v < n; ++v) out.start[v + 1] += out.start[v];
    out.source.resize(std::size_t(out.start[n]));
    out.distance.resize(std::size_t(out.start[n]));
    std::vector<int> fill(out.start.begin(), out.start.end() - 1);
    for (std::size_t k = 0; k < reached.size(); ++k)
        for (const auto& [v, d] : reached[k]) {
            const std::size_t at = std::size_t(fill[std::size_t(v)]++);
            out.source[at] = int(k);
            out.distance[at] = d;
        }
    return out;
}

SampleDistances GeodesicSolver::sampleDistances(const std::vector<int>& samples) const {
    SampleDistances out;
    out.rows = distanceRows(samples);
    const Eigen::Index m = Eigen::Index(samples.size());
    out.between.resize(m, m);
    for (Eigen::Index k = 0; k < m; ++k) {
        out.between(k, k) = 0.0;
        for (Eigen::Index l = k + 1; l < m; ++l)
            out.between(k, l) = out.between(l, k) = double(out.rows(k, samples[std::size_t(l)]));
    }
    return out;
}

} // namespace topomatch
