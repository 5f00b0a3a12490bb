#include "blender/tile_writer.h"

#include <cpl_error.h>
#include <gdal_priv.h>
#include <glog/logging.h>
#include <ogr_spatialref.h>

#include <atomic>
#include <cstdio>
#include <exception>
#include <mutex>
#include <thread>
#include <filesystem>
#include <fstream>
#include <regex>
#include <stdexcept>
#include <system_error>
#include <vector>

#include "blender/gdal_env.h"
#include "blender/geotiff_io.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace fs = std::filesystem;

namespace {

void CreateDirOrThrow(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw InputError(dir, "cannot create the folder: " + ec.message());
  }
}

}  // namespace

TileWriter::TileWriter(const std::string& session_dir, int epsg, const TileGrid& grid)
    : TileWriter(session_dir, epsg, grid, Options()) {}

TileWriter::TileWriter(const std::string& session_dir, int epsg, const TileGrid& grid,
                       const Options& options)
    : session_dir_(session_dir), epsg_(epsg), grid_(grid), options_(options) {
  EnsureGdalRegistered();
  OGRSpatialReference srs;
  if (srs.importFromEPSG(epsg) != OGRERR_NONE) {
    throw std::invalid_argument("TileWriter: unknown EPSG code " + std::to_string(epsg));
  }
  char* wkt = nullptr;
  srs.exportToWkt(&wkt);  // WKT1, as GDALBuildVRT writes it
  srs_wkt_ = wkt != nullptr ? wkt : "";
  CPLFree(wkt);
  CreateDirOrThrow(session_dir_ + "/tiles");
  ScanExistingTiles();
}

std::string TileWriter::TilePath(const TileId& tile) const {
  return session_dir_ + "/tiles/L" + std::to_string(tile.level) + "/" + std::to_string(tile.col) +
         "_" + std::to_string(tile.row) + ".tif";
}

std::string TileWriter::VrtPath() const { return session_dir_ + "/mosaic.vrt"; }

void TileWriter::ScanExistingTiles() {
  static const std::regex kLevel("L([0-9]+)");
  static const std::regex kTile("(-?[0-9]+)_(-?[0-9]+)\\.tif");
  std::error_code ec;
  for (const auto& level_dir : fs::directory_iterator(session_dir_ + "/tiles", ec)) {
    std::smatch m;
    const std::string name = level_dir.path().filename().string();
    if (!level_dir.is_directory() || !std::regex_match(name, m, kLevel)) continue;
    const int level = std::stoi(m[1]);
    if (level > grid_.options().max_level) continue;
    level_dirs_.insert(level);
    for (const auto& file : fs::directory_iterator(level_dir.path(), ec)) {
      const std::string fname = file.path().filename().string();
      if (std::regex_match(fname, m, kTile)) {
        tiles_.insert(TileId{level, std::stoi(m[1]), std::stoi(m[2])});
      }
    }
  }
  if (!tiles_.empty()) {
    LOG(INFO) << "TileWriter: " << tiles_.size() << " tiles already in " << session_dir_;
    vrt_dirty_ = true;
  }
}

void TileWriter::EnsureLevelDir(int level) {
  if (level_dirs_.count(level)) return;
  CreateDirOrThrow(session_dir_ + "/tiles/L" + std::to_string(level));
  level_dirs_.insert(level);
}

void TileWriter::WriteTile(const TileId& tile, const cv::Mat& bgra) { WriteTiles({{tile, bgra}}, 1); }

