// Samples per second of a simulated acquisition through the full protocol stack (session,
// journal, APT over FTDI and SCPI over USBTMC on the in-process bus, on the virtual clock), the
// rig time the session reports for it, and the ratio against the goal of 100,000 samples per
// minute of wall time. Baseline measured in the same run: the same moves and readings driven
// straight through the device interfaces (no session, journal, fault policy or calibration), so
// the ratio shows what the session costs on top of the protocol stack, whatever the machine's load.
//
//   bench_acquire [SAMPLES] [PLAN_SPEC]     (defaults: 20000, random:SAMPLES)
#include <unistd.h>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <string>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/plan.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  using namespace gonio;
  try {
    const long samples = argc > 1 ? std::atol(argv[1]) : 20000;
    if (samples <= 0) {
      std::fprintf(stderr, "usage: bench_acquire [SAMPLES] [PLAN_SPEC]\n");
      return 2;
    }
    const std::string spec = argc > 2 ? argv[2] : "random:" + std::to_string(samples);
    const Plan plan = make_plan(spec, 1);
    const Rig rig = default_sim_rig();
    SimulationConfig sim;
    sim.material = load_sim_material("plastic");
    sim.seed = 1;
    const fs::path dir =
        fs::temp_directory_path() / ("gonio_bench_acquire_" + std::to_string(::getpid()));
    fs::remove_all(dir);

    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    RigDevices dev = make_simulated_rig(rig, sim);
    SessionOptions opts;
    opts.dir = dir;
    opts.device_uri = "sim";
    opts.sync.every_records = 200;
    opts.sync.interval = std::chrono::milliseconds(500);
    const SessionResult r = run_session(plan, rig, dev, opts);
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    if (r.outcome != SessionOutcome::Complete) {
      std::fprintf(stderr, "bench_acquire: session did not complete: %s\n", r.message.c_str());
      return 1;
    }
    const auto t1 = std::chrono::steady_clock::now();
    const SampleSet packed = pack_session(dir);
    const double pack_wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();

    // Baseline: the devices alone, over the same targets (at most 20,000 of them).
    const auto b0 = std::chrono::steady_clock::now();
    std::size_t baseline_samples = 0;
    {
      RigDevices raw = make_simulated_rig(rig, sim);
      for (int i = 0; i < kAxisCount; ++i) {
        auto& st = *raw.stages[static_cast<std::size_t>(i)];
        st.enable(true);
        const AxisConfig& cfg = rig.axes[static_cast<std::size_t>(i)];
        st.set_velocity(cfg.max_velocity_deg_s, cfg.acceleration_deg_s2);
        st.home(std::chrono::milliseconds(300000));
      }
      raw.meter->set_wavelength(0, 532);
      raw.meter->set_auto_range(0, false);
      raw.meter->set_range(0, 1e-7);
      AxisAngles from{};
      double sink = 0;
      for (const auto& p : plan.points) {
        if (baseline_samples >= 20000) break;
        const Solution sol = solve_near(rig, p, from);
        if (!sol.angles) continue;
        from = *sol.angles;
        // All axes at once, as the session moves them.
        for (int i = 0; i < kAxisCount; ++i) {
          const Axis a = static_cast<Axis>(i);
          raw.stages[static_cast<std::size_t>(i)]->start_move_absolute(
              (*sol.angles)[a] + rig.axes[static_cast<std::size_t>(i)].home_offset_deg);
        }
        for (int i = 0; i < kAxisCount; ++i)
          raw.stages[static_cast<std::size_t>(i)]->wait_move(std::chrono::milliseconds(120000));
        try {
          sink += raw.meter->read_power(0);
        } catch (const DeviceError&) {
          // over range on the fixed range: still a full exchange with the meter
        }
        ++baseline_samples;
      }
      if (sink == 12345.0) std::printf(" ");
    }
    const double baseline_wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - b0).count();
    const double baseline_rate = static_cast<double>(baseline_samples) / baseline_wall;

    const double n = static_cast<double>(r.summary.measured);
    const double rate = n / wall;
    const double goal = 100000.0 / 60.0;
    std::printf("simulated acquisition, plan %s, default simulated rig, full protocol stack\n",
                spec.c_str());
    std::printf("  samples measured        %zu (%zu unreachable)\n", r.summary.measured,
                r.summary.unreachable);
    std::printf("  wall time               %.2f s (%.1f us per sample), CPU %.2f s\n", wall,
                1e6 * wall / n, cpu);
    std::printf("  samples per second      %.0f\n", rate);
    std::printf("  goal                    %.0f samples/s (100,000 per minute)\n", goal);
    std::printf("  ratio to goal           %.2fx %s\n", rate / goal,
                rate >= goal ? "(met)" : "(NOT met)");
    std::printf("  100,000 samples would take %.1f s of wall time\n", 100000.0 / rate);
    std::printf("  rig time reported       %.0f s = %.2f h (%.3f s per sample)\n",
                r.summary.rig_seconds, r.summary.rig_seconds / 3600.0, r.summary.rig_seconds / n);
    std::printf("  rig time / wall time    %.0fx\n", r.summary.rig_seconds / wall);
    std::printf("  baseline (devices only) %zu samples, %.0f samples/s\n", baseline_samples,
                baseline_rate);
    std::printf("  session / baseline      %.2fx the baseline's rate (session overhead %.0f%%)\n",
                rate / baseline_rate, 100.0 * (baseline_rate / rate - 1.0));
    std::printf("  pack                    %zu samples in %.2f s\n", packed.size(), pack_wall);
    double load[3] = {0, 0, 0};
    if (::getloadavg(load, 3) == 3)
      std::printf("  load average            %.2f %.2f %.2f (wall figures are disturbed above 1)\n",
                  load[0], load[1], load[2]);
    fs::remove_all(dir);
    return 0;
  } catch (const gonio::Error& e) {
    std::fprintf(stderr, "bench_acquire: %s\n", e.what());
    return 1;
  }
}
