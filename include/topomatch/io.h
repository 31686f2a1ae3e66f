// topomatch/io.h — reading and writing meshes, and the atomic-write rule every output follows.
//
// readMesh() reads OFF and OBJ (text) and PLY (ASCII and binary), by readers of our own in
// double precision, and STL (through OpenMesh) into a Mesh, keeping vertex order and every face
// (non-manifold ones too); polygons are fanned into triangles. It checks what it read (faces
// present, indices in range, finite coordinates) and throws InputError("FILE: problem")
// otherwise. writeMesh() picks the format from the extension (.obj, .ply = binary
// little-endian, .off), optionally with per-vertex RGB colours. Every writer goes through
// writeAtomically(): data goes to a temporary name beside the target and is renamed over it
// only when complete, so a failed run never leaves a partial output.
//
//   topomatch::Mesh m = topomatch::readMesh("in.ply");
//   topomatch::writeMesh("out.obj", m);
#pragma once

#include "topomatch/errors.h"
#include "topomatch/mesh.h"

#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace topomatch {

/// Reads a mesh; throws InputError on anything it cannot use.
Mesh readMesh(const std::string& path);

/// What a PLY file may hold beside the surface, as writeMesh() writes it: one RGB colour per
/// vertex (vertex properties red, green, blue) and line segments (an `edge` element with
/// vertex1, vertex2). Empty when the file has none, and for the other formats.
struct MeshAttributes {
    std::vector<std::array<std::uint8_t, 3>> colors;
    std::vector<std::array<int, 2>> segments;
};

/// Reads a mesh and, from PLY files, its colours and segments.
Mesh readMesh(const std::string& path, MeshAttributes& attributes);

/// InputError unless `path` names a readable regular file: "no such file", "is a directory",
/// "cannot be read (permission denied)"; `what` names the kind of file in the message.
void requireInputFile(const std::string& path, const std::string& what = "file");

/// Checks, before any work, that every output can be written without replacing an input:
/// an output that is an input (the same path, or the same file through a link), that is given
/// twice, that is a folder or names none (".", "dir/"), or whose nearest existing folder above
/// it is a file, is refused with InputError naming both. Missing folders are allowed: call
/// makeOutputDirectories() once the check has passed.
void checkOutputs(const std::vector<std::string>& outputs, const std::vector<std::string>& inputs);

/// Creates `directory` and its parents when missing (users expect output folders to be made);
/// InputError when it is a file or cannot be created.
void makeOutputDirectory(const std::string& directory);

/// Creates the folders that will hold these output files.
void makeOutputDirectories(const std::vector<std::string>& outputs);

/// Writes OBJ, PLY (binary) or OFF by extension; colours (one RGB per vertex) go to PLY/OFF
/// (and to OBJ as the common "v x y z r g b" extension); line segments between vertices go
/// to PLY as an `edge` element and to OBJ as `l` lines (OFF has none: refused). Coordinates
/// are floats (9 digits in text) unless needsDoublePrecision(), then doubles (17 digits).
void writeMesh(const std::string& path, const Mesh& mesh,
               const std::vector<std::array<std::uint8_t, 3>>& colors = {},
               const std::vector<std::array<int, 2>>& segments = {});

/// True when float coordinates would lose the shape: it lies more than 1000 times its size from
/// the origin, or outside float's range.
bool needsDoublePrecision(const Mesh& mesh);

/// Writes a file atomically: `fill` writes into the temporary path given to it; on success the
/// temporary is renamed to `path`, on any exception it is removed and the exception rethrown.
void writeAtomically(const std::string& path, const std::function<void(const std::string& tmp)>& fill);

