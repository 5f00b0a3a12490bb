#pragma once

#include <opencv2/core.hpp>

#include <optional>
#include <string>

namespace orthofuse {

// A north-up raster grid in a projected CRS: pixel (col,row)'s area is
// [x_min + col·gsd, x_min + (col+1)·gsd) × (y_max − (row+1)·gsd, y_max − row·gsd], metres.
struct RasterGrid {
  int epsg = 0;          // CRS, e.g. 32649 (UTM 49N)
  double x_min_m = 0;    // easting of the left edge of column 0
  double y_max_m = 0;    // northing of the top edge of row 0
  double gsd_m = 0;      // metres per pixel, > 0
  int width_px = 0;
  int height_px = 0;

  // Easting/northing of the centre of pixel (col,row).
  double ColToX(double col) const { return x_min_m + (col + 0.5) * gsd_m; }
  double RowToY(double row) const { return y_max_m - (row + 0.5) * gsd_m; }
};

// Edge of the internal tiles of a tiled GeoTIFF written here, pixels.
constexpr int kGeoTiffBlockPx = 256;

struct GeoTiffWriteOptions {
  bool deflate = true;  // DEFLATE compression with a horizontal predictor
  int deflate_level = 6;  // GDAL's ZLEVEL, 1 (fastest) .. 9 (smallest)
  bool tiled = true;    // 256x256 internal tiles (good for big rasters, readable by all tools)
};

// Writes an 8-bit BGR (CV_8UC3) or BGRA (CV_8UC4, A = coverage) image as a georeferenced
// GeoTIFF: bands R,G,B[,alpha], the grid's EPSG CRS, PixelIsArea, exact geotransform.
// Atomic: written to `path.tmp` and renamed, so a reader never sees half a file. Throws
// InputError naming the path on failure. Thread-safe for different paths.
void WriteGeoTiff(const std::string& path, const cv::Mat& bgr_or_bgra, const RasterGrid& grid,
                  const GeoTiffWriteOptions& options = {});

// Reads an 8-bit GeoTIFF (or any GDAL raster with 3 or 4 byte bands) back as BGR/BGRA and
// its grid (north-up only; EPSG from the CRS's authority code, 0 if it has none). Throws
// InputError naming the file when it cannot be opened, is rotated, or has no georeference.
cv::Mat ReadGeoRaster(const std::string& path, RasterGrid* grid);

// Single-band Float32 rasters (DEMs, truth/dem.tif): the one reader and writer of them; the
// rest of the code base (app/, render/) holds no GDAL.

struct FloatGeoTiffWriteOptions {
  std::optional<double> nodata;  // the band's nodata value (e.g. -9999), none when unset
  std::string unit;              // the band's unit type, e.g. "m" ("" = none)
  std::string description;       // the band's description ("" = none)
};

// Writes a CV_32F image as a single-band Float32 GeoTIFF: DEFLATE with the floating-point
// predictor, tiled (256x256), the grid's EPSG CRS, PixelIsArea, exact geotransform, and the
// band's nodata, unit and description from `options`. Values are written as they are (cells
// meant as nodata must already hold options.nodata). Atomic like WriteGeoTiff. Throws
// InputError naming the path on failure (bad image type or size, unknown EPSG, GDAL errors).
void WriteFloatGeoTiff(const std::string& path, const cv::Mat& values, const RasterGrid& grid,
                       const FloatGeoTiffWriteOptions& options = {});

// Band 1 of a raster read as 32-bit floats, with its georeference (ReadFloatRaster).
struct FloatRaster {
  // CV_32F, rows × cols of the raster: stored value · scale + offset (GDAL's band scale and
  // offset, 1 and 0 unless set); NaN where the value is the band's nodata or not finite.
  cv::Mat values;
  // GDAL's geotransform: the CRS position of pixel corner (col, row) is
  // (gt[0] + col·gt[1] + row·gt[2], gt[3] + col·gt[4] + row·gt[5]).
  double geotransform[6] = {0, 1, 0, 0, 0, 1};
  double pixel_from_geo[6] = {0, 1, 0, 0, 0, 1};  // its inverse: CRS position → (col, row)
  std::string crs_wkt;  // the CRS as WKT2 ("" when the raster has none)
  // North-up reads: the grid (epsg from the CRS's authority code, 0 if it has none). Other
  // reads: epsg only, the rest zero.
  RasterGrid grid;
};

struct FloatRasterReadOptions {
  // true: exactly one band, north-up with square pixels (fills FloatRaster::grid), any or no
  // CRS. false (a DEM in any CRS, sampled through its geotransform): band 1 of one or more,
  // any invertible geotransform, a CRS required.
  bool north_up = true;
  // Prefixed to every error message (after the file name), e.g. "world.dem: ".
  std::string context;
};

// Reads band 1 of any raster GDAL opens (GeoTIFF or other, any numeric type) as Float32.
// Throws InputError naming the file (messages prefixed with options.context) when it cannot
// be opened or read, has no geotransform, or breaks the requirements of options.north_up:
// "a DEM needs exactly 1 band, found N", "is not a north-up raster with square pixels";
// "the raster has no band", "the raster has no geotransform", "the geotransform is not
// invertible", "the raster has no CRS".
FloatRaster ReadFloatRaster(const std::string& path, const FloatRasterReadOptions& options = {});

}  // namespace orthofuse
