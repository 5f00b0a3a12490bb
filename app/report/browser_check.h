#pragma once

// Test support (internal to the report's tests): headless Chromium on a page, and what the
// page's scripts left on <body> (report.html and index.html set data-* attributes there).

#include <string>
#include <vector>

namespace orthofuse::testing {

// Debian's chromium; tests skip with a message when it is absent.
inline constexpr const char* kChromium = "/usr/bin/chromium";

// Runs headless Chromium on `url` with `mode` ("--dump-dom", "--screenshot=PATH"), at most 90 s
// (timeout(1)), a fresh profile under `work`, 1280 × 900; returns stdout (the DOM after load
// with --dump-dom) and puts stderr (the console log) into *console.
std::string RunChromium(const std::string& url, const std::string& mode, const std::string& work, std::string* console,
                        int window_height_px = 900);

// The value of attribute `name` on the <body> of a dumped DOM, "" when absent.
std::string BodyAttribute(const std::string& dom, const std::string& name);

// Console lines of `console` reporting a script error ("Uncaught ...", ERROR:CONSOLE).
std::vector<std::string> ConsoleErrors(const std::string& console);

}  // namespace orthofuse::testing
