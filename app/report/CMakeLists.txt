# The session report (report.html, index.html, stats.json sections) and `orthofuse serve`.
orthofuse_add_library(
  NAME orthofuse_report
  SRCS
    report.cc
    report_page.cc
    report_sections.cc
    report_sections_map.cc
    session_data.cc
    session_figures.cc
    session_server.cc
    viewer.cc
  PUBLIC_LINK
    orthofuse_blender
    nlohmann_json::nlohmann_json
  PRIVATE_LINK
    PkgConfig::HTTPLIB
)

# Reading a session, the figures, report.html / index.html / stats.json from a small fixture.
orthofuse_add_test(NAME app/report SRCS report_test.cc report_fixture.cc LINK orthofuse_report)
# `serve` on 127.0.0.1: static files, tiles-version, on-demand XYZ tiles.
orthofuse_add_test(NAME app/report_server SRCS session_server_test.cc report_fixture.cc
  LINK orthofuse_report PkgConfig::HTTPLIB)
# The pages in headless Chromium (skips without /usr/bin/chromium): no script errors, every
# section, charts drawn; the viewer showing the mosaic from `serve`. Screenshots under docs/img/.
orthofuse_add_test(NAME app/report_browser SRCS report_browser_test.cc report_fixture.cc browser_check.cc
  LINK orthofuse_report PkgConfig::HTTPLIB TIMEOUT 300)
# A simulated hilly flight replayed through the pipeline (app/pipeline's ReplayFlight): its
# by-products (dsm.tif vs the truth DEM, points.ply, track.geojson, stats.json) and its report
# in headless Chromium (skipped without /usr/bin/chromium); Brighton Beach with ORTHOFUSE_DATA.
orthofuse_add_test(NAME app/report/run_products SRCS run_products_test.cc browser_check.cc
  LINK orthofuse_pipeline orthofuse_sim orthofuse_report GDAL::GDAL TIMEOUT 900)
