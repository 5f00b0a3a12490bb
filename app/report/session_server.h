#pragma once

// `orthofuse serve`: a small HTTP server (cpp-httplib) for a session folder, or a folder of
// sessions, for browsers that refuse file:// tiles, and for watching the map grow during live.
// Serves the folder's files as they are; besides:
//   GET [/<session>]/tiles-version   {"version": <newest mtime of mosaic.vrt and tiles/, ns>,
//                                    "tiles": <tile files>} — the viewer polls it and reloads
//                                    its tiles when the version changes;
//   GET [/<session>]/xyz/{z}/{x}/{y}.png  the file when `export --xyz-...` wrote it, else the
//                                    web tile rendered from mosaic.vrt on demand (a transparent
//                                    tile where the mosaic has no pixel);
//   GET /                            for a folder of sessions: a page linking each one.
// Listens on 127.0.0.1 unless told otherwise. Requests are answered on httplib's worker
// threads (each tile render opens its own GDAL datasets); Start/Stop from one thread.
//
//   SessionServer server({"/tmp/session", "127.0.0.1", 0});
//   int port = server.Start();   // 0: any free port
//   ...
//   server.Stop();

#include <cstdint>
#include <memory>
#include <string>
#include <thread>

namespace orthofuse {

struct SessionServerOptions {
  std::string root;                // session folder or folder of sessions
  std::string bind = "127.0.0.1";  // address to listen on (loopback by default)
  int port = 8000;                 // TCP port, [0, 65535]; 0 = any free port
  bool render_missing_tiles = true;  // render xyz tiles absent on disk from mosaic.vrt
  // Returns false and says why (starting with the field name) when a value is invalid.
  bool Check(std::string* reason) const;
};

// The newest modification time (ns since the epoch) of mosaic.vrt and of the files under
// tiles/ and xyz/ of `session_dir`, and the number of those files; 0, 0 when there are none.
struct TilesVersion {
  int64_t version_ns = 0;
  int64_t files = 0;
};
TilesVersion ScanTilesVersion(const std::string& session_dir);

class SessionServer {
 public:
  explicit SessionServer(const SessionServerOptions& options);
  ~SessionServer();  // stops the server
  SessionServer(const SessionServer&) = delete;
  SessionServer& operator=(const SessionServer&) = delete;

  // Binds and starts answering on a thread of its own; returns the port. Throws InputError
  // naming the root when it is not a folder or the address cannot be bound.
  int Start();
  // Stops listening and joins the thread (idempotent); returns within about a second.
  void Stop();
  int port() const { return port_; }

 private:
  struct Impl;
  SessionServerOptions options_;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  int port_ = 0;
};

}  // namespace orthofuse
