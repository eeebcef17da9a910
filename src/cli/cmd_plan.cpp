// Sub-commands of this group; not registered yet.
#include "commands.hpp"

namespace gonio::cli {

void register_plan_command(CLI::App& /*app*/) {}

}  // namespace gonio::cli
