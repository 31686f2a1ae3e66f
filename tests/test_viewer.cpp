// The viewer's pages: what a pair page holds (read back from its data), display decimation, the
// spread of sparse errors, the thumbnails' pixels and PNG bytes, and the report's table.
#include "topomatch/viewer.h"

#include "topomatch/decimate.h"
#include "topomatch/io.h"
#include "topomatch/pictures.h"
#include "topomatch/shapes.h"
#include "helpers.h"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <fstream>

using namespace topomatch;
using testutil::TempDir;
using testutil::decoded;
using testutil::pageData;

namespace {

/// A stand-in for three.js with the one sequence a script element must not hold.
std::string fakeThree(const TempDir& dir) {
    const std::string path = dir / "three.min.js";
    std::ofstream(path) << "var THREE = {note: '</script> inside'};\n";
    return path;
}

} // namespace

TEST_CASE("a pair page holds three.js and both meshes and the map and no script ends early") {
    TempDir dir;
    const Mesh a = makeSphere(1.0, 3), b = makeTorus(1.0, 0.3, 40, 20);
    ViewerMaps maps;
    for (std::size_t v = 0; v < a.vertices.size(); ++v) maps.dense.push_back(int((v * 13) % b.vertices.size()));
    maps.dense[7] = -1;
    maps.anchors = {{0, 5}, {10, 50}};
    ViewerOptions o;
    o.three_js = fakeThree(dir);
    o.title = "a </script> b";
    o.notes = {"<!--<script>", "x\xff"}; // the start of a comment the parser would run on into; bytes that are not UTF-8
    const std::string page = viewerPage(a, b, maps, o);
    CHECK(page.find("var THREE") != std::string::npos);
    // One end of a script per script element: the inlined text and the JSON carry none.
    std::size_t opens = 0, ends = 0;
    for (auto at = page.find("<script"); at != std::string::npos; at = page.find("<script", at + 1)) ++opens;
    for (auto at = page.find("</script>"); at != std::string::npos; at = page.find("</script>", at + 1)) ++ends;
    CHECK(opens == 3);
    CHECK(ends == 3);
    const nlohmann::json j = pageData(page);
    CHECK(j["title"] == "a </script> b");
    CHECK(j["notes"][0] == "<!--<script>");
    // The data element holds no '<' at all (written \u003c).
    const auto data = page.find("id=\"data\">");
    CHECK(page.find('<', data + 11) == page.find("</script>", data));
    CHECK(j["source"]["vertices"] == a.vertices.size());
    CHECK(j["source"]["shown"] == a.vertices.size()); // small meshes are shown whole
    const auto positions = decoded<float>(j["target"]["positions"]);
    REQUIRE(positions.size() == 3 * b.vertices.size());
    CHECK(positions[3 * 17 + 1] == doctest::Approx(b.vertices[17].y()).epsilon(1e-6));
    CHECK(decoded<std::uint32_t>(j["target"]["indices"]).size() == 3 * b.faces.size());
    const auto mapInput = decoded<int>(j["map_input"]);
    REQUIRE(mapInput.size() == a.vertices.size());
    CHECK(mapInput == maps.dense);
    // The source's colours are its images' (grey where unmapped), the target's by position.
    const auto colors = decoded<std::uint8_t>(j["source"]["colors"]);
    const std::vector<Color> tc = positionColors(b);
    CHECK(colors[3 * 5] == tc[std::size_t(maps.dense[5])][0]);
    CHECK(colors[3 * 7] == 128);
    CHECK(decoded<float>(j["anchors"]).size() == 12);
    CHECK(j["rival"].is_null());
    CHECK(j["errors"].is_null());
}

