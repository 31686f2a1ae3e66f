// topomatch/viewer.h — a map to look at in a browser (design §8): one self-contained HTML page
// per pair, and a report page for a batch.
//
// viewerPage() writes both shapes side by side in one HTML file that needs no server and no
// network: the meshes, the maps and three.js (Debian's libjs-three, read at write time and
// inlined) are in the page. The target is coloured by position, each source vertex by the colour
// of its image, as the PLYs of pictures.h are. Hovering or clicking a point of either shape
// marks its image (or, on the target, the source point mapped nearest to it); toggles show the
// sparse matches as lines, the rival map of an uncertain choice (MAP.rival.txt) and the error
// per vertex when a ground truth was given. Meshes above `display_vertices` are decimated for
// display (decimate.h; every shown vertex is an input vertex), and the page says so. The page
// marks itself ready (`<body data-ready="1">`) after its first frame and writes each click into
// `#picked` (data-source-vertex, data-target-vertex: input indices), for scripts to read.
//
// reportPage() is the table of a batch: a row per pair (error if known, side, level, energy,
// margin, uncertain flag, seconds), sortable by any column, each with a small picture
// (renderPair(): both shapes coloured by the map, front view, software-rasterised into a PNG)
// and a link to its pair page; uncertain pairs are marked. writeBatchReport() writes it as
// OUT_DIR/index.html with the pair pages in OUT_DIR/view/.
//
//   topomatch::ViewerMaps maps;
//   maps.dense = topomatch::readMap("map.txt", source.vertices.size(), target.vertices.size());
//   topomatch::writeTextFile("pair.html", topomatch::viewerPage(source, target, maps));
#pragma once

#include "topomatch/batch.h"
#include "topomatch/mesh.h"

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace topomatch {

struct ViewerMaps {
    std::vector<int> dense;                      ///< dense[v]: target vertex of source vertex v (−1: none)
    std::vector<std::pair<int, int>> anchors;    ///< the sparse matches, shown as lines (may be empty)
    std::vector<int> rival;                      ///< the rival map of an uncertain choice (empty: none)
    std::string rival_note;                      ///< what the rival is, shown beside its toggle
    /// Error per source vertex (Princeton, over √area; NaN: not scored). Empty: no ground truth.
    std::vector<double> errors;
};

struct ViewerOptions {
    std::string title;                   ///< the page's heading, e.g. "a.off → b.off"
    std::vector<std::string> notes;      ///< lines under it (side, level, error, …)
    std::size_t display_vertices = 20000; ///< larger meshes are decimated for display
    std::string three_js;                ///< three.min.js to inline (empty: findThreeJs())
};

/// three.min.js: $TOPOMATCH_THREE_JS when set, else Debian's libjs-three
/// (/usr/share/javascript/three/build/three.min.js). InputError saying how to get it otherwise.
std::string findThreeJs();

/// The pair's page. InputError when the maps do not fit the meshes (a map of another size, an
/// index out of range).
std::string viewerPage(const Mesh& source, const Mesh& target, const ViewerMaps& maps, const ViewerOptions& options = {});

/// What lies beside a map written by `match` or `batch`: the map, its sparse matches
/// (MAP.sparse.txt) and the rival of an uncertain choice (MAP.rival.txt) when they are there,
/// and with a ground-truth spec (evaluate.h; empty: none) the error per vertex, at most
/// `maxVertices` scored (0: all) and spread to the others (spreadErrors()). Lines for the page
/// go to `notes`: the map's own description and the mean error. InputError naming the file
/// for a map of other meshes or of another size.
ViewerMaps readViewerMaps(const std::string& mapPath, const std::string& sourcePath, const Mesh& source,
                          const std::string& targetPath, const Mesh& target, const std::string& truth,
                          std::size_t maxVertices, std::vector<std::string>& notes);

/// The files readViewerMaps() reads besides the meshes (the map, and those beside it that exist).
std::vector<std::string> viewerMapFiles(const std::string& mapPath);

/// Each source vertex's error from a sparse scoring: vertices without a score take that of the
/// nearest scored vertex along the mesh's edges (NaN where none is reachable, and where
/// `within` is given and false: vertices without ground truth). `scored`: (source vertex,
/// error) pairs, as Evaluation::vertex_errors.
std::vector<double> spreadErrors(const Mesh& source, const std::vector<std::pair<int, double>>& scored,
                                 const std::vector<bool>& within = {});

struct Image {
    int width = 0, height = 0;
    std::vector<std::uint8_t> rgb; ///< row by row from the top, 3 bytes a pixel
};

/// Both shapes side by side (the pages' front view: looking along the target's axis of least
/// extent, y up, or z when y is that axis), each scaled to its
/// half, the target coloured by position and the source by its image's colour, shaded; white
/// background.
Image renderPair(const Mesh& source, const Mesh& target, const std::vector<int>& dense, int width, int height);

/// The image as a PNG file's bytes.
std::string encodePng(const Image& image);

/// One row of a batch's report.
struct ReportRow {
    PairRecord record;
    std::string page;      ///< link to its pair page (relative), empty: none
    std::string thumbnail; ///< PNG bytes, empty: none
    std::string note;      ///< shown under its status (why it has no page)
};

/// The batch's table as a page (see above).
std::string reportPage(const std::vector<ReportRow>& rows, const std::string& title);

struct ReportOptions {
    std::size_t display_vertices = 20000; ///< of each pair page (ViewerOptions)
    int thumbnail_width = 160, thumbnail_height = 80;
    std::string three_js;                 ///< as ViewerOptions::three_js
};

/// The files writeBatchReport() may write: OUT_DIR/index.html and a page per pair.
std::vector<std::string> reportFiles(const std::vector<BatchPair>& pairs, const std::string& outDir);

/// OUT_DIR/index.html and a page OUT_DIR/view/NAME.html for every pair with a map, from the
/// records and the maps a batch wrote there (runBatch() or mergeBatch()); each pair with a
/// truth is scored again per vertex for its page (at most batch.eval_vertices vertices, as
/// the batch). Meshes and truth are the list's (`pairs`); a pair whose files no longer fit its
/// map gets a row without a page, saying why. Returns the number of pair pages written.
std::size_t writeBatchReport(const std::vector<BatchPair>& pairs, const BatchSummary& summary, const BatchOptions& batch,
                             const ReportOptions& options = {});

} // namespace topomatch