void TileWriter::WriteTiles(const std::vector<std::pair<TileId, cv::Mat>>& tiles, int threads) {
  for (const auto& [tile, bgra] : tiles) {
    if (bgra.type() != CV_8UC4 || bgra.cols != grid_.tile_px() || bgra.rows != grid_.tile_px()) {
      throw InputError(TilePath(tile), "a tile must be an 8-bit BGRA image of " +
                                           std::to_string(grid_.tile_px()) + " px square");
    }
    EnsureLevelDir(tile.level);
  }
  GeoTiffWriteOptions write_options;
  write_options.deflate = options_.deflate;
  write_options.deflate_level = options_.deflate_level;
  write_options.tiled = true;
  // Tile i is written by the thread that takes it from `next`; ok[i] says it was.
  std::atomic<size_t> next{0};
  std::vector<char> ok(tiles.size(), 0);
  std::exception_ptr first_error;
  std::mutex error_mutex;
  auto work = [&] {
    for (size_t i = next++; i < tiles.size(); i = next++) {
      try {
        WriteGeoTiff(TilePath(tiles[i].first), tiles[i].second, grid_.TileRaster(tiles[i].first, epsg_),
                     write_options);
        ok[i] = 1;
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!first_error) first_error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> helpers;
  const size_t extra = std::min<size_t>(std::max(threads, 1) - 1, tiles.size() > 1 ? tiles.size() - 1 : 0);
  for (size_t t = 0; t < extra; ++t) helpers.emplace_back(work);
  work();
  for (std::thread& t : helpers) t.join();
  for (size_t i = 0; i < tiles.size(); ++i) {
    if (!ok[i]) continue;
    VLOG(2) << "wrote tile " << tiles[i].first.ToString();
    if (tiles_.insert(tiles[i].first).second) vrt_dirty_ = true;
  }
  if (first_error) std::rethrow_exception(first_error);
}

int TileWriter::VrtLevel() const {
  if (options_.vrt_level >= 0) return options_.vrt_level;
  return tiles_.empty() ? -1 : tiles_.begin()->level;  // sorted by level first
}

// The VRT is written here rather than by GDALBuildVRT: all tiles of a level share one grid,
// so every source rectangle follows from the tile's (col, row), and no tile is opened.
// GDALBuildVRT opens each tile, which on a 3 km x 3 km survey (14 000 tiles) took 14 s and
// ~290 MB per rewrite (docs/benchmarks.md, "Survey memory"). The sources are what
// GDALBuildVRT writes for RGBA tiles: ComplexSource with UseMaskBand, so a tile's colour under
// alpha 0 reads as 0.
void TileWriter::WriteVrtFile(const std::string& path, int level) const {
  std::vector<TileId> level_tiles;
  for (const TileId& t : tiles_) {
    if (t.level == level) level_tiles.push_back(t);
  }
  if (level_tiles.empty()) throw InputError(path, "no tile at level " + std::to_string(level));
  int col_min = level_tiles.front().col, col_max = col_min;
  int row_min = level_tiles.front().row, row_max = row_min;
  for (const TileId& t : level_tiles) {
    col_min = std::min(col_min, t.col);
    col_max = std::max(col_max, t.col);
    row_min = std::min(row_min, t.row);
    row_max = std::max(row_max, t.row);
  }
  const int px = grid_.tile_px();
  // The top-left tile's raster gives the VRT's origin exactly as the tiles' geotransforms.
  const RasterGrid top_left = grid_.TileRaster(TileId{level, col_min, row_max}, epsg_);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw InputError(path, "cannot create the file");
  char line[512];
  std::snprintf(line, sizeof(line), "<VRTDataset rasterXSize=\"%d\" rasterYSize=\"%d\">\n",
                (col_max - col_min + 1) * px, (row_max - row_min + 1) * px);
  out << line << "  <SRS dataAxisToSRSAxisMapping=\"1,2\">" << srs_wkt_ << "</SRS>\n";
  std::snprintf(line, sizeof(line), "  <GeoTransform>%.17g, %.17g, 0, %.17g, 0, %.17g</GeoTransform>\n",
                top_left.x_min_m, top_left.gsd_m, top_left.y_max_m, -top_left.gsd_m);
  out << line;
  static const char* const kColour[] = {"Red", "Green", "Blue", "Alpha"};
  const std::string level_dir = "tiles/L" + std::to_string(level) + "/";
  for (int band = 1; band <= 4; ++band) {
    out << "  <VRTRasterBand dataType=\"Byte\" band=\"" << band << "\">\n    <ColorInterp>"
        << kColour[band - 1] << "</ColorInterp>\n";
    for (const TileId& t : level_tiles) {
      std::snprintf(line, sizeof(line),
                    "    <ComplexSource>\n"
                    "      <SourceFilename relativeToVRT=\"1\">%s%d_%d.tif</SourceFilename>\n"
                    "      <SourceBand>%d</SourceBand>\n"
                    "      <SourceProperties RasterXSize=\"%d\" RasterYSize=\"%d\" DataType=\"Byte\" "
                    "BlockXSize=\"%d\" BlockYSize=\"%d\" />\n"
                    "      <SrcRect xOff=\"0\" yOff=\"0\" xSize=\"%d\" ySize=\"%d\" />\n"
                    "      <DstRect xOff=\"%d\" yOff=\"%d\" xSize=\"%d\" ySize=\"%d\" />\n"
                    "      <UseMaskBand>true</UseMaskBand>\n"
                    "    </ComplexSource>\n",
                    level_dir.c_str(), t.col, t.row, band, px, px, kGeoTiffBlockPx, kGeoTiffBlockPx, px, px,
                    (t.col - col_min) * px, (row_max - t.row) * px, px, px);
      out << line;
    }
    out << "  </VRTRasterBand>\n";
  }
  out << "</VRTDataset>\n";
  out.close();
  if (!out) throw InputError(path, "cannot write the VRT (disk full?)");
}

bool TileWriter::UpdateVrt() {
  if (!vrt_dirty_) return false;
  const int level = VrtLevel();
  if (level < 0) return false;
  const std::string vrt = VrtPath();
  const std::string tmp = vrt + ".tmp";
  try {
    WriteVrtFile(tmp, level);
  } catch (const InputError& e) {
    std::remove(tmp.c_str());
    throw InputError(vrt, std::string("cannot write it: ") + e.what());
  }
  if (std::rename(tmp.c_str(), vrt.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(vrt, "cannot rename the finished VRT into place");
  }
  vrt_dirty_ = false;
  VLOG(1) << "mosaic.vrt over level " << level;
  return true;
}

}  // namespace orthofuse