TEST_CASE("large meshes are decimated for display and every shown vertex keeps its input index and image") {
    TempDir dir;
    const Mesh a = makeSphere(1.0, 4); // 2562 vertices
    ViewerMaps maps;
    for (std::size_t v = 0; v < a.vertices.size(); ++v) maps.dense.push_back(int(a.vertices.size() - 1 - v));
    maps.rival = maps.dense;
    std::reverse(maps.rival.begin(), maps.rival.end());
    maps.errors.assign(a.vertices.size(), 0.1);
    ViewerOptions o;
    o.three_js = fakeThree(dir);
    o.display_vertices = 500;
    const nlohmann::json j = pageData(viewerPage(a, a, maps, o));
    const std::size_t shown = j["source"]["shown"];
    CHECK(shown <= 500);
    CHECK(shown >= 400);
    const auto input = decoded<int>(j["source"]["input"]), mapInput = decoded<int>(j["map_input"]),
               mapShown = decoded<int>(j["map"]), targetInput = decoded<int>(j["target"]["input"]),
               rivalInput = decoded<int>(j["rival"]["map_input"]), rivalShown = decoded<int>(j["rival"]["map"]);
    REQUIRE(input.size() == shown);
    // The display decimation is decimate()'s with persistence: the shown vertices are its
    // coarse vertices, and each image is shown at the coarse vertex it was merged into.
    const Decimation d = decimate(a, 500, true, true);
    CHECK(input == d.original);
    CHECK(targetInput == d.original);
    for (std::size_t i = 0; i < shown; ++i) {
        CHECK(mapInput[i] == maps.dense[std::size_t(input[i])]);
        CHECK(mapShown[i] == d.representative[std::size_t(mapInput[i])]);
        CHECK(rivalInput[i] == maps.rival[std::size_t(input[i])]);
        CHECK(rivalShown[i] == d.representative[std::size_t(rivalInput[i])]);
    }
    CHECK(decoded<float>(j["errors"]).size() == shown);
}

TEST_CASE("a map that does not fit the meshes is refused") {
    TempDir dir;
    const Mesh a = makeSphere(1.0, 2), b = makeSphere(1.0, 1);
    ViewerOptions o;
    o.three_js = fakeThree(dir);
    ViewerMaps maps;
    maps.dense.assign(a.vertices.size() - 1, 0);
    CHECK_THROWS_AS(viewerPage(a, b, maps, o), InputError);
    maps.dense.assign(a.vertices.size(), int(b.vertices.size()));
    CHECK_THROWS_AS(viewerPage(a, b, maps, o), InputError);
    maps.dense.assign(a.vertices.size(), 0);
    maps.anchors = {{int(a.vertices.size()), 0}};
    CHECK_THROWS_AS(viewerPage(a, b, maps, o), InputError);
    maps.anchors.clear();
    o.three_js = dir / "missing.js";
    CHECK_THROWS_AS(viewerPage(a, b, maps, o), InputError);
}

TEST_CASE("sparse errors spread to every vertex from the nearest scored one along the edges") {
    const Mesh s = makeSphere(1.0, 3);
    // The two poles scored: each vertex takes the error of the nearer, so the hemispheres split.
    int north = 0, south = 0;
    for (std::size_t v = 0; v < s.vertices.size(); ++v) {
        if (s.vertices[v].z() > s.vertices[std::size_t(north)].z()) north = int(v);
        if (s.vertices[v].z() < s.vertices[std::size_t(south)].z()) south = int(v);
    }
    const std::vector<double> e = spreadErrors(s, {{north, 0.1}, {south, 0.3}});
    REQUIRE(e.size() == s.vertices.size());
    for (std::size_t v = 0; v < s.vertices.size(); ++v) {
        if (std::abs(s.vertices[v].z()) < 0.3) continue; // the equator's band may go either way
        CHECK(e[v] == (s.vertices[v].z() > 0 ? 0.1 : 0.3));
    }
    // Nothing scored: nothing known.
    CHECK(std::isnan(spreadErrors(s, {})[0]));
    // Vertices outside `within` (no ground truth) stay unknown.
    std::vector<bool> within(s.vertices.size(), true);
    within[std::size_t(north)] = false;
    within[5] = false;
    const std::vector<double> w = spreadErrors(s, {{north, 0.1}, {south, 0.3}}, within);
    CHECK(std::isnan(w[std::size_t(north)]));
    CHECK(std::isnan(w[5]));
    CHECK(w[std::size_t(south)] == 0.3);
}

