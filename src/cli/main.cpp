// Entry point of the gonio command-line tool: parses the sub-command and maps failures to exit
// codes (0 success, 1 a failure the user can act on, 2 bad usage).
#include <CLI/CLI.hpp>
#include <exception>
#include <filesystem>
#include <iostream>
#include <new>
#include <string>

#include "commands.hpp"
#include "gonio/core/error.hpp"
#include "option_flags.hpp"

using namespace gonio::store;

int main(int argc, char** argv) {
  CLI::App app{"gonio: measure, store, fit and export BRDFs", "gonio"};
  app.set_version_flag("--version", std::string("gonio ") + GONIO_VERSION);
  app.require_subcommand(1);
  app.fallthrough(false);

  using namespace gonio::cli;
  register_synth(app);
  register_fit(app);
  register_device_commands(app);
  register_sensor_command(app);
  register_plan_command(app);
  register_acquisition_commands(app);
  register_store_commands(app);
  register_output_commands(app);
  register_demo(app);

  // A first word that names no sub-command is reported as such (CLI11 would only say that one is
  // required).
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands({})) known = known || sub->check_name(argv[1]);
    if (!known) {
      std::cerr << "gonio: unknown command '" << argv[1] << "' (gonio --help lists them)\n";
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const gonio::InvalidOption& e) {
    std::cerr << "gonio: " << flag_for_field(e.field()) << " " << e.detail() << "\n";
    return 2;
  } catch (const gonio::UsageError& e) {
    std::cerr << "gonio: " << e.what() << "\n";
    return 2;
  } catch (const gonio::Error& e) {
    std::cerr << "gonio: " << e.what() << "\n";
    return 1;
  } catch (const std::filesystem::filesystem_error& e) {
    std::cerr << "gonio: " << e.what() << "\n";  // names the path and the system's reason
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "gonio: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "gonio: internal error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
