// Topology of triangle meshes: edges, manifoldness, components, genus, hole capping.
#include "topomatch/mesh.h"

#include "topomatch/errors.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <numeric>
#include <unordered_map>

namespace topomatch {

const char* sideName(Side side) { return side == Side::Inner ? "inner" : "outer"; }

Side parseSide(const std::string& name) {
    if (name == "inner") return Side::Inner;
    if (name == "outer") return Side::Outer;
    throw InputError(name + ": expected inner or outer");
}

namespace {

struct UnionFind {
    std::vector<int> parent;
    explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
    int find(int x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    }
    void unite(int a, int b) {
        a = find(a), b = find(b);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
};

/// Small scratch array on the stack, growing onto the heap for rare high-valence vertices.
template <class T, int N = 64>
struct Scratch {
    T local[N];
    std::vector<T> heap;
    T* data = local;
    void resize(std::size_t n) {
        if (n > std::size_t(N)) heap.resize(n), data = heap.data();
        else data = local;
    }
};

} // namespace

VertexFaces::VertexFaces(const Mesh& mesh) : start(mesh.vertices.size() + 1, 0) {
    for (const auto& t : mesh.faces)
        for (int v : t) ++start[v + 1];
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) start[v + 1] += start[v];
    faces.resize(start.back());
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int f = 0; f < int(mesh.faces.size()); ++f)
        for (int v : mesh.faces[f]) faces[fill[v]++] = f;
}

VertexNeighbours::VertexNeighbours(const Mesh& mesh) : start(mesh.vertices.size() + 1, 0) {
    std::vector<std::vector<int>> rows(mesh.vertices.size());
    for (const auto& t : mesh.faces)
        for (int e = 0; e < 3; ++e) {
            const int a = t[e], b = t[(e + 1) % 3];
            if (a == b) continue;
            rows[std::size_t(a)].push_back(b);
            rows[std::size_t(b)].push_back(a);
        }
    for (std::size_t v = 0; v < rows.size(); ++v) {
        std::sort(rows[v].begin(), rows[v].end());
        rows[v].erase(std::unique(rows[v].begin(), rows[v].end()), rows[v].end());
        start[v + 1] = start[v] + int(rows[v].size());
    }
    vertices.reserve(std::size_t(start.back()));
    for (const auto& r : rows) vertices.insert(vertices.end(), r.begin(), r.end());
}

BreadthFirst breadthFirst(const VertexNeighbours& neighbours, const std::vector<char>& from) {
    BreadthFirst out;
    out.depth.assign(from.size(), -1);
    std::vector<int> front;
    for (std::size_t v = 0; v < from.size(); ++v)
        if (from[v]) out.depth[v] = 0, front.push_back(int(v));
    for (int k = 1; !front.empty(); ++k) {
        const std::size_t first = out.reached.size();
        for (int v : front)
            for (int w : neighbours[std::size_t(v)])
                if (out.depth[std::size_t(w)] < 0) out.depth[std::size_t(w)] = k, out.reached.push_back(w);
        front.assign(out.reached.begin() + std::ptrdiff_t(first), out.reached.end());
    }
    return out;
}

std::vector<int> faceComponents(const Mesh& mesh, int* count) {
    UnionFind uf(mesh.vertices.size());
    for (const auto& t : mesh.faces) {
        uf.unite(t[0], t[1]);
        uf.unite(t[1], t[2]);
    }
    std::vector<int> label(mesh.faces.size()), rootLabel(mesh.vertices.size(), -1);
    int n = 0;
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
        int& l = rootLabel[uf.find(mesh.faces[f][0])];
        if (l < 0) l = n++;
        label[f] = l;
    }
    if (count) *count = n;
    return label;
}

