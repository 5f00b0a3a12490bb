#pragma once
// Which aligned photos go into the mosaic, and why the others do not (issue 22). A real
// photo set holds photos that help the alignment but spoil a mosaic: take-off, climb and
// landing photos far below the survey height (smeared blobs at a coarse GSD), blurred or
// badly exposed photos, photos too oblique for the ground model (a fixed wing banking in a
// turn), photos the aligner could not tie to the others (placed from a nadir guess), and
// duplicates (the same view as a photo already chosen). The first reason that applies, in
// that order, is the one given.
//
//   const PhotoSelection sel = SelectPhotos(alignment, PhotoSelectionOptions());
//   for (const PhotoChoice& c : sel.choices) if (!c.blend) LOG(INFO) << c.reason;
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/slam/photo_aligner.h"

namespace orthofuse {

struct PhotoSelectionOptions {
  // A photo lower than this fraction of the survey's median height above the ground is a
  // take-off / climb / landing photo, (0, 1).
  double min_height_fraction = 0.7;
  // Sharpness (Laplacian variance) below this fraction of the median: blurred, [0, 1).
  double min_sharpness_fraction = 0.3;
  double min_mean_intensity = 25;   // darker on average: badly exposed, 0..255
  double max_mean_intensity = 235;  // brighter on average: badly exposed
  double max_clipped_fraction = 0.3;  // more pixels black or white: badly exposed, (0, 1]
  // Optical axis further than this from the ground normal (straight down): too oblique, deg.
  double max_oblique_deg = 25.0;
  // A photo whose centre is within this fraction of the survey height of a photo already
  // chosen, looking the same way within duplicate_max_deg, is a duplicate, [0, 1) (0: none).
  double duplicate_fraction = 0.02;
  double duplicate_max_deg = 3.0;
  // Photos the aligner did not tie to the others are blended only with an attitude prior
  // (a gimbal); without one their pose is a nadir guess.
  bool blend_unaligned_with_attitude = true;
  // Returns false naming the field when a value is out of range.
  bool Check(std::string* reason) const;
};

// What one photo gets.
struct PhotoChoice {
  int64_t id = 0;
  std::string name;
  bool blend = false;
  std::string reason;        // why left out ("low: 18 m above the ground, survey 120 m"), or ""
  std::string reason_key;    // the reason's kind: "low", "not aligned", "blurred", "exposure", "oblique", "duplicate"
  double height_m = 0;       // above the ground under it
  double off_nadir_deg = 0;  // optical axis from straight down
};

struct PhotoSelection {
  std::vector<PhotoChoice> choices;       // in alignment.photos order
  std::map<std::string, int> left_out;    // reason_key → count
  double survey_height_m = 0;             // median height above ground of the aligned photos
  double ground_z_m = 0;                  // median ground height (ENU z) under them
  int blended = 0;
  // "150 of 167 photos to blend; left out: 9 low, 3 oblique, 5 not aligned".
  std::string BriefReport() const;
};

// `priors[i]` (the photos' priors, alignment order) tells which photos had an attitude
// prior and names them. Heights: aligned photos above the median of the points they see,
// others above the survey's median ground.
PhotoSelection SelectPhotos(const PhotoAlignment& alignment, const std::vector<PhotoPrior>& priors,
                            const PhotoSelectionOptions& options);

}  // namespace orthofuse
