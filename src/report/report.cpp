#include "topomatch/report.h"
#include "topomatch/field.h"

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>

namespace topomatch {

void appendFields(Json& j, const Json& part) {
    for (auto it = part.begin(); it != part.end(); ++it) j[it.key()] = it.value();
}


Json meshReport(const std::string& file, const Mesh& mesh, const Topology& topo) {
    return Json{{"file", file},
                {"vertices", mesh.vertices.size()},
                {"faces", mesh.faces.size()},
                {"boundary_edges", topo.boundary_edges},
                {"nonmanifold_edges", topo.nonmanifold_edges},
                {"components", topo.components},
                {"closed_manifold", topo.closed_manifold},
                {"genus", topo.closed_manifold && topo.components == 1 ? Json(topo.genus) : Json(nullptr)}};
}

Json matchReport(const Match& m) {
    Json j;
    j["samples"] = m.source_samples.size();
    j["sampling_radius"] = {{"source", m.source_radius}, {"target", m.target_radius}};
    j["D_iso"] = m.d_iso;
    j["initial_D_iso"] = m.initial_d_iso;
    j["em_iterations"] = m.iterations;
    j["alignments_tried"] = m.candidates;
    j["families_ranked"] = m.families;
    j["orientation_kept"] = m.orientation;
    j["decimated_to"] = m.coarse_source_vertices > 0
                            ? Json{{"source", m.coarse_source_vertices}, {"target", m.coarse_target_vertices}}
                            : Json(nullptr);
    j["seconds"] = {{"decimate", m.seconds.decimate},
                    {"sampling", m.seconds.sampling},
                    {"distances", m.seconds.distances},
                    {"em", m.seconds.em},
                    {"dense", m.seconds.dense}};
    return j;
}

Json methodReport(const MethodResult& r, const std::string& distance) {
    Json j;
    j["side"] = r.side;
    j["side_reason"] = r.side_reason;
    j["distance"] = distance;
    // Unknown where no comparable levels were found: null, not a made-up t or genus.
    // (--side none matches no level: null too.)
    const bool levels = r.found && matchedOnLevels(r.side, r.levels.genus);
    j["level"] = levels ? Json{{"source", r.levels.source_t}, {"target", r.levels.target_t}} : Json(nullptr);
    j["level_choice"] = r.level_choice;
    if (!r.level_candidates.empty()) {
        Json c = Json::array();
        for (const auto& l : r.level_candidates)
            c.push_back({{"t", l.t}, {"D_iso", l.d_iso}, {"disagreement", l.disagreement}});
        j["level_candidates"] = c;
    }
    j["genus"] = r.found && r.levels.genus >= 0 ? Json(r.levels.genus) : Json(nullptr);
    const auto genera = [](const MethodResult::Genera& g) {
        const auto one = [](int x) { return x < 0 ? Json(nullptr) : Json(x); };
        return Json{{"source", one(g.source)}, {"target", one(g.target)}};
    };
    // Each side's t = 0 surfaces (null: that side was not solved, or neither surface is a closed
    // manifold there), and the meshes' own genus.
    j["genus_at_zero"] = {{"inner", r.inner_genus_at_zero.source < 0 && r.inner_genus_at_zero.target < 0
                                        ? Json(nullptr)
                                        : genera(r.inner_genus_at_zero)},
                          {"outer", r.outer_genus_at_zero.source < 0 && r.outer_genus_at_zero.target < 0
                                        ? Json(nullptr)
                                        : genera(r.outer_genus_at_zero)}};
    j["input_genus"] = genera(r.input_genus);
    j["warnings"] = r.warnings;
    if (!r.found) {
        j["found"] = false;
        j["suggestion"] = r.suggestion;
    }
    // The chosen side's level tables as far as they were computed.
    const auto table = [](const std::vector<LevelInfo>& levels) {
        Json rows = Json::array();
        for (const auto& l : levels)
            rows.push_back({{"t", l.t},
                            {"vertices", l.vertices},
                            {"components", l.components},
                            {"manifold", l.manifold},
                            {"genus", l.manifold ? Json(l.genus) : Json(nullptr)}});
        return rows;
    };
    j["level_tables"] = {{"source", table(r.source_levels)}, {"target", table(r.target_levels)}};
    j["surfaces"] = {{"source_vertices", r.source_surface.vertices.size()},
                     {"target_vertices", r.target_surface.vertices.size()}};
    Json fields = Json::array();
    for (std::size_t k = 0; k < r.sweeps.size(); ++k) {
        const ShapeSweep& s = r.sweeps[k];
        fields.push_back({{"shape", r.sweep_names[k]},
                          {"from_cache", s.from_cache},
                          {"voxel_size", s.field->voxel_size},
                          {"unit", s.field->unit},
                          {"active_voxels", s.field->active_voxels},
                          {"rho", s.field->rho},
                          {"vmax", s.field->vmax},
                          {"iterations", s.field->iterations},
                          {"genus_at_zero", s.levels.empty() || !s.levels[0].manifold ? Json(nullptr) : Json(s.levels[0].genus)},
                          {"seconds", s.seconds}});
    }
    j["fields"] = fields;
    if (r.refined) {
        const Refinement& f = r.refinement;
        Json hypotheses = Json::array();
        std::string start;
        for (const auto& h : f.hypotheses) {
            hypotheses.push_back({{"start", h.name},
                                  {"energy", h.energy},
                                  {"fine_energy", h.fine_energy < 0 ? Json(nullptr) : Json(h.fine_energy)},
                                  {"bending", h.bending},
                                  {"fine_bending", h.fine_energy < 0 ? Json(nullptr) : Json(h.fine_bending)},
                                  {"reverse_energy", h.reverse_energy < 0 ? Json(nullptr) : Json(h.reverse_energy)},
                                  {"map_distance", h.map_distance < 0 ? Json(nullptr) : Json(h.map_distance)},
                                  {"won", h.won}});
            if (h.won) start = h.name;
        }
        j["refine"] = {{"method", "shells"},
                       {"start", start},
                       {"deformation", f.deformation},
                       {"direction", f.direction},
                       {"reverse_energy", f.reverse_energy < 0 ? Json(nullptr) : Json(f.reverse_energy)},
                       {"reverse_bending", f.reverse_bending < 0 ? Json(nullptr) : Json(f.reverse_bending)},
                       {"reverse_fade", f.reverse_fade < 0 ? Json(nullptr) : Json(f.reverse_fade)},
                       {"reverse_energies", f.reverse_energies},
                       {"hypotheses", hypotheses},
                       {"rival", f.rival.empty() ? Json(nullptr) : Json(f.rival)},
                       {"margin", f.margin < 0 ? Json(nullptr) : Json(f.margin)},
                       {"uncertain", f.uncertain},
                       {"shells", f.shells},
                       {"hypothesis_shells", f.hypothesis_shells},
                       {"energy", f.energy},
                       {"aligned_vertices", {{"source", f.source_vertices}, {"target", f.target_vertices}}},
                       {"seconds", f.seconds},
                       {"stage_seconds", [&] {
                            Json parts = Json::object();
                            for (const auto& [name, sec] : f.stage_seconds) parts[name] = sec;
                            return parts;
                        }()}};
    } else {
        j["refine"] = {{"method", "none"}};
    }
    if (r.found) {
        j["sparse_pairs"] = r.source_samples.size();
        appendFields(j, matchReport(r.surface_match));
    } else { // no match was made: nothing to report, not zeros
        for (const char* k : {"sparse_pairs", "samples", "sampling_radius", "D_iso"}) j[k] = nullptr;
    }
    Json stages = Json::object();
    for (const auto& [name, sec] : r.seconds) stages[name] = sec;
    j["stage_seconds"] = stages;
    return j;
}

Json evaluationReport(const Evaluation& e, bool symmetricGroundTruth) {
    Json j;
    j["evaluated"] = e.evaluated;
    j["scorable"] = e.scorable;
    j["mean_error"] = e.mean_error;
    j["mean_error_sym"] = e.mean_error_sym;
    j["symmetric_ground_truth"] = symmetricGroundTruth;
    j["symmetric_chosen"] = e.symmetric_chosen;
    j["D_grd"] = e.D_grd;
    j["D_grd_normalized"] = e.D_grd_normalized;
    j["sampling_radius"] = e.radius;
    j["sqrt_area"] = e.sqrt_area;
    Json curve = Json::array(), curveSym = Json::array();
    const std::vector<double> x = curveThresholds();
    for (std::size_t k = 0; k < x.size(); ++k) {
        curve.push_back({{"x", x[k]}, {"fraction", e.curve[k]}});
        curveSym.push_back({{"x", x[k]}, {"fraction", e.curve_sym[k]}});
    }
    j["curve"] = curve;
    j["curve_sym"] = curveSym;
    return j;
}

Json fieldReport(const Field& f, const Voxelization& vox) {
    Json j;
    j["side"] = sideName(f.side);
    j["voxel_size"] = f.voxel_size;
    const Eigen::Vector3d origin = fieldOrigin(f);
    j["origin"] = {origin.x(), origin.y(), origin.z()}; // world position of voxel (0, 0, 0)
    j["unit"] = f.unit;
    j["active_voxels"] = f.active_voxels;
    j["interior_voxels"] = vox.interior_voxels;
    j["rho"] = f.rho;
    j["vmax"] = f.vmax;
    j["solver"] = f.solver == Solver::Multigrid ? "multigrid-pcg" : "jacobi-pcg";
    j["multigrid_levels"] = f.multigrid_levels;
    j["iterations"] = f.iterations;
    j["residual"] = f.residual;
    j["capped_holes"] = vox.capped_holes;
    return j;
}

Json levelsReport(const LevelSweep& sweep) {
    Json levels = Json::array();
    for (const auto& l : sweep.levels) {
        Json r;
        r["t"] = l.t;
        r["isovalue"] = l.isovalue;
        r["vertices"] = l.vertices;
        r["edges"] = l.edges;
        r["faces"] = l.faces;
        r["components"] = l.components;
        r["manifold"] = l.manifold;
        r["genus"] = l.manifold ? Json(l.genus) : Json(nullptr);
        levels.push_back(r);
    }
    Json j;
    j["levels"] = levels;
    return j;
}

Json stageSeconds(const Progress& p) {
    Json s = Json::object();
    double total = 0.0;
    for (const auto& [name, sec] : p.stages()) s[name] = sec, total += sec;
    s["total"] = total;
    return s;
}

Json optionsReport(const MethodOptions& options) {
    Json j = Json::object();
    std::istringstream words(optionsText(options));
    for (std::string word; words >> word;) {
        const auto eq = word.find('=');
        const std::string name = word.substr(0, eq), value = eq == std::string::npos ? "" : word.substr(eq + 1);
        char* end = nullptr;
        const double x = std::strtod(value.c_str(), &end);
        const bool list = name == "reverse_fades" || name == "only_starts" || name == "landmarks"; // text, however many
        if (!list && !value.empty() && end == value.c_str() + value.size())
            j[name] = x == std::floor(x) && std::abs(x) < 9e15 ? Json(static_cast<long long>(x)) : Json(x);
        else
            j[name] = value;
    }
    return j;
}

} // namespace topomatch
