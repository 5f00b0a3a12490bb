#include "app/report/browser_check.h"

#include <array>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>

namespace orthofuse::testing {

std::string RunChromium(const std::string& url, const std::string& mode, const std::string& work, std::string* console,
                        int window_height_px) {
  const std::string err = work + "/chromium.err";
  const std::string cmd = "timeout 90 " + std::string(kChromium) +
                          " --headless=new --no-sandbox --disable-gpu --no-first-run --hide-scrollbars"
                          " --user-data-dir=" + work + "/chromium-profile --enable-logging=stderr --v=0"
                          " --virtual-time-budget=8000 --window-size=1280," + std::to_string(window_height_px) + " " + mode +
                          " '" + url + "' 2>" + err;
  std::string out;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    std::array<char, 4096> buf;
    size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
    pclose(p);
  }
  std::ifstream in(err);
  std::ostringstream s;
  s << in.rdbuf();
  *console = s.str();
  return out;
}

std::string BodyAttribute(const std::string& dom, const std::string& name) {
  const std::regex re("<body[^>]*\\s" + name + "=\"([^\"]*)\"");
  std::smatch m;
  return std::regex_search(dom, m, re) ? m[1].str() : "";
}

std::vector<std::string> ConsoleErrors(const std::string& console) {
  std::vector<std::string> errors;
  std::istringstream in(console);
  std::string line;
  while (std::getline(in, line)) {
    if (line.find("Uncaught") != std::string::npos || line.find("ERROR:CONSOLE") != std::string::npos) errors.push_back(line);
  }
  return errors;
}

}  // namespace orthofuse::testing
