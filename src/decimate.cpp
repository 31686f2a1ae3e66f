// Quadric-error decimation (OpenMesh) that remembers where each removed vertex went.
#include "topomatch/decimate.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include <numeric>

namespace topomatch {

namespace {
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<>;

/// A binary module that accepts every collapse and records v0 → v1 for each one done.
template <class MeshT>
class ModRecord : public OpenMesh::Decimater::ModBaseT<MeshT> {
public:
    DECIMATING_MODULE(ModRecord, MeshT, Record);
    explicit ModRecord(MeshT& mesh) : Base(mesh, true) {}
    float collapse_priority(const CollapseInfo&) override { return Base::LEGAL_COLLAPSE; }
    void postprocess_collapse(const CollapseInfo& ci) override { parent->at(std::size_t(ci.v0.idx())) = ci.v1.idx(); }
    std::vector<int>* parent = nullptr;
};

Decimation unchanged(const Mesh& mesh) {
    Decimation d;
    d.mesh = mesh;
    d.original.resize(mesh.vertices.size());
    std::iota(d.original.begin(), d.original.end(), 0);
    d.representative = d.original;
    return d;
}
} // namespace

Decimation decimate(const Mesh& mesh, std::size_t targetVertices) {
    if (targetVertices >= mesh.vertices.size() || targetVertices < 4) return unchanged(mesh);
    // OpenMesh holds only manifold meshes (and says so on stderr otherwise): check first.
    const Topology topology = analyzeTopology(mesh);
    if (topology.nonmanifold_edges > 0 || topology.nonmanifold_vertices > 0 || topology.vertices != mesh.vertices.size())
        return unchanged(mesh);
    TriMesh tm;
    std::vector<TriMesh::VertexHandle> handles;
    handles.reserve(mesh.vertices.size());
    for (const auto& p : mesh.vertices) handles.push_back(tm.add_vertex(TriMesh::Point(float(p.x()), float(p.y()), float(p.z()))));
    for (const auto& t : mesh.faces) {
        if (!tm.add_face(handles[std::size_t(t[0])], handles[std::size_t(t[1])], handles[std::size_t(t[2])]).is_valid())
            return unchanged(mesh); // not representable as a manifold: leave it alone
    }
    for (const auto& v : tm.vertices())
        if (tm.is_isolated(v)) return unchanged(mesh);
    tm.request_face_normals();
    tm.update_face_normals();

    OpenMesh::Decimater::DecimaterT<TriMesh> decimater(tm);
    OpenMesh::Decimater::ModQuadricT<TriMesh>::Handle quadric;
    OpenMesh::Decimater::ModNormalFlippingT<TriMesh>::Handle flipping;
    typename ModRecord<TriMesh>::Handle record;
    decimater.add(quadric);
    decimater.add(flipping);
    decimater.add(record);
    std::vector<int> parent(mesh.vertices.size(), -1);
    decimater.module(record).parent = &parent;
    decimater.module(quadric).unset_max_err();
    if (!decimater.initialize()) return unchanged(mesh);
    decimater.decimate_to(targetVertices);

    // Survivors in input order; every other vertex follows its collapses to one.
    Decimation d;
    d.decimated = true;
    std::vector<int> coarse(mesh.vertices.size(), -1);
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
        if (!tm.status(handles[v]).deleted()) {
            coarse[v] = int(d.original.size());
            d.original.push_back(int(v));
            d.mesh.vertices.push_back(mesh.vertices[v]);
        }
    d.representative.resize(mesh.vertices.size());
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        int u = int(v);
        while (coarse[std::size_t(u)] < 0) {
            u = parent[std::size_t(u)];
            if (u < 0) return unchanged(mesh); // a vertex gone without a recorded collapse
        }
        d.representative[v] = coarse[std::size_t(u)];
    }
    for (const auto& f : tm.faces()) {
        if (tm.status(f).deleted()) continue;
        std::array<int, 3> t{};
        int k = 0;
        for (const auto& v : tm.fv_range(f)) t[std::size_t(k++)] = coarse[std::size_t(v.idx())];
        d.mesh.faces.push_back(t);
    }
    return d;
}

} // namespace topomatch
