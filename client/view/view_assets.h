// The live view's page and its assets (index.html, view.js, three.js), embedded in sphctl at
// build time by embed_assets.cmake from client/view/assets/ and third_party/three/.
#pragma once

#include <cstddef>
#include <vector>

namespace sph::view {

struct Asset {
  const char* url;   // "/", "/view.js", "/three/three.module.min.js", ...
  const char* mime;  // Content-Type
  const unsigned char* data;
  size_t size;  // bytes
};

// Every asset, in a fixed order.
const std::vector<Asset>& assets();

}  // namespace sph::view
