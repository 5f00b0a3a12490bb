#pragma once
// Robust georeference of a reconstruction from bad GPS (issue 22): a similarity from the
// reconstruction's camera centres to their GPS fixes, with a GPS time lag along the flight
// direction (a fix taken dt late is off by dt × velocity), found by MSAC over 3-photo
// samples (well spread ones only) and refined on the inliers; per-fix residuals and weights
// for the bundle adjustment's priors that follow. Residuals are measured in each fix's own
// sigmas (horizontal and vertical: Mahalanobis), times a robust scale when the fixes are
// noisier than they claim.
//
//   GeorefInput in;  // per photo: centre (reconstruction), fix (ENU), sigmas, velocity
//   const RobustGeoreference g = FitRobustGeoreference(in, RobustGeorefOptions());
//   g.target_from_source * c + g.lag_s * v ≈ fix; g.weight[i] for photo i's prior
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/geometry/sim3.h"

namespace orthofuse {

struct GeorefInput {
  std::vector<Eigen::Vector3d> source;    // camera centres, reconstruction frame
  std::vector<Eigen::Vector3d> target;    // their GPS fixes, ENU metres
  std::vector<double> sigma_m;            // each fix's horizontal 1-sigma, > 0
  std::vector<double> sigma_v_m;          // its vertical 1-sigma, > 0 (empty: = sigma_m)
  std::vector<Eigen::Vector3d> velocity;  // ENU m/s at each fix (zero when unknown)
};

struct RobustGeorefOptions {
  int ransac_iterations = 300;   // 3-photo samples, >= 1
  // A fix is an inlier within this Mahalanobis distance (its sigmas times the robust scale);
  // 3.76 = sqrt of the 99.7 % quantile of chi-square with 3 degrees of freedom, > 0.
  double inlier_sigmas = 3.76;
  double min_inlier_m = 0.5;     // ... but never tighter than this, metres, > 0
  // Inliers beyond this Mahalanobis distance get a weight falling as 1 / distance, > 0.
  double full_weight_sigmas = 2.5;
  double max_lag_s = 2.0;        // |GPS lag| is capped at this, s (0: no lag is fitted)
  double min_planarity = 0.05;   // below this ratio of the centres' 2nd to 1st spread, only translation + scale are fitted
  uint64_t seed = 1;             // RANSAC sampling
  // Returns false naming the field when a value is out of range.
  bool Check(std::string* reason) const;
};

struct RobustGeoreference {
  bool valid = false;
  Sim3d target_from_source;        // identity when not valid
  double lag_s = 0;                // the fixes are this late (s); their positions run ahead by lag × velocity
  std::vector<Eigen::Vector3d> residual_m;  // S c + lag v - fix, per photo
  std::vector<bool> inlier;
  // For the photo's prior: 1 / robust scale, less beyond full_weight_sigmas; 0 for an outlier.
  std::vector<double> weight;
  double robust_scale = 1;         // the inliers' spread in units of their sigmas (>= 1)
  double robust_sigma_m = 0;       // 1.4826 × median inlier residual, metres
  double inlier_rms_m = 0;
  int inliers = 0;
  std::string message;             // why not valid, or a note (e.g. "collinear: rotation held")
  std::string BriefReport() const;
};

// Fits the similarity and lag (see above). Fewer than 3 photos: translation only.
RobustGeoreference FitRobustGeoreference(const GeorefInput& in, const RobustGeorefOptions& options);

}  // namespace orthofuse
