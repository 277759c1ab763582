// libFuzzer harness: satloc::fromPointCloud2, the PointCloud2 -> points conversion of
// topview_builder and cloud_mapper, on a cloud decoded from each input (fuzz_inputs.h).
#include <stdexcept>

#include "fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const sensor_msgs::PointCloud2 msg = satloc::fuzz::cloudFromBytes(data, size);
  try {
    volatile double sum = satloc::fuzz::convertCloud(msg);
    (void)sum;
  } catch (const std::runtime_error&) {
    // the documented answer to a malformed cloud
  }
  return 0;
}
