# orthofuse — the default configuration. Every key is optional: a key left out keeps the
# value shown here. Unknown keys, wrong types and out-of-range values are rejected with the
# file, the line and the key. Use your own copy with `orthofuse --config FILE <command>`,
# and check it with `orthofuse config FILE`.
#
# The simulator has its own scenario file format (orthofuse simulate --scenario FILE); its
# every key is written, with the values used, to <flight>/truth/scenario.yaml.

frames:                # which frames of a video / frame folder / photo folder / dataset are used
  stride: 1            # take every n-th frame of the window; integer >= 1
  start_s: 0.0         # window start, seconds after the source's first frame (inclusive); >= 0
  end_s: -1.0          # window end, seconds after the first frame (exclusive); < 0: to the end
  max_frames: 0        # use at most this many frames; 0: no limit; integer >= 0
  reverse: false       # play a frame list backwards on a forward-running clock (not videos)

gps:                   # how GPS logs are read
  nmea_require_checksum: true   # NMEA: skip sentences without a *hh checksum (wrong ones always are)
  srt_clock: datetime  # DJI SRT time source: datetime (the block's date-time line) or subtitle
                       # (the subtitle start time, i.e. the video clock)
  local_utc_offset_min: 0   # zone of DJI SRT date-times and EXIF DateTimeOriginal, minutes east
                            # of UTC (-840..840; e.g. 120 for UTC+2); t_g = local time - offset
  dji_altitude: absolute    # DJI SRT/XMP height: absolute (above MSL) or relative (above take-off)
  csv_alt_ref: unknown      # what the CSV alt column is above: ellipsoid, msl, relative, unknown
  max_hacc_m: 50.0          # skip fixes reporting a horizontal accuracy worse than this, metres; > 0

map:
  crs: auto            # map CRS: auto (the UTM/UPS zone of the first fix, kept for the session)
                       # or EPSG:326zz / EPSG:327zz / EPSG:32661 / EPSG:32761

camera:
  profile: ""          # camera model: "" (from the input: camera.yaml, config.cfg, EXIF model),
                       # a profile name in config/cameras (e.g. dji_fc300s) or a YAML file

blender:               # the mapping back end (orthofuse map); --bands/--memory-mb/--no-gain-compensation override
  num_bands: 5         # multiband pyramid bands, 1..8 (band b is 2^b coarser than the mosaic)
  memory_budget_mb: 1024   # tile pyramids + keyframe cache kept in memory, MiB (>= 1); the
                           # least recently used spill to SESSION/spill and come back on demand
  gain_compensation: true  # match each keyframe's exposure to the mosaic already under it
  max_view_angle_deg: 50.0 # clip rays farther than this from the ground normal, degrees (0, 85]
  write_weights: false     # also write each tile's blend weight (SESSION/weights/L<l>/<c>_<r>.tif,
                           # Float32) for `orthofuse merge`, which then weighs flights as the
                           # blender weighs keyframes (else by distance from the coverage edge)
  flush_every_keyframes: 25 # new keyframes' tiles are written every this many keyframes blended (0: only at
                            # re-blends and the end), >= 0; lower for `live` (tiles sooner, more rewrites)

pipeline:              # `orthofuse run`: when keyframes are blended, re-posed, left out
  settle_keyframes: 5        # a keyframe is blended once local BA has not moved it for this many new
                             # keyframes (the live view is this far behind the SLAM), >= 0
  update_batch_keyframes: 10 # settled keyframes are re-posed, the ground refreshed, every this many, >= 1
  repose_px: 3.0             # a new georeference re-poses every keyframe when it moves one this far, mosaic px, > 0
  live_reblend_px: 3.0       # during the flight a keyframe moved this far is re-blended, mosaic px, > 0
  final_reblend_px: 1.0      # the final pass re-blends every keyframe moved this far, mosaic px, > 0
  max_keyframe_overlap: 0.8  # a keyframe is left out of the mosaic (a redundant view, counted) when
                             # more than this fraction of the ground under the central window of its
                             # image is under the central windows of blended ones already, (0, 1];
                             # 1 blends every keyframe
  central_window: 0.5        # the central window of the redundancy test, fraction of width and height, (0, 1]
  coverage_cell_px: 4.0      # cell of the mosaic-coverage grid of that test, mosaic px, > 0
  ground_cell_m: 10.0        # cell of the height grid from the georeferenced map points, m, > 0
  ground_inlier_threshold_m: 2.0  # RANSAC inlier distance of the ground plane, m, > 0
  keyframe_queue: 64         # keyframes waiting for the back end (a replay blocks the SLAM when full), >= 1

