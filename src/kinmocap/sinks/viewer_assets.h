// File: viewer_assets.h
// -----------------------------------------------------------------------------
// The browser viewer's files (web/viewer: index.html and viewer.js, three.js
// bundled by esbuild at build time from web/package-lock.json), embedded in
// the library so that `kinmocap view` needs nothing beside the binary. The
// definitions are generated at build time (web/tools/embed.mjs); a build
// without Node.js and web/node_modules (CMake option KINMOCAP_VIEWER=OFF, or
// AUTO without them) embeds one page that says how to build the viewer.
#pragma once

#include <cstddef>
#include <span>
#include <string_view>

namespace kinmocap {

struct ViewerAsset {
  std::string_view path;          // URL path, e.g. "/" or "/viewer.js"
  std::string_view content_type;  // e.g. "text/javascript; charset=utf-8"
  std::string_view bytes;
};

std::span<const ViewerAsset> ViewerAssets();
// False in a build without the viewer (the single placeholder page).
bool ViewerAssetsBuilt();

}  // namespace kinmocap
