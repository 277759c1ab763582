#pragma once
/// @file
/// The error every map loading step throws: its message names the file and field at fault.

#include <stdexcept>
#include <string>

namespace satloc::maps {

/// A bad map bundle or image. what() names the file and, where there is one, the field.
class MapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace satloc::maps