Topology analyzeTopology(const Mesh& mesh) {
    Topology topo;
    topo.faces = mesh.faces.size();
    const VertexFaces vf(mesh);
    const std::size_t nv = mesh.vertices.size();
    Scratch<int> nbrs, linkA, linkB, ids, parent, degree;
    for (std::size_t v = 0; v < nv; ++v) {
        const int* inc = vf.faces.data() + vf.start[v];
        const int k = vf.start[v + 1] - vf.start[v];
        if (k == 0) continue;
        ++topo.vertices;
        // The link: for each incident face the edge opposite v.
        linkA.resize(k), linkB.resize(k), nbrs.resize(2 * k);
        int nn = 0;
        for (int i = 0; i < k; ++i) {
            const auto& t = mesh.faces[inc[i]];
            const int c = t[0] == int(v) ? 0 : t[1] == int(v) ? 1 : 2;
            linkA.data[i] = t[(c + 1) % 3];
            linkB.data[i] = t[(c + 2) % 3];
            nbrs.data[nn++] = linkA.data[i];
            nbrs.data[nn++] = linkB.data[i];
        }
        // Edges v–w: each neighbour w appears once per face on that edge. Count edges once
        // (at their smaller end) and classify them by multiplicity.
        std::sort(nbrs.data, nbrs.data + nn);
        int distinct = 0;
        for (int i = 0; i < nn;) {
            int j = i;
            while (j < nn && nbrs.data[j] == nbrs.data[i]) ++j;
            const int mult = j - i;
            ++distinct;
            if (nbrs.data[i] > int(v)) {
                ++topo.edges;
                if (mult == 1) ++topo.boundary_edges;
                else if (mult > 2) ++topo.nonmanifold_edges;
            }
            i = j;
        }
        // The link graph on the distinct neighbours must be connected with degree <= 2.
        ids.resize(distinct), parent.resize(distinct), degree.resize(distinct);
        int d = 0;
        for (int i = 0; i < nn; ++i)
            if (i == 0 || nbrs.data[i] != nbrs.data[i - 1]) ids.data[d++] = nbrs.data[i];
        auto id = [&](int x) { return int(std::lower_bound(ids.data, ids.data + d, x) - ids.data); };
        for (int i = 0; i < d; ++i) parent.data[i] = i, degree.data[i] = 0;
        auto find = [&](int x) {
            while (parent.data[x] != x) x = parent.data[x] = parent.data[parent.data[x]];
            return x;
        };
        for (int i = 0; i < k; ++i) {
            const int a = id(linkA.data[i]), b = id(linkB.data[i]);
            ++degree.data[a], ++degree.data[b];
            const int ra = find(a), rb = find(b);
            if (ra != rb) parent.data[std::max(ra, rb)] = std::min(ra, rb);
        }
        bool ok = true;
        for (int i = 0; i < d && ok; ++i) ok = degree.data[i] <= 2 && find(i) == find(0);
        if (!ok) ++topo.nonmanifold_vertices;
    }

    int comps = 0;
    faceComponents(mesh, &comps);
    topo.components = std::size_t(comps);
    topo.euler = long(topo.vertices) - long(topo.edges) + long(topo.faces);
    topo.closed_manifold = topo.faces > 0 && topo.boundary_edges == 0 &&
                           topo.nonmanifold_edges == 0 && topo.nonmanifold_vertices == 0;
    if (topo.closed_manifold && topo.components == 1 && (2 - topo.euler) % 2 == 0)
        topo.genus = int((2 - topo.euler) / 2);
    return topo;
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> bounds(const Mesh& mesh) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    for (const auto& p : mesh.vertices) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    return {lo, hi};
}

double signedVolume(const Mesh& mesh) {
    if (mesh.vertices.empty()) return 0.0;
    // Relative to the centre of the bounds, for accuracy far from the origin.
    const auto [lo, hi] = bounds(mesh);
    const Eigen::Vector3d c = 0.5 * (lo + hi);
    double v = 0.0;
    for (const auto& t : mesh.faces) {
        const Eigen::Vector3d a = mesh.vertices[t[0]] - c, b = mesh.vertices[t[1]] - c,
                              d = mesh.vertices[t[2]] - c;
        v += a.dot(b.cross(d));
    }
    return v / 6.0;
}

double surfaceArea(const Mesh& mesh) {
    double a = 0.0;
    for (const auto& t : mesh.faces)
        a += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                       .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]])
                       .norm();
    return a;
}

Mesh compactVertices(const Mesh& mesh) {
    std::vector<int> remap(mesh.vertices.size(), -1);
    for (const auto& t : mesh.faces)
        for (int v : t) remap[v] = 0;
    Mesh out;
    for (std::size_t v = 0; v < remap.size(); ++v)
        if (remap[v] == 0) {
            remap[v] = int(out.vertices.size());
            out.vertices.push_back(mesh.vertices[v]);
        }
    out.faces.reserve(mesh.faces.size());
    for (const auto& t : mesh.faces) out.faces.push_back({remap[t[0]], remap[t[1]], remap[t[2]]});
    return out;
}