sync:                  # `orthofuse run`: GPS-video time offset t_vg and the Sim3 to the Earth
  coarse: auto             # how t_vg is searched: auto = every offset at which the video overlaps the
                           # GPS log, from the track's shape (the clocks may be hours apart);
                           # window = only +- search_window_s around the median t_g - t_v of fixes
                           # with a video time (DJI SRT), else around 0
  search_window_s: 10.0    # coarse: window: t_vg is searched over +- this around that centre, s, >= 0
  # t_vg_hint_s: 1780000002.5  # the user's t_vg (--t-vg-hint), s: search only +- t_vg_window_s around it
  t_vg_window_s: 10.0      # half-width of the search around t_vg_hint_s, s, > 0 (--t-vg-window)
  # prior_t_vg_s: 1780000000   # t_vg from the clocks' metadata (MP4 creation_time, EXIF time), s: picks
                           # among offsets the data cannot tell apart, and is kept when t_vg is not
                           # observable (a straight flight); clear data overrides it
  prior_sigma_s: 60.0      # 1-sigma of that prior, s, > 0
  ambiguity_ratio: 1.5     # offsets whose misfits are within this ratio are a tie the data cannot settle, >= 1
  max_relative_misfit: 0.25  # the best offset must explain all but this fraction of the GPS track's variance
                           # (a hover or a log of another flight explains none), (0, 1]
  default_hacc_m: 2.0      # horizontal 1-sigma per axis of a fix that reports none, m, > 0
  default_vacc_m: 4.0      # vertical 1-sigma of a fix that reports none, m, > 0
  outlier_gate_m: 10.0     # a fix farther than this (and 99.9 % unlikely) from the fit is rejected, m, > 0
  nadir_sigma_deg: 1.0     # the camera looks straight down (stabilised gimbal) to this, 1-sigma per
                           # keyframe, degrees; holds the map's tilt, which positions alone leave to the
                           # GPS's vertical noise. Used only when the GPS agrees the cameras look down
                           # (an oblique camera keeps the GPS's tilt); 0 = off

slam:                  # the feature SLAM of `orthofuse run` (monocular, ORB + Ceres local BA)
  working_max_side: 960    # frames are undistorted and downscaled so the longest side is at most this, px [160, 4096]
  features: 1500           # ORB features per frame, spread over a grid of cells [100, 20000]
  init_features: 3000      # features while initialising (more matches for the two-view start)
  pyramid_levels: 8        # ORB scale pyramid levels (factor 1.2) [1, 16]
  init_window_px: 150.0    # initialisation: matches searched this far from the same pixel, px
  init_min_parallax_deg: 1.0  # initialisation needs this median parallax of the triangulated points, degrees
  track_radius_px: 15.0    # projection search radius around the predicted pixel (times the octave scale), px
  min_tracked_inliers: 30  # fewer inliers than this after the local-map pass: the frame is lost
  keyframe_tracked_ratio: 0.8   # new keyframe when fewer than this fraction of the reference keyframe's points is tracked
  keyframe_max_interval_s: 1.0  # ... or the last keyframe is older than this, seconds
  ba_window: 10            # keyframes optimised together in local BA (the rest that see their points are fixed)
  abort_ba_when_tracker_waits: true  # local BA stops early while tracking waits for the mapper (threaded mode)
  ba_min_iterations_before_abort: 6  # ... but not before this many iterations, >= 0
  cull_keyframes: true     # drop keyframes whose points other keyframes see 3 times (90 %)
  lost_frames_before_new_map: 20  # frames lost in a row before a new map starts (the georeference joins them)
  deterministic: false     # local mapping inline in the tracking thread: the same input gives the same keyframes
