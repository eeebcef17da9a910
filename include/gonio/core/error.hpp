// Error types shared by every layer: a user-facing message that names the file or device.
#pragma once

#include <stdexcept>
#include <string>

namespace gonio {

// A failure the user can act on (bad input, a device fault). The CLI prints what() and exits 1.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Bad command-line usage. The CLI prints what() and exits 2.
class UsageError : public Error {
 public:
  using Error::Error;
};

}  // namespace gonio
