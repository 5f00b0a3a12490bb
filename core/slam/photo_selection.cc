#include "core/slam/photo_selection.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace orthofuse {
namespace {

double MedianOf(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::string Fmt(const char* fmt, double a, double b = 0, double c = 0) {
  char buf[200];
  std::snprintf(buf, sizeof(buf), fmt, a, b, c);
  return buf;
}

}  // namespace

bool PhotoSelectionOptions::Check(std::string* reason) const {
  auto fail = [reason](const char* why) {
    if (reason) *reason = why;
    return false;
  };
  if (!(min_height_fraction > 0 && min_height_fraction < 1)) return fail("min_height_fraction: must be in (0, 1)");
  if (!(min_sharpness_fraction >= 0 && min_sharpness_fraction < 1)) return fail("min_sharpness_fraction: must be in [0, 1)");
  if (!(min_mean_intensity >= 0 && max_mean_intensity <= 255 && min_mean_intensity < max_mean_intensity))
    return fail("min_mean_intensity / max_mean_intensity: must be 0 <= min < max <= 255");
  if (!(max_clipped_fraction > 0 && max_clipped_fraction <= 1)) return fail("max_clipped_fraction: must be in (0, 1]");
  if (!(max_oblique_deg > 0 && max_oblique_deg <= 90)) return fail("max_oblique_deg: must be in (0, 90]");
  if (!(duplicate_fraction >= 0 && duplicate_fraction < 1)) return fail("duplicate_fraction: must be in [0, 1)");
  if (!(duplicate_max_deg >= 0 && duplicate_max_deg <= 90)) return fail("duplicate_max_deg: must be in [0, 90]");
  return true;
}

std::string PhotoSelection::BriefReport() const {
  std::string s = std::to_string(blended) + " of " + std::to_string(choices.size()) + " photos to blend" +
                  Fmt(" (survey %.1f m above the ground)", survey_height_m);
  if (!left_out.empty()) {
    s += "; left out:";
    bool first = true;
    for (const auto& [why, count] : left_out) {
      s += (first ? " " : ", ") + std::to_string(count) + " " + why;
      first = false;
    }
  }
  return s;
}

PhotoSelection SelectPhotos(const PhotoAlignment& alignment, const std::vector<PhotoPrior>& priors,
                            const PhotoSelectionOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw std::invalid_argument("PhotoSelectionOptions: " + why);
  if (priors.size() != alignment.photos.size()) throw std::invalid_argument("SelectPhotos: one prior per photo");
  PhotoSelection sel;
  const size_t n = alignment.photos.size();
  // The ground under each aligned photo: the median height of the points it sees.
  std::vector<double> ground(n, std::nan("")), heights, grounds, sharpness;
  for (size_t i = 0; i < n; ++i) {
    const AlignedPhoto& a = alignment.photos[i];
    sharpness.push_back(a.sharpness);
    if (!a.aligned || i >= alignment.points.size() || alignment.points[i].empty()) continue;
    std::vector<double> z;
    for (const Eigen::Vector3d& p : alignment.points[i]) z.push_back(p.z());
    ground[i] = MedianOf(z);
    grounds.push_back(ground[i]);
    heights.push_back(a.world_from_cam.translation.z() - ground[i]);
  }
  sel.survey_height_m = MedianOf(heights);
  sel.ground_z_m = MedianOf(grounds);
  const double median_sharpness = MedianOf(sharpness);
  std::vector<size_t> chosen;  // blended so far
  for (size_t i = 0; i < n; ++i) {
    const AlignedPhoto& a = alignment.photos[i];
    PhotoChoice c;
    c.id = a.id;
    c.name = priors[i].name;
    const Eigen::Vector3d centre = a.aligned ? a.world_from_cam.translation : priors[i].position;
    c.height_m = centre.z() - (std::isfinite(ground[i]) ? ground[i] : sel.ground_z_m);
    const Eigen::Vector3d axis = a.world_from_cam.rotation * Eigen::Vector3d::UnitZ();
    c.off_nadir_deg = std::acos(std::clamp(-axis.z(), -1.0, 1.0)) * 180 / M_PI;
    auto leave_out = [&](const std::string& key, const std::string& text) {
      if (!c.reason.empty()) return;
      c.reason_key = key;
      c.reason = key + ": " + text;
    };
    if (sel.survey_height_m > 0 && c.height_m < options.min_height_fraction * sel.survey_height_m) {
      leave_out("low", Fmt("%.1f m above the ground, the survey %.1f m", c.height_m, sel.survey_height_m));
    }
    if (!a.aligned && !(options.blend_unaligned_with_attitude && priors[i].world_from_cam_rotation)) {
      leave_out("not aligned", "tied to the others by " + std::to_string(a.observations) +
                                   " observations, and no attitude to place it by");
    }
    if (median_sharpness > 0 && a.sharpness < options.min_sharpness_fraction * median_sharpness) {
      leave_out("blurred", Fmt("sharpness %.1f, the survey's median %.1f", a.sharpness, median_sharpness));
    }
    if (a.mean_intensity < options.min_mean_intensity || a.mean_intensity > options.max_mean_intensity ||
        a.clipped_fraction > options.max_clipped_fraction) {
      leave_out("exposure", Fmt("mean %.0f of 255, %.0f %% of the pixels clipped", a.mean_intensity,
                                100 * a.clipped_fraction));
    }
    if (a.aligned && c.off_nadir_deg > options.max_oblique_deg) {
      leave_out("oblique", Fmt("looks %.1f deg from straight down (limit %.0f)", c.off_nadir_deg, options.max_oblique_deg));
    }
    if (c.reason.empty() && sel.survey_height_m > 0) {
      // The same view as a photo already chosen (the camera hovering, a file copied twice).
      const double near_m = options.duplicate_fraction * sel.survey_height_m;
      for (size_t j : chosen) {
        const AlignedPhoto& b = alignment.photos[j];
        const Eigen::Vector3d axis_b = b.world_from_cam.rotation * Eigen::Vector3d::UnitZ();
        if ((b.world_from_cam.translation - centre).norm() <= near_m &&
            axis.dot(axis_b) >= std::cos(options.duplicate_max_deg * M_PI / 180)) {
          leave_out("duplicate", Fmt("within %.1f m and %.0f deg of ", (b.world_from_cam.translation - centre).norm(),
                                     std::acos(std::clamp(axis.dot(axis_b), -1.0, 1.0)) * 180 / M_PI) +
                                     sel.choices[j].name + ", already in");
          break;
        }
      }
    }
    c.blend = c.reason.empty();
    if (c.blend) chosen.push_back(i);
    if (c.blend) {
      ++sel.blended;
    } else {
      ++sel.left_out[c.reason_key];
    }
    sel.choices.push_back(c);
  }
  return sel;
}

}  // namespace orthofuse
