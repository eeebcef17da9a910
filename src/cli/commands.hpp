// Registration of the gonio sub-commands; each group lives in its own cmd_*.cpp file.
#pragma once

#include <CLI/CLI.hpp>

namespace gonio::cli {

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
