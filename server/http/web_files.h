// The live web page's files (server/http/web/), embedded into crushd at build time by
// cmake/EmbedFiles.cmake, so that the binary serves its page without an installed path.
#pragma once

#include <span>
#include <string_view>

namespace crush::http {

struct EmbeddedFile {
  std::string_view path;   // relative to server/http/web/, e.g. "app.js"
  std::string_view bytes;  // the file as it is in the repository
};

// Every file of the page (generated: web_files.cpp in the build tree).
std::span<const EmbeddedFile> web_files();

}  // namespace crush::http