Mesh largestComponent(const Mesh& mesh, std::size_t* componentCount) {
    int count = 0;
    const auto label = faceComponents(mesh, &count);
    if (componentCount) *componentCount = std::size_t(count);
    if (count <= 1) return compactVertices(mesh);
    std::vector<std::size_t> size(count, 0);
    for (int l : label) ++size[l];
    const int best = int(std::max_element(size.begin(), size.end()) - size.begin());
    Mesh kept;
    kept.vertices = mesh.vertices;
    for (std::size_t f = 0; f < mesh.faces.size(); ++f)
        if (label[f] == best) kept.faces.push_back(mesh.faces[f]);
    return compactVertices(kept);
}

void flipFaces(Mesh& mesh) {
    for (auto& t : mesh.faces) std::swap(t[1], t[2]);
}

std::size_t capHoles(Mesh& mesh) {
    // Directed boundary edges: a->b used by a face while b->a is used by none (counting
    // multiplicities, so a non-manifold edge shared by three faces leaves one unmatched side).
    // The directed edges leaving each vertex, sorted (CSR): the boundary comes out in (a, b)
    // order, whatever the face order.
    const std::size_t nv = mesh.vertices.size();
    std::vector<std::size_t> first(nv + 1, 0);
    for (const auto& t : mesh.faces)
        for (int k = 0; k < 3; ++k) ++first[std::size_t(t[k]) + 1];
    for (std::size_t v = 0; v < nv; ++v) first[v + 1] += first[v];
    std::vector<int> to(first[nv]);
    {
        std::vector<std::size_t> next(first.begin(), first.end() - 1);
        for (const auto& t : mesh.faces)
            for (int k = 0; k < 3; ++k) to[next[std::size_t(t[k])]++] = t[(k + 1) % 3];
    }
    for (std::size_t v = 0; v < nv; ++v)
        std::sort(to.begin() + std::ptrdiff_t(first[v]), to.begin() + std::ptrdiff_t(first[v + 1]));
    const auto uses = [&](int a, int b) { // faces using a->b
        const auto lo = to.begin() + std::ptrdiff_t(first[std::size_t(a)]);
        const auto hi = to.begin() + std::ptrdiff_t(first[std::size_t(a) + 1]);
        const auto range = std::equal_range(lo, hi, b);
        return int(range.second - range.first);
    };
    std::vector<std::pair<int, int>> boundary;
    for (std::size_t a = 0; a < nv; ++a)
        for (std::size_t k = first[a]; k < first[a + 1];) {
            const int b = to[k];
            std::size_t e = k;
            while (e < first[a + 1] && to[e] == b) ++e;
            const int n = int(e - k), back = uses(b, int(a));
            for (int i = back; i < n; ++i) boundary.emplace_back(int(a), b);
            k = e;
        }
    if (boundary.empty()) return 0;

    // Loops = connected components of the boundary edges.
    UnionFind uf(mesh.vertices.size());
    for (auto [a, b] : boundary) uf.unite(a, b);
    std::unordered_map<int, int> loopOf;
    std::vector<Eigen::Vector3d> sum;
    std::vector<std::vector<int>> members;
    for (auto [a, b] : boundary) {
        const int r = uf.find(a);
        auto it = loopOf.find(r);
        if (it == loopOf.end()) {
            it = loopOf.emplace(r, int(sum.size())).first;
            sum.emplace_back(Eigen::Vector3d::Zero());
            members.emplace_back();
        }
        members[it->second].push_back(a);
    }
    std::vector<int> centre(sum.size());
    for (std::size_t l = 0; l < members.size(); ++l) {
        auto& m = members[l];
        std::sort(m.begin(), m.end());
        m.erase(std::unique(m.begin(), m.end()), m.end());
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (int v : m) c += mesh.vertices[v];
        centre[l] = int(mesh.vertices.size());
        mesh.vertices.push_back(c / double(m.size()));
    }
    // A face a->b beside the hole: the cap uses b->a.
    for (auto [a, b] : boundary) mesh.faces.push_back({b, a, centre[loopOf[uf.find(a)]]});
    return members.size();
}

} // namespace topomatch
