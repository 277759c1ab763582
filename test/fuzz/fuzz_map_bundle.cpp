// libFuzzer harness: satloc::maps::loadMapBundle (map.yaml through yaml-cpp, the images
// through GDAL with the side limit) on a bundle written from each input (fuzz_inputs.h).
#include <unistd.h>

#include <filesystem>

#include "fuzz_inputs.h"
#include "satloc/maps/map_bundle.h"
#include "satloc/maps/map_error.h"

namespace fs = std::filesystem;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // One folder per process (libFuzzer's -fork/-jobs run several), in TMPDIR (tools/fuzz.sh
  // points it into build/fuzz/).
  static const fs::path dir = [] {
    const char* tmp = getenv("TMPDIR");
    fs::path d = fs::path(tmp ? tmp : "/tmp") / ("satloc_fuzz_map_bundle." + std::to_string(getpid()));
    fs::create_directories(d);
    return d;
  }();
  satloc::fuzz::writeBundleFiles(dir, data, size);
  satloc::maps::MapBundleOptions options;
  options.max_image_side = satloc::fuzz::kMapBundleMaxSide;
  try {
    const satloc::maps::MapBundle bundle = satloc::maps::loadMapBundle(dir.string(), options);
    (void)bundle;
  } catch (const satloc::maps::MapError&) {
    // the documented answer to a bad bundle
  }
  return 0;
}
