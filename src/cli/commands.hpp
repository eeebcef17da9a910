// Registration of the gonio sub-commands; each group lives in its own cmd_*.cpp file.
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "gonio/store/io.hpp"

namespace gonio::cli {

// Option checks that CLI11's own leave open: NaN passes its number ranges (and their messages
// print the largest double in full), and "-5" parses as a huge unsigned value.
// A finite decimal number in [lo, hi]; `what` completes "must be ...".
inline CLI::Validator finite_in(double lo, double hi, const std::string& what) {
  return CLI::Validator(
      [lo, hi, what](std::string& s) -> std::string {
        double v = 0;
        std::size_t used = 0;
        try {
          v = std::stod(s, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != s.size() || !std::isfinite(v) || v < lo || v > hi)
          return "must be " + what + ", got '" + s + "'";
        return {};
      },
      "NUMBER");
}
// A whole number written with digits only (no sign).
inline CLI::Validator whole_number() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos)
          return "must be a whole number >= 0, got '" + s + "'";
        return {};
      },
      "UINT");
}

// Prints what a reader changed or left out of a file ("gonio: note: ..."), one line each.
inline void print_read_notes(const std::vector<std::string>& notes) {
  for (const auto& n : notes) std::cerr << "gonio: note: " << n << "\n";
}
// The samples of a file, with the reader's notes printed.
inline SampleSet read_samples_noting(const std::filesystem::path& path) {
  std::vector<std::string> notes;
  SampleSet samples = store::read_samples(path, &notes);
  print_read_notes(notes);
  return samples;
}

void register_synth(CLI::App& app);                 // cmd_synth.cpp: synth
void register_fit(CLI::App& app);                   // cmd_fit.cpp: fit
void register_device_commands(CLI::App& app);       // cmd_devices.cpp: devices, stage
void register_sensor_command(CLI::App& app);        // cmd_sensor.cpp: sensor
void register_plan_command(CLI::App& app);          // cmd_plan.cpp: plan
void register_acquisition_commands(CLI::App& app);  // cmd_acquire.cpp: acquire, pack
void register_store_commands(CLI::App& app);        // cmd_store.cpp: info, convert
void register_output_commands(CLI::App& app);       // cmd_output.cpp: export, render, plot, report
void register_demo(CLI::App& app);                  // cmd_demo.cpp: demo

}  // namespace gonio::cli
