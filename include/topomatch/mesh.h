// topomatch/mesh.h — the triangle mesh every stage passes around, and its topology.
//
// A Mesh is a plain triangle soup with shared vertices: positions and 0-based vertex indices,
// counter-clockwise seen from outside. Vertex order is never changed by reading or by the
// pipeline (ground truth is given per vertex). analyzeTopology() counts edges, boundary and
// non-manifold edges, components, Euler characteristic and genus; largestComponent() keeps the
// connected component with most faces.
//
//   topomatch::Mesh m = topomatch::readMesh("bunny.off"); // io.h
//   topomatch::Topology t = topomatch::analyzeTopology(m);
//   if (t.closed_manifold) std::cout << "genus " << t.genus << "\n";
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

namespace topomatch {

struct Mesh {
    std::vector<Eigen::Vector3d> vertices;
    std::vector<std::array<int, 3>> faces;
};

/// The two sides of a closed surface: inside (the deflation field) and outside (inflation).
enum class Side { Inner, Outer };

/// "inner" or "outer".
const char* sideName(Side side);
/// "inner"/"outer" → Side; throws InputError (errors.h) "NAME: expected inner or outer" otherwise.
Side parseSide(const std::string& name);

struct Topology {
    std::size_t vertices = 0;          ///< referenced by at least one face
    std::size_t edges = 0;
    std::size_t faces = 0;
    std::size_t boundary_edges = 0;    ///< edges in exactly one face
    std::size_t nonmanifold_edges = 0; ///< edges in three or more faces
    std::size_t nonmanifold_vertices = 0; ///< vertices whose link is not a single disk/fan
    std::size_t components = 0;        ///< face-connected components
    long euler = 0;                    ///< V - E + F
    bool closed_manifold = false;      ///< every edge in two faces, every vertex link one cycle
    int genus = -1;                    ///< (2 - euler)/2 when closed_manifold and connected, else -1
};

/// Vertex → incident faces in compressed rows: the faces of vertex v are
/// faces[start[v]] … faces[start[v+1] − 1].
struct VertexFaces {
    std::vector<int> start, faces;
    explicit VertexFaces(const Mesh& mesh);
};

/// Vertex → its edge neighbours in compressed rows, each row ascending without repeats: the
/// neighbours of vertex v are vertices[start[v]] … vertices[start[v+1] − 1], or row v.
struct VertexNeighbours {
    std::vector<int> start, vertices;
    explicit VertexNeighbours(const Mesh& mesh);
    struct Row {
        const int *first, *last;
        const int* begin() const { return first; }
        const int* end() const { return last; }
        std::size_t size() const { return std::size_t(last - first); }
    };
    /// The neighbours of vertex v:  for (int w : neighbours[v]) …
    Row operator[](std::size_t v) const { return {vertices.data() + start[v], vertices.data() + start[v + 1]}; }
};

/// Breadth-first passes along the edges from the vertices marked in `from`. To fill values
/// outwards, visit `reached` in order and let each vertex read its neighbours of lower depth.
struct BreadthFirst {
    std::vector<int> depth;   ///< 0 for the marked vertices, k for one first reached in pass k, −1 for one never reached
    std::vector<int> reached; ///< the vertices of depth ≥ 1, by depth
};
BreadthFirst breadthFirst(const VertexNeighbours& neighbours, const std::vector<char>& from);

/// Edge/vertex/component counts, manifoldness and genus.
Topology analyzeTopology(const Mesh& mesh);

/// Axis-aligned bounds of the vertices (min, max).
std::pair<Eigen::Vector3d, Eigen::Vector3d> bounds(const Mesh& mesh);

/// Signed volume enclosed by the faces (divergence theorem; positive for outward faces).
double signedVolume(const Mesh& mesh);

/// Total triangle area.
double surfaceArea(const Mesh& mesh);

/// Face-connected component label of every face (0..count-1, in order of first face).
std::vector<int> faceComponents(const Mesh& mesh, int* count = nullptr);

/// The component with the most faces, unreferenced vertices removed (vertex order kept).
Mesh largestComponent(const Mesh& mesh, std::size_t* componentCount = nullptr);

/// Drops vertices no face uses; keeps the order of the rest.
Mesh compactVertices(const Mesh& mesh);

/// Reverses the winding of every face.
void flipFaces(Mesh& mesh);

/// Closes every boundary loop by a fan of triangles around the loop's centroid, oriented
/// consistently with the faces beside it. Returns the number of loops closed.
std::size_t capHoles(Mesh& mesh);

} // namespace topomatch
