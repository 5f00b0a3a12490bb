# The mapping back end: ortho-rectification, the multiband blender, the tile grid and store,
# the writers. Depends on core's base and geometry only (no GPS, no SLAM); GDAL private.
# internal/ holds the row kernels and the collapsed-tile pool (private to this library).
orthofuse_add_library(
  NAME orthofuse_blender
  SRCS
    gain_compensation.cc
    gdal_env.cc
    geotiff_io.cc
    orthorectifier.cc
    internal/collapsed_tile_pool.cc
    internal/multiband_kernels.cc
    multiband_tile.cc
    tiled_blender.cc
    tile_store.cc
    tile_grid.cc
    tile_writer.cc
    mosaic_export.cc
    mosaic_session.cc
    height_grid_io.cc
    region_sources.cc
    image_shift.cc
    coregistration.cc
    region_merge.cc
    region_merge_plan.cc
    session_products.cc
    report_images.cc
  PUBLIC_LINK
    orthofuse_geometry
  PRIVATE_LINK
    GDAL::GDAL
    nlohmann_json::nlohmann_json
)
# AVX2 row kernels of the blender, used when the CPU has AVX2 (checked at run time; the
# build stays x86-64 baseline). -ffp-contract=off: no FMA, so the results are the same bits
# as the SSE2 code's (blender/multiband_kernels_avx2.h).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(orthofuse_blender PRIVATE internal/multiband_kernels_avx2.cc)
  set_source_files_properties(internal/multiband_kernels_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-ffp-contract=off")
  target_compile_definitions(orthofuse_blender PRIVATE ORTHOFUSE_AVX2_KERNELS=1)
endif()

orthofuse_add_test(NAME blender/geotiff_io SRCS geotiff_io_test.cc LINK orthofuse_blender GDAL::GDAL)
# The fixed tile grid and the tile writers (GeoTIFF tiles, mosaic.vrt, COG, XYZ).
orthofuse_add_test(NAME blender/tile_grid SRCS tile_grid_test.cc LINK orthofuse_blender GDAL::GDAL)
orthofuse_add_test(NAME blender/tile_writer SRCS tile_writer_test.cc LINK orthofuse_blender GDAL::GDAL)
orthofuse_add_test(NAME blender/mosaic_export SRCS mosaic_export_test.cc LINK orthofuse_blender GDAL::GDAL)
# The incremental multiband blender: one tile's accumulators, the tiled blender.
orthofuse_add_test(NAME blender/multiband_tile SRCS multiband_tile_test.cc LINK orthofuse_blender)
orthofuse_add_test(NAME blender/tiled_blender SRCS tiled_blender_test.cc LINK orthofuse_blender)
# The tile store: memory budget, LRU spill to disk and bit-exact restore.
orthofuse_add_test(NAME blender/tile_store SRCS tile_store_test.cc LINK orthofuse_blender)
orthofuse_add_test(NAME blender/orthorectifier SRCS orthorectifier_test.cc LINK orthofuse_blender orthofuse_sim orthofuse_eval)
orthofuse_add_test(NAME blender/gain_compensation SRCS gain_compensation_test.cc LINK orthofuse_blender)
# The mapping session: rectify + blend + write, re-blend on pose and ground changes, tile events.
orthofuse_add_test(NAME blender/mosaic_session SRCS mosaic_session_test.cc LINK orthofuse_blender orthofuse_sim)
# A HeightGrid from a DEM GeoTIFF (ellipsoidal heights → session ENU).
orthofuse_add_test(NAME blender/height_grid_io SRCS height_grid_io_test.cc LINK orthofuse_blender GDAL::GDAL)
# Many sessions into one regional mosaic: co-registration, gains, tile ranges, idempotence.
orthofuse_add_test(NAME blender/region_merge SRCS region_merge_test.cc LINK orthofuse_blender GDAL::GDAL TIMEOUT 600)
# The session's by-products (dsm.tif, points.ply, track/footprints GeoJSON, report pictures).
orthofuse_add_test(NAME blender/session_products SRCS session_products_test.cc LINK orthofuse_blender GDAL::GDAL)
