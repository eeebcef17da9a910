// Error types shared by every layer. Libraries speak their own words: an Error names the file or
// device and what is wrong; an InvalidOption names the options field (in the library's words,
// "max_theta") that is out of its domain. Only the command line knows flags and exit codes: it
// turns an InvalidOption's field into its flag and exits 2, any other Error into exit 1.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

namespace gonio {

// A failure the user can act on (bad input, a device fault). The CLI prints what() and exits 1.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An option or argument outside its domain, found by an options struct's validate() (or by the
// parser of a value the library defines, such as a plan SPEC). what() is "FIELD DETAIL", e.g.
// "max_theta must be in (0, 90] degrees, got 95"; the CLI prints its flag in place of FIELD.
class InvalidOption : public Error {
 public:
  InvalidOption(std::string field, std::string detail)
      : Error(field + " " + detail), field_(std::move(field)), detail_(std::move(detail)) {}
  const std::string& field() const { return field_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string field_;
  std::string detail_;
};

// Bad command-line usage. The CLI prints what() and exits 2. Thrown by src/cli only; libraries
// throw InvalidOption.
class UsageError : public Error {
 public:
  using Error::Error;
};

}  // namespace gonio