TEST_CASE("a thumbnail shows both shapes in the map's colours and encodes as a PNG of its pixels") {
    const Mesh a = makeSphere(1.0, 3);
    std::vector<int> identity(a.vertices.size());
    for (std::size_t v = 0; v < identity.size(); ++v) identity[v] = int(v);
    const Image img = renderPair(a, a, identity, 120, 60);
    REQUIRE(img.rgb.size() == 120 * 60 * 3);
    const auto pixel = [&](int x, int y) {
        const std::size_t at = 3 * (std::size_t(y) * 120 + std::size_t(x));
        return std::array<int, 3>{img.rgb[at], img.rgb[at + 1], img.rgb[at + 2]};
    };
    CHECK(pixel(0, 0) == std::array<int, 3>{255, 255, 255}); // background in the corners
    CHECK(pixel(119, 59) == std::array<int, 3>{255, 255, 255});
    // A shape at the middle of each half, and under the identity the same colour at the same place.
    CHECK(pixel(30, 30) != std::array<int, 3>{255, 255, 255});
    CHECK(pixel(30, 30) == pixel(90, 30));
    CHECK(pixel(20, 25) == pixel(80, 25));
    // Every source vertex mapped to one target vertex: the source in one colour (up to shading).
    const Image one = renderPair(a, a, std::vector<int>(a.vertices.size(), 0), 120, 60);
    const std::size_t mid = 3 * (30 * 120 + 30), side = 3 * (20 * 120 + 18);
    const Color c0 = positionColors(a)[0];
    for (std::size_t at : {mid, side}) {
        // The colour's proportions are the vertex colour's (shading scales all three alike).
        const double scale = double(one.rgb[at]) / c0[0];
        CHECK(double(one.rgb[at + 1]) == doctest::Approx(scale * c0[1]).epsilon(0.05));
    }

    const std::string png = encodePng(img);
    REQUIRE(png.size() > 33);
    CHECK(png.substr(0, 8) == std::string("\x89PNG\r\n\x1a\n", 8));
    CHECK(png.substr(12, 4) == "IHDR");
    const auto be32 = [&](std::size_t at) {
        return (std::uint32_t(std::uint8_t(png[at])) << 24) | (std::uint32_t(std::uint8_t(png[at + 1])) << 16) |
               (std::uint32_t(std::uint8_t(png[at + 2])) << 8) | std::uint32_t(std::uint8_t(png[at + 3]));
    };
    CHECK(be32(16) == 120);
    CHECK(be32(20) == 60);
    // The pixel rows come back from the IDAT chunk, each after its filter byte 0.
    const std::size_t idat = 8 + 12 + 13;
    REQUIRE(png.substr(idat + 4, 4) == "IDAT");
    const std::uint32_t size = be32(idat);
    std::vector<unsigned char> raw(60 * (1 + 120 * 3));
    uLongf rawSize = uLongf(raw.size());
    REQUIRE(uncompress(raw.data(), &rawSize, reinterpret_cast<const Bytef*>(png.data() + idat + 8), size) == Z_OK);
    CHECK(rawSize == raw.size());
    CHECK(raw[0] == 0);
    const std::size_t row = 1 + 120 * 3;
    CHECK(raw[30 * row + 1 + 3 * 30] == img.rgb[3 * (30 * 120 + 30)]);
    // The chunk's CRC covers its type and data.
    CHECK(be32(idat + 8 + size) == crc32(0L, reinterpret_cast<const Bytef*>(png.data() + idat + 4), size + 4));
}

TEST_CASE("the report lists every pair in order with its numbers and marks the uncertain ones") {
    std::vector<ReportRow> rows(3);
    rows[0].record.name = "a-b";
    rows[0].record.status = "ok";
    rows[0].record.side = "inner";
    rows[0].record.genus = 0;
    rows[0].record.source_t = 0.61;
    rows[0].record.target_t = 0.6;
    rows[0].record.evaluated = true;
    rows[0].record.mean_error = 0.25;
    rows[0].record.refine_start = "seed";
    rows[0].record.refine_margin = 0.02;
    rows[0].record.refine_uncertain = true;
    rows[0].page = "view/a-b.html";
    rows[0].thumbnail = "PNGBYTES";
    rows[1].record.name = "c-d";
    rows[1].record.status = "ok";
    rows[1].record.side = "none";
    rows[1].record.evaluated = true;
    rows[1].record.mean_error = 0.05;
    rows[2].record.name = "e-f";
    rows[2].record.status = "error";
    rows[2].record.message = "broken";
    const std::string page = reportPage(rows, "batch <x>");
    CHECK(page.find("<title>batch &lt;x&gt;</title>") != std::string::npos);
    const auto at = [&](const std::string& s) { return page.find(s); };
    REQUIRE(at(">a-b</a>") != std::string::npos);
    CHECK(at(">a-b</a>") < at(">c-d<"));
    CHECK(at(">c-d<") < at(">e-f<"));
    CHECK(at("<tr class=\"uncertain\">") < at(">a-b</a>"));
    CHECK(at("data-sort=\"0.25\">0.2500<") != std::string::npos);
    CHECK(at("data-sort=\"0.05\">0.0500<") != std::string::npos);
    CHECK(at("href=\"view/a-b.html\"") != std::string::npos);
    CHECK(at("data:image/png;base64,UE5HQllURVM=") != std::string::npos);
    CHECK(at("2 with an uncertain") == std::string::npos);
    CHECK(at("1 with an uncertain global choice") != std::string::npos);
    CHECK(at("mean error 0.1500 over the 2 with ground truth") != std::string::npos);
    CHECK(at("class=\"failed\"") != std::string::npos);
}
