#include "app/report/session_server.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/report/report_page.h"
#include "blender/session_products.h"
#include "core/base/input_error.h"
// Last: httplib pulls in <resolv.h>, whose _res macro breaks Eigen headers included after it.
#include <httplib.h>

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

int64_t MtimeNs(const fs::path& p) {
  std::error_code ec;
  const auto t = fs::last_write_time(p, ec);
  if (ec) return 0;
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

// The session folder a request path prefix names ("" = the root); false for ".." tricks.
bool SessionDir(const std::string& root, const std::string& prefix, std::string* dir) {
  if (prefix.find("..") != std::string::npos) return false;
  *dir = root + prefix;
  std::error_code ec;
  return fs::is_directory(*dir, ec);
}

std::string TransparentTile() {
  std::vector<uint8_t> png;
  cv::imencode(".png", cv::Mat(256, 256, CV_8UC4, cv::Scalar(0, 0, 0, 0)), png);
  return std::string(png.begin(), png.end());
}

// A page linking every sub-folder that holds a session page.
std::string SessionList(const std::string& root) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root, ec)) {
    if (e.is_directory() && (fs::exists(e.path() / "index.html") || fs::exists(e.path() / "report.html"))) {
      names.push_back(e.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  std::string html = "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>orthofuse sessions</title></head><body>"
                     "<h1>orthofuse sessions</h1><ul>";
  for (const std::string& n : names) {
    const std::string e = HtmlEscape(n);
    html += "<li>" + e + ": <a href=\"" + e + "/index.html\">map</a> · <a href=\"" + e + "/report.html\">report</a></li>";
  }
  return html + (names.empty() ? "<li>no session here</li>" : "") + "</ul></body></html>";
}

}  // namespace

TilesVersion ScanTilesVersion(const std::string& session_dir) {
  TilesVersion v;
  std::error_code ec;
  if (fs::exists(session_dir + "/mosaic.vrt", ec)) v.version_ns = MtimeNs(session_dir + "/mosaic.vrt");
  for (const char* sub : {"/tiles", "/xyz"}) {
    for (auto it = fs::recursive_directory_iterator(session_dir + sub, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec)) {
      if (!it->is_regular_file(ec)) continue;
      const std::string ext = it->path().extension().string();
      if (ext != ".tif" && ext != ".png" && ext != ".webp") continue;
      ++v.files;
      v.version_ns = std::max(v.version_ns, MtimeNs(it->path()));
    }
    ec.clear();
  }
  return v;
}

bool SessionServerOptions::Check(std::string* reason) const {
  auto fail = [reason](const char* why) {
    if (reason) *reason = why;
    return false;
  };
  if (root.empty()) return fail("root must name a folder");
  if (bind.empty()) return fail("bind must be an address, e.g. 127.0.0.1");
  if (port < 0 || port > 65535) return fail("port must be in [0, 65535]");
  return true;
}

struct SessionServer::Impl {
  httplib::Server server;
  std::string transparent = TransparentTile();
};

SessionServer::SessionServer(const SessionServerOptions& options) : options_(options), impl_(std::make_unique<Impl>()) {}

SessionServer::~SessionServer() { Stop(); }

int SessionServer::Start() {
  std::string reason;
  if (!options_.Check(&reason)) throw InputError(options_.root, "serve: " + reason);
  std::error_code ec;
  if (!fs::is_directory(options_.root, ec)) throw InputError(options_.root, "not a folder");
  const std::string root = fs::absolute(options_.root).lexically_normal().string();
  httplib::Server& s = impl_->server;
  s.set_file_extension_and_mimetype_mapping("geojson", "application/geo+json");
  s.set_mount_point("/", root, {{"Cache-Control", "no-cache"}});
  s.Get(R"((.*)/tiles-version)", [root](const httplib::Request& req, httplib::Response& res) {
    std::string dir;
    if (!SessionDir(root, req.matches[1], &dir)) {
      res.status = 404;
      return;
    }
    const TilesVersion v = ScanTilesVersion(dir);
    res.set_header("Cache-Control", "no-store");
    res.set_content(nlohmann::json({{"version", v.version_ns}, {"tiles", v.files}}).dump(), "application/json");
  });
  // Static files are tried first (mount point); this answers tiles that are not on disk.
  const bool render = options_.render_missing_tiles;
  Impl* impl = impl_.get();
  s.Get(R"((.*)/xyz/(\d+)/(\d+)/(\d+)\.png)", [root, render, impl](const httplib::Request& req, httplib::Response& res) {
    std::string dir;
    if (!render || !SessionDir(root, req.matches[1], &dir) || !fs::exists(dir + "/mosaic.vrt")) {
      res.status = 404;
      return;
    }
    try {
      const std::string png = RenderWebTilePng(dir, std::stoi(req.matches[2]), std::stoi(req.matches[3]), std::stoi(req.matches[4]));
      res.set_header("Cache-Control", "no-cache");
      res.set_content(png.empty() ? impl->transparent : png, "image/png");
    } catch (const std::exception& e) {
      LOG(WARNING) << "serve: " << req.path << ": " << e.what();
      res.status = 404;
    }
  });
  s.Get("/", [root](const httplib::Request&, httplib::Response& res) { res.set_content(SessionList(root), "text/html"); });
  port_ = options_.port == 0 ? s.bind_to_any_port(options_.bind) : (s.bind_to_port(options_.bind, options_.port) ? options_.port : -1);
  if (port_ <= 0) throw InputError(options_.root, "serve: cannot listen on " + options_.bind + ":" + std::to_string(options_.port));
  thread_ = std::thread([this] { impl_->server.listen_after_bind(); });
  // httplib's stop() before listen_after_bind has begun would be lost: wait until it runs.
  for (int i = 0; i < 2000 && !impl_->server.is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  LOG(INFO) << "serving " << root << " on http://" << options_.bind << ":" << port_ << "/";
  return port_;
}

void SessionServer::Stop() {
  if (!thread_.joinable()) return;
  impl_->server.stop();
  thread_.join();
}

}  // namespace orthofuse
