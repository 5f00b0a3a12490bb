// RegionMerger::Plan: co-registration and gains of every session, written to region.json
// (split from region_merge.cc by idea: planning here, merging tiles there).
#include <glog/logging.h>
#include <nlohmann/json.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <system_error>

#include "blender/internal/region_merge_impl.h"
#include "core/base/input_error.h"
#include "core/base/io_error.h"
#include "core/base/median.h"

namespace orthofuse {
namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace region_merge_internal;  // NOLINT: this module's own helpers

const RegionPlan& RegionMerger::Plan() {
  Impl& m = *impl_;
  if (m.planned) return m.plan;
  FileLock lock(region_dir_ + "/.plan.lock");
  const std::string plan_path = region_dir_ + "/region.json";
  std::error_code ec;
  RegionPlan existing;
  bool have_existing = false;
  if (fs::exists(plan_path, ec)) {
    try {
      const json j = json::parse(ReadText(plan_path));
      existing.epsg = j.at("epsg").get<int>();
      existing.level = j.at("level").get<int>();
      existing.pivot = Eigen::Vector2d(j.at("pivot_x_m").get<double>(), j.at("pivot_y_m").get<double>());
      for (const json& s : j.at("sessions")) existing.sessions.push_back(SessionFromJson(s));
      if (j.contains("gcp")) {
        existing.gcp_file = j["gcp"].at("file").get<std::string>();
        existing.gcp_points = j["gcp"].at("points").get<int>();
        existing.gcp_rms_m = j["gcp"].at("rms_m").get<double>();
        existing.gcp_correction = SimFromJson(j["gcp"].at("correction"));
      }
      have_existing = true;
    } catch (const std::exception& e) {
      throw InputError(plan_path, std::string("cannot read the region plan: ") + e.what());
    }
  }
  // Sessions: those of the plan, then the new ones in the order given.
  std::vector<std::string> dirs;
  std::set<std::string> seen;
  for (const RegionSession& s : existing.sessions) {
    if (seen.insert(s.dir).second) dirs.push_back(s.dir);
  }
  for (const std::string& d : m.given) {
    auto mosaic = std::make_unique<SessionMosaic>(d, grid_);
    if (seen.insert(mosaic->dir()).second) dirs.push_back(mosaic->dir());
  }
  if (dirs.empty()) throw InputError(region_dir_, "no sessions to merge (name them: orthofuse merge SESSION... --out REGION)");
  for (const std::string& d : dirs) m.mosaics.push_back(std::make_unique<SessionMosaic>(d, grid_));
  RegionPlan& plan = m.plan;
  plan.num_bands = m.options.num_bands;
  // The CRS: the region's, else the reference's (the first session's).
  plan.epsg = have_existing ? existing.epsg : m.mosaics.front()->epsg();
  for (const auto& s : m.mosaics) {
    if (s->epsg() != plan.epsg) {
      throw InputError(s->dir(), "the session is in EPSG:" + std::to_string(s->epsg()) + " but the region (" +
                                     (have_existing ? region_dir_ : m.mosaics.front()->dir()) + ") is in EPSG:" +
                                     std::to_string(plan.epsg) +
                                     ": sessions in different UTM zones cannot be merged on one tile grid "
                                     "(map them with the same map.epsg)");
    }
  }
  plan.level = have_existing ? existing.level : 1 << 30;
  if (!have_existing) {
    for (const auto& s : m.mosaics) plan.level = std::min(plan.level, s->level());
  }
  bool all_weights = true;
  for (const auto& s : m.mosaics) all_weights = all_weights && s->has_weights();
  plan.weights = m.options.use_session_weights && all_weights ? "session" : "coverage";
  if (have_existing) {
    plan.pivot = existing.pivot;
  } else {
    const TileBoundsM b = m.mosaics.front()->Bounds();
    plan.pivot = Eigen::Vector2d(std::round(0.5 * (b.x_min_m + b.x_max_m) / 100) * 100,
                                 std::round(0.5 * (b.y_min_m + b.y_max_m) / 100) * 100);
  }
  // Entries kept from the plan (or recorded in the session for this region), new ones.
  std::vector<char> placed(m.mosaics.size(), 0);
  plan.sessions.resize(m.mosaics.size());
  for (size_t i = 0; i < m.mosaics.size(); ++i) {
    RegionSession& e = plan.sessions[i];
    e.dir = m.mosaics[i]->dir();
    e.name = m.mosaics[i]->name();
    e.region_from_session = Similarity2d::Identity(plan.pivot);
    if (m.options.reregister) continue;
    for (const RegionSession& old : existing.sessions) {
      if (old.dir == e.dir) {
        e = old;
        placed[i] = 1;
      }
    }
    const std::string rec = e.dir + "/registration.json";
    if (!placed[i] && fs::exists(rec, ec)) {
      try {
        const json j = json::parse(ReadText(rec));
        if (j.value("region", "") == region_dir_) {
          e = SessionFromJson(j);
          e.dir = m.mosaics[i]->dir();
          placed[i] = 1;
          LOG(INFO) << "merge: " << e.name << ": correction recorded in " << rec;
        }
      } catch (const std::exception& ex) {
        throw InputError(rec, std::string("cannot read the session's registration: ") + ex.what());
      }
    }
  }
  std::vector<char> is_new(m.mosaics.size());
  for (size_t i = 0; i < placed.size(); ++i) is_new[i] = !placed[i];
  std::vector<char> gain_fixed = placed;  // the reference (below) defines the exposure too
  m.region_tiles.resize(m.mosaics.size());
  auto update_tiles = [&](size_t i) {
    m.region_tiles[i] = RegionTilesOf(*m.mosaics[i], plan.sessions[i].region_from_session, grid_, plan.level);
  };
  for (size_t i = 0; i < m.mosaics.size(); ++i) update_tiles(i);
  // The reference keeps its georeference.
  if (std::find(placed.begin(), placed.end(), 1) == placed.end()) {
    size_t ref = 0;
    if (!m.options.reference.empty()) {
      std::error_code ec2;
      const std::string want = fs::weakly_canonical(fs::absolute(m.options.reference), ec2).string();
      ref = m.mosaics.size();
      for (size_t i = 0; i < m.mosaics.size(); ++i) {
        if (m.mosaics[i]->dir() == want || m.mosaics[i]->name() == m.options.reference) ref = i;
      }
      if (ref == m.mosaics.size()) {
        throw InputError("--reference", "\"" + m.options.reference + "\" is none of the sessions merged");
      }
    }
    plan.sessions[ref].registered_to = "reference";
    placed[ref] = 1;
    gain_fixed[ref] = 1;
  }
  // Co-registration: the new session overlapping the placed ones most goes next.
  const double g = grid_.GsdM(plan.level);
  for (;;) {
    size_t best = m.mosaics.size();
    size_t best_overlap = 0;
    for (size_t i = 0; i < m.mosaics.size(); ++i) {
      if (placed[i]) continue;
      size_t overlap = 0;
      for (size_t j = 0; j < m.mosaics.size(); ++j) {
        if (placed[j]) overlap += Common(m.region_tiles[i], m.region_tiles[j]).size();
      }
      if (best == m.mosaics.size() || overlap > best_overlap) best = i, best_overlap = overlap;
    }
    if (best == m.mosaics.size()) break;
    RegionSession& e = plan.sessions[best];
    placed[best] = 1;
    if (!m.options.coregister) {
      e.registered_to = "gps (coregistration off)";
      continue;
    }
    if (best_overlap == 0) {
      e.registered_to = "gps (no overlap)";
      LOG(INFO) << "merge: " << e.name << " overlaps no placed session: it keeps its GPS georeference";
      continue;
    }
    auto measure = [&](std::string* names) {
      std::vector<OverlapShift> all;
      for (size_t j = 0; j < m.mosaics.size(); ++j) {
        if (!placed[j] || j == best) continue;
        const std::vector<TileId> common = Common(m.region_tiles[best], m.region_tiles[j]);
        if (common.empty()) continue;
        std::vector<OverlapShift> d =
            MeasureOverlapShifts(*m.mosaics[j], static_cast<int>(j), plan.sessions[j].region_from_session,
                                 *m.mosaics[best], static_cast<int>(best), e.region_from_session, common, grid_,
                                 plan.level, m.cache.get(), m.options.coreg);
        if (names != nullptr && !d.empty()) *names += (names->empty() ? "" : ", ") + plan.sessions[j].name;
        all.insert(all.end(), d.begin(), d.end());
      }
      return all;
    };
    std::string names;
    for (int iteration = 0; iteration < 3; ++iteration) {
      const std::vector<OverlapShift> d = measure(iteration == 0 ? &names : nullptr);
      if (d.empty()) break;
      const SimilarityFit fit = FitCorrection(d, g, plan.pivot, grid_.TileSizeM(plan.level));
      if (iteration == 0) {
        e.before_px = fit.median_before_px;
        e.windows = fit.windows;
      }
      e.windows_used = fit.used;
      e.region_from_session = fit.correction.After(e.region_from_session);
      update_tiles(best);
      LOG(INFO) << "merge: " << e.name << " iteration " << iteration << ": " << fit.windows << " windows, median "
                << fit.median_before_px << " px, " << (fit.translation_only ? "translation" : "similarity") << " "
                << fit.correction.BriefReport();
      if (std::hypot(fit.correction.tx, fit.correction.ty) < 0.02 * g && fit.translation_only) break;
    }
    std::vector<double> after;
    for (const OverlapShift& s : measure(nullptr)) after.push_back(std::hypot(s.shift_px.x, s.shift_px.y));
    e.after_px = after.empty() ? -1 : Median(after);
    e.registered_to = names.empty() ? "gps (no textured overlap)" : names;
  }
  // Ground control points: one similarity for the whole region, every session with it.
  std::vector<char> record = is_new;  // sessions whose registration.json is (re)written
  plan.gcp_file = existing.gcp_file;
  plan.gcp_points = existing.gcp_points;
  plan.gcp_rms_m = existing.gcp_rms_m;
  plan.gcp_correction = existing.gcp_correction;
  if (!m.options.gcp_file.empty() && (existing.gcp_file.empty() || m.options.reregister)) {
    const std::vector<GcpObservation> gcps = ReadGcpList(m.options.gcp_file, plan.epsg);
    std::vector<Eigen::Vector2d> shown, truth;
    for (const GcpObservation& o : gcps) {
      Eigen::Vector2d p = o.shown_m;
      bool found = o.raster.rfind(region_dir_ + "/", 0) == 0;  // the region's own mosaic
      for (size_t i = 0; i < m.mosaics.size() && !found; ++i) {
        if (o.raster.rfind(m.mosaics[i]->dir() + "/", 0) == 0) {
          p = plan.sessions[i].region_from_session.Apply(o.shown_m);
          found = true;
        }
      }
      if (!found) {
        throw InputError(InputLocation{m.options.gcp_file, o.line},
                         "image " + o.raster + " belongs to none of the sessions merged (nor to the region)");
      }
      shown.push_back(p);
      truth.push_back(o.true_m);
    }
    double rms = 0;
    const Similarity2d pin = FitPointCorrection(shown, truth, plan.pivot, &rms);
    for (size_t i = 0; i < m.mosaics.size(); ++i) {
      plan.sessions[i].region_from_session = pin.After(plan.sessions[i].region_from_session);
      update_tiles(i);
      record[i] = 1;
    }
    plan.gcp_file = fs::absolute(m.options.gcp_file).string();
    plan.gcp_points = static_cast<int>(gcps.size());
    plan.gcp_rms_m = rms;
    plan.gcp_correction = pin;
    LOG(INFO) << "merge: pinned to " << gcps.size() << " ground control points: " << pin.BriefReport() << ", RMS "
              << rms << " m";
  } else if (!m.options.gcp_file.empty()) {
    LOG(INFO) << "merge: the region is already pinned to " << existing.gcp_file << " (--reregister to redo it)";
  }
  // Gains of the new sessions against all others: per pair, mean colour of each in the
  // pixels both cover; least squares with a prior towards 1, sessions already placed fixed.
  if (m.options.gain_matching) {
    struct PairStat {
      size_t i, j;
      cv::Vec3d mean_i, mean_j;
      double n;
    };
    std::vector<PairStat> pairs;
    for (size_t i = 0; i < m.mosaics.size(); ++i) {
      for (size_t j = i + 1; j < m.mosaics.size(); ++j) {
        if (gain_fixed[i] && gain_fixed[j]) continue;
        const std::vector<TileId> common = Common(m.region_tiles[i], m.region_tiles[j]);
        if (common.empty()) continue;
        const size_t step = std::max<size_t>(1, common.size() / 100);
        cv::Vec3d si(0, 0, 0), sj(0, 0, 0);
        double n = 0;
        for (size_t t = 0; t < common.size(); t += step) {
          const cv::Rect win = TileWindowPx(grid_, common[t], 0);
          const WarpedWindow a = WarpSessionWindow(*m.mosaics[i], static_cast<int>(i),
                                                   plan.sessions[i].region_from_session, grid_, plan.level, win,
                                                   m.cache.get(), false);
          if (a.covered_px == 0) continue;
          const WarpedWindow b = WarpSessionWindow(*m.mosaics[j], static_cast<int>(j),
                                                   plan.sessions[j].region_from_session, grid_, plan.level, win,
                                                   m.cache.get(), false);
          const cv::Mat both = a.covered & b.covered;
          const int count = cv::countNonZero(both);
          if (count == 0) continue;
          const cv::Scalar ma = cv::mean(a.bgra, both), mb = cv::mean(b.bgra, both);
          for (int c = 0; c < 3; ++c) si[c] += ma[c] * count, sj[c] += mb[c] * count;
          n += count;
        }
        if (n < 1000) continue;
        pairs.push_back(PairStat{i, j, si / n, sj / n, n});
      }
    }
    std::vector<int> unknown(m.mosaics.size(), -1);
    int nu = 0;
    for (size_t i = 0; i < m.mosaics.size(); ++i) {
      if (!gain_fixed[i]) unknown[i] = nu++;
    }
    if (nu > 0 && !pairs.empty()) {
      for (int c = 0; c < 3; ++c) {
        Eigen::MatrixXd H = Eigen::MatrixXd::Zero(nu, nu);
        Eigen::VectorXd r = Eigen::VectorXd::Zero(nu);
        std::vector<double> level_sum(nu, 0), level_n(nu, 0);
        for (const PairStat& p : pairs) {
          // residual g_i μ_i − g_j μ_j, weight n.
          const int ui = unknown[p.i], uj = unknown[p.j];
          const double mi = p.mean_i[c], mj = p.mean_j[c];
          const double gi = plan.sessions[p.i].gain[c], gj = plan.sessions[p.j].gain[c];
          if (ui >= 0) level_sum[ui] += mi * p.n, level_n[ui] += p.n;
          if (uj >= 0) level_sum[uj] += mj * p.n, level_n[uj] += p.n;
          if (ui >= 0 && uj >= 0) {
            H(ui, ui) += p.n * mi * mi;
            H(uj, uj) += p.n * mj * mj;
            H(ui, uj) -= p.n * mi * mj;
            H(uj, ui) -= p.n * mi * mj;
          } else if (ui >= 0) {
            H(ui, ui) += p.n * mi * mi;
            r(ui) += p.n * mi * gj * mj;
          } else {
            H(uj, uj) += p.n * mj * mj;
            r(uj) += p.n * mj * gi * mi;
          }
        }
        for (int u = 0; u < nu; ++u) {
          const double mu = level_n[u] > 0 ? level_sum[u] / level_n[u] : 128.0;
          const double w = m.options.gain_prior_pixels * mu * mu;
          H(u, u) += w;
          r(u) += w;
        }
        const Eigen::VectorXd x = H.ldlt().solve(r);
        for (size_t i = 0; i < m.mosaics.size(); ++i) {
          if (unknown[i] < 0) continue;
          const double v = x(unknown[i]);
          plan.sessions[i].gain[c] = std::isfinite(v) ? std::clamp(v, m.options.min_gain, m.options.max_gain) : 1.0;
        }
      }
    }
  }
  // Record: each new session's correction in the session, the plan in the region.
  json sessions = json::array();
  for (size_t i = 0; i < plan.sessions.size(); ++i) {
    sessions.push_back(SessionToJson(plan.sessions[i]));
    if (!record[i]) continue;
    json rec = SessionToJson(plan.sessions[i]);
    rec["region"] = region_dir_;
    rec["epsg"] = plan.epsg;
    try {
      WriteTextAtomic(plan.sessions[i].dir + "/registration.json", rec.dump(2) + "\n");
    } catch (const InputError& e) {
      LOG(WARNING) << "merge: " << e.what() << " (the correction stays in region.json)";
    }
    LOG(INFO) << "merge: " << plan.sessions[i].name << ": " << plan.sessions[i].registered_to << ", "
              << plan.sessions[i].region_from_session.BriefReport();
  }
  json j{{"format", "orthofuse region 1"},
               {"epsg", plan.epsg},
               {"level", plan.level},
               {"gsd_m", grid_.GsdM(plan.level)},
               {"num_bands", plan.num_bands},
               {"weights", plan.weights},
               {"pivot_x_m", plan.pivot.x()},
               {"pivot_y_m", plan.pivot.y()},
               {"sessions", sessions}};
  if (!plan.gcp_file.empty()) {
    j["gcp"] = json{{"file", plan.gcp_file}, {"points", plan.gcp_points}, {"rms_m", plan.gcp_rms_m},
                    {"correction", SimToJson(plan.gcp_correction)}};
  }
  WriteTextAtomic(plan_path, j.dump(2) + "\n");
  m.planned = true;
  return plan;
}

}  // namespace orthofuse
