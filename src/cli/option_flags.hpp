// The one place where the libraries' option names meet the command line's flags: an
// InvalidOption from a library names its field ("max_theta"); the CLI reports it under the flag
// that sets that field ("--max-theta") and exits 2.
#pragma once

#include <string>
#include <string_view>

namespace gonio::cli {

// The flag that sets a library's options field. A field is named in snake case and its flag is
// the same words in kebab case, except where kFlagExceptions (option_flags.cpp) says otherwise;
// a field that is no single word (a positional argument such as "plan SPEC 'grid:5'") is
// returned unchanged.
std::string flag_for_field(std::string_view field);

}  // namespace gonio::cli