/// Makes `produce` run in at most one of the processes that share a folder, on one machine or
/// on many over a network file system (NFS included): a lock file created with O_EXCL claims the
/// work. `have()` says whether the product is there (complete: products are written with
/// writeAtomically, so they appear whole). The claimer re-checks `have()`, runs `produce()` and
/// removes the lock (also on SIGINT/SIGTERM); while it works a thread refreshes the lock's time
/// every stale_seconds / 8 (at most 10 s). The others poll until `have()` is true, or the lock is gone (the claimer
/// failed: they try to claim it themselves), or the lock is stale: its holder is a dead process
/// of this host, or its time has not moved for `stale_seconds` (a killed or cut-off node). The
/// lock only saves work: if two processes ever produce at once they write identical products
/// under their own temporary names and the last rename wins, so nothing is ever half-read.
/// Returns true when this call ran `produce`. Exceptions from `produce` propagate (lock removed).
bool produceOnce(const std::string& lock, const std::function<bool()>& have, const std::function<void()>& produce,
                 double stale_seconds = 120.0);

/// The name of this machine (gethostname), for names that must differ between hosts.
std::string hostName();

/// Makes SIGINT and SIGTERM remove the temporary files of writes in progress before the
/// process exits (code 130 / 143): an interrupted run leaves no partial output behind, and
/// says so on stderr in one line ("PROGRAM: interrupted; no partial output was left", and
/// `note` after a "; " when given: what the user can do next). Call again to change the note.
void removeTemporariesOnSignal(const char* program = "topomatch", const char* note = nullptr);

/// FNV-1a of bytes, continuing from `h` (chain calls to hash several pieces).
std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h = 1469598103934665603ull);

/// FNV-1a of a file's bytes as 16 hex digits; InputError if it cannot be read.
std::string fileDigest(const std::string& path);

/// A digest of a mesh's content (coordinates rounded to float, then the triangles) as 16 hex
/// digits: the same for a mesh and its copy written by writeMesh() in any format.
std::string meshDigest(const Mesh& mesh);

/// Writes text atomically.
void writeTextFile(const std::string& path, const std::string& text);
/// A whole file as it is (bytes); InputError "PATH: cannot be read" when it cannot be opened.
std::string readTextFile(const std::string& path);

/// Writes a vertex map (design §8): `#` lines from `comments` (one per line, '#' added),
/// then "source target" per entry, 0-based; entries with target −1 are left out.
void writeMap(const std::string& path, const std::vector<int>& targetOf, const std::vector<std::string>& comments = {});
/// The same for explicit pairs (the sparse sample map).
void writeMapPairs(const std::string& path, const std::vector<std::pair<int, int>>& pairs,
                   const std::vector<std::string>& comments = {});

/// Reads a map: targetOf[v] for v < sourceVertices (−1 where the file lists none). Throws
/// InputError for malformed lines, indices out of range, or a vertex listed twice.
std::vector<int> readMap(const std::string& path, std::size_t sourceVertices, std::size_t targetVertices);

/// Reads landmarks: one vertex index per line (`#` comments and blank lines skipped). Throws
/// InputError naming the file and line for malformed lines and indices outside the mesh's
/// `vertices`.
std::vector<int> readVertexList(const std::string& path, std::size_t vertices);

/// Two landmark files as pairs (line k of each): InputError unless they list as many vertices,
/// at least `minimum` of them, and no source vertex twice.
std::vector<std::pair<int, int>> readLandmarks(const std::string& sourcePath, std::size_t sourceVertices,
                                               const std::string& targetPath, std::size_t targetVertices,
                                               std::size_t minimum = 3);

/// The comment lines that tie a map to its meshes, for its header: "source: PATH (N vertices,
/// mesh digest D)" and "target: …" (meshDigest()).
std::vector<std::string> mapMeshComments(const std::string& sourcePath, const Mesh& source,
                                         const std::string& targetPath, const Mesh& target);

/// Checks that a map belongs to these meshes: when its header names its meshes
/// (mapMeshComments()), their vertex counts and digests must be these meshes'. InputError
/// naming the map otherwise, and saying so when source and target are swapped. Maps without
/// such lines (other tools') pass: readMap() still checks every index.
void checkMapMeshes(const std::string& mapPath, const std::string& sourcePath, const Mesh& source,
                    const std::string& targetPath, const Mesh& target);

/// Throws InputError unless the directory that will hold `path` exists.
void requireParentDirectory(const std::string& path);

} // namespace topomatch
