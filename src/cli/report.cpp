#include "report.h"

namespace topomatch::cli {

Json fieldReport(const Field& f, const Voxelization& vox) {
    Json j;
    j["side"] = sideName(f.side);
    j["voxel_size"] = f.voxel_size;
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

} // namespace topomatch::cli
