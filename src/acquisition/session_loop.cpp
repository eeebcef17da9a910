// The acquisition loop of a session: homing and configuring the devices, the calibration (measured
// or re-applied), the moves to each plan point, the readings with their range changes on
// saturation, stop requests, resume from the journal, and the session's outcome. Faults go through
// the fault policy (fault_policy.hpp), the folder's files through session_folder.hpp.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <span>
#include <utility>

#include "fault_policy.hpp"
#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/sweep.hpp"
#include "gonio/core/error.hpp"
#include "session_folder.hpp"

namespace gonio::acquisition {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// Ends a run at a stop request before its first sample (homing, calibration); `phase` says where
// ("during calibration").
struct SetupInterrupted {
  std::string phase;
};

// A power in watts, to three significant digits ("1e-07", "0.001").
std::string watts(double w) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", w);
  return buf;
}

// Ranges the meter offers on a channel, from the calibration's darks (ascending).
std::vector<double> calibrated_ranges(const Calibration& cal, std::size_t c) {
  std::vector<double> r;
  for (const auto& d : cal.channels.at(c).darks) r.push_back(d.range_w);
  return r;
}

std::size_t nearest_index(const std::vector<double>& ranges, double w) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < ranges.size(); ++i)
    if (std::abs(std::log(ranges[i] / w)) < std::abs(std::log(ranges[best] / w))) best = i;
  return best;
}

// The range the next sample starts on: one step down when the reading used less than 5% of it.
std::size_t next_range_index(const std::vector<double>& ranges, std::size_t current,
                             double reading) {
  if (current > 0 && reading < 0.05 * ranges[current]) return current - 1;
  return current;
}

constexpr std::size_t kNone = ~std::size_t{0};

// Ranges during a sweep: the signal can rise by a large factor from one reading to the next
// (a lobe's flank), so the next reading's range is chosen for the reading extrapolated by the
// last growth, and by how much the growth itself grew from the one before (the flank of a sharp
// lobe steepens as a sweep comes onto it): up one range when that would use more than 80% of the
// range, down one when it would use less than 5% of the range below; never below `floor`.
std::size_t sweep_range_index(const std::vector<double>& ranges, std::size_t current,
                              double reading, double previous, double before, std::size_t floor) {
  auto growth_of = [](double now, double then) {
    return then > 0 && now > 0 ? std::max(1.0, now / then) : 1.0;
  };
  const double growth = growth_of(reading, previous);
  const double steepening = std::max(1.0, growth / growth_of(previous, before));
  const double predicted = reading * growth * steepening;
  if (current + 1 < ranges.size() && predicted > 0.8 * ranges[current]) return current + 1;
  if (current > floor && predicted < 0.05 * ranges[current - 1]) return current - 1;
  return std::max(current, floor);
}

// During a sweep the stage's status is asked for after every this many readings.
constexpr std::size_t kStatusEvery = 10;

// A reading taken during a sweep: its record, its integration window on the clock from the
// start of the move, and whether it was taken blind (the arm in front of the source).
struct SweepReading {
  SampleRecord record;
  drivers::Clock::Duration begin{0},
      end{0};  // the reading's integration window, from the move's start
  bool blind = false;
};

class Acquisition {
 public:
  Acquisition(const Plan& plan, const Rig& rig, RigDevices& devices, const SessionOptions& opts)
      : plan_(plan), rig_(rig), dev_(devices), opts_(opts), paths_{opts.dir} {}

  SessionResult run();

 private:
  void open_devices();
  void calibrate_or_load();
  void measure(std::size_t index, const AxisAngles& target);
  bool measure_sweep(const acquisition::Sweep& s, const std::vector<bool>& skip);
  // One axis's part of a move: the stage angle it goes to.
  struct Leg {
    Axis axis = Axis::Omega;
    double stage_deg = 0;
  };
  bool move_axes(const AxisAngles& rig_target);
  drivers::Clock::Duration run_legs(std::span<const Leg> legs);
  std::string move_description(const char* what, const Leg& leg) const;
  void stop_all_axes();
  void reopen_stage(Axis axis, drivers::MotionStage& st);
  void configure_meter(drivers::Radiometer& m);
  void remember(const SampleRecord& r);
  void start_ranges(std::size_t index);
  bool stop_requested(int level) const { return opts_.stop && opts_.stop->load() >= level; }
  std::string axis_label(Axis a) const {
    return "axis " + to_string(a) + " (stage " + rig_.axis(a).serial + ")";
  }

  Plan plan_;
  Rig rig_;
  RigDevices& dev_;
  const SessionOptions& opts_;
  SessionPaths paths_;
  std::vector<Channel> channels_;
  Calibration cal_;
  std::unique_ptr<EventLog> log_;
  std::unique_ptr<FaultPolicy> policy_;
  std::unique_ptr<GuardedMeter> meter_;
  std::unique_ptr<JournalWriter> writer_;
  FaultCounters counters_;
  std::array<double, kAxisCount> stage_target_{};  // last commanded stage angle
  std::array<bool, kAxisCount> stage_known_{};     // a command or home has set it
  std::array<drivers::StageStatus, kAxisCount> stage_status_{};
  std::vector<std::size_t> range_index_;  // per channel
  std::vector<double> meter_range_;       // last range set on the meter
  // The range and reading of every recorded sample (plan index * channels + channel) and the
  // previous reachable plan point of each: the range a sample starts on is a function of the
  // previous point's record, so it is the same whether that point was measured just before, by
  // an earlier run, or again after its record was damaged.
  std::vector<double> recorded_range_, recorded_reading_;
  std::vector<char> recorded_;
  std::vector<std::size_t> previous_reachable_;
  std::size_t records_this_run_ = 0;
  std::array<std::string, kAxisCount> axis_labels_;  // "axis omega (stage 55000001)"
  std::vector<acquisition::Sweep> sweeps_;           // a sweep plan's sweeps, else empty
};

void Acquisition::open_devices() {
  for (int i = 0; i < kAxisCount; ++i)
    axis_labels_[static_cast<std::size_t>(i)] = axis_label(static_cast<Axis>(i));
  for (int i = 0; i < kAxisCount; ++i) {
    const Axis axis = static_cast<Axis>(i);
    drivers::MotionStage* st = dev_.stages[static_cast<std::size_t>(i)].get();
    if (!st) continue;
    if (stop_requested(1)) throw SetupInterrupted{"while homing the axes"};
    const AxisConfig& cfg = rig_.axis(axis);
    const std::string label = axis_label(axis);
    auto reopen = [this, st, axis] { reopen_stage(axis, *st); };
    policy_->run(
        label, "enable", [&] { st->enable(true); }, reopen);
    policy_->run(
        label, "set velocity",
        [&] { st->set_velocity(cfg.max_velocity_deg_s, cfg.acceleration_deg_s2); }, reopen);
    policy_->run(
        label, "home", [&] { st->home(opts_.home_timeout); }, reopen);
    stage_status_[static_cast<std::size_t>(i)] = policy_->run(
        label, "status", [&] { return st->status(); }, reopen);
    stage_target_[static_cast<std::size_t>(i)] = 0;
    stage_known_[static_cast<std::size_t>(i)] = true;
  }
  log_->write("devices", "all axes homed");
  const int channels = static_cast<int>(channels_.size());
  if (meter_->channel_count() < channels)
    throw SessionStop{"radiometer " + meter_->serial() + " has " +
                      std::to_string(meter_->channel_count()) + " channels; the rig needs " +
                      std::to_string(channels)};
  for (int c = 0; c < channels; ++c) {
    const auto& ch = channels_[static_cast<std::size_t>(c)];
    if (ch.wavelength_nm) meter_->set_wavelength(c, *ch.wavelength_nm);
    meter_->set_averaging(c, std::max(1, rig_.radiometer.averaging));
  }
  meter_->after_reopen = [this](drivers::Radiometer& m) { configure_meter(m); };
}

void Acquisition::calibrate_or_load() {
  if (fs::exists(paths_.calibration())) {
    cal_ = read_calibration(paths_.calibration());
    if (cal_.channels.size() != channels_.size())
      throw Error(paths_.calibration().string() + ": calibration has " +
                  std::to_string(cal_.channels.size()) + " channels, the session " +
                  std::to_string(channels_.size()));
    log_->write("calibration", "calibration re-applied from " + paths_.calibration().string());
    return;
  }
  if (!dev_.fixture)
    throw SessionStop{"no calibration fixture for this device and no calibration in the session"};
  CalibrationOptions co = opts_.calibration;
  if (!co.shot_w && dev_.shot_noise_w) co.shot_w = dev_.shot_noise_w;
  if (!(co.solid_angle_sr > 0))
    co.solid_angle_sr =
        aperture_solid_angle(rig_.detector.aperture_radius_mm, rig_.detector.distance_mm);
  std::uint64_t count = 0;
  meter_->before_reading = [&] {
    if (dev_.before_reading) dev_.before_reading(kCalibrationSample, count);
    ++count;
  };
  co.stop_requested = [this] { return stop_requested(1); };
  policy_->sample = kCalibrationSample;
  Calibration measured;
  try {
    measured = measure_calibration(*meter_, static_cast<int>(channels_.size()), *dev_.fixture, co);
  } catch (const CalibrationInterrupted&) {
    meter_->before_reading = nullptr;
    throw SetupInterrupted{"during calibration"};
  }
  meter_->before_reading = nullptr;
  write_session_file(paths_.calibration(), to_json(measured).dump(1) + "\n");
  // Use the stored form, as a resumed session will.
  cal_ = read_calibration(paths_.calibration());
  log_->write("calibration", "calibration measured (" + to_string(cal_.method) + " method, " +
                                 std::to_string(count) + " readings)");
}

// After a reconnect: the controller may have lost its settings (and, powered down, its position).
void Acquisition::reopen_stage(Axis axis, drivers::MotionStage& st) {
  const AxisConfig& cfg = rig_.axis(axis);
  st.reopen();
  st.enable(true);
  st.set_velocity(cfg.max_velocity_deg_s, cfg.acceleration_deg_s2);
  if (!st.status().homed) {
    st.home(opts_.home_timeout);
    stage_known_[static_cast<std::size_t>(axis)] = false;
  }
}

void Acquisition::configure_meter(drivers::Radiometer& m) {
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    const int mc = static_cast<int>(c);
    if (channels_[c].wavelength_nm) m.set_wavelength(mc, *channels_[c].wavelength_nm);
    m.set_averaging(mc, std::max(1, rig_.radiometer.averaging));
    m.set_auto_range(mc, false);
    if (c < meter_range_.size() && meter_range_[c] > 0) m.set_range(mc, meter_range_[c]);
  }
}

void Acquisition::remember(const SampleRecord& r) {
  if (r.index >= recorded_.size() || recorded_[r.index]) return;
  recorded_[r.index] = 1;
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    recorded_range_[r.index * channels_.size() + c] = r.range_w[c];
    recorded_reading_[r.index * channels_.size() + c] = r.reading_w[c];
  }
}

void Acquisition::start_ranges(std::size_t index) {
  const std::size_t prev = previous_reachable_[index];
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    const auto ranges = calibrated_ranges(cal_, c);
    if (prev != kNone && recorded_[prev]) {
      const std::size_t k = prev * channels_.size() + c;
      range_index_[c] =
          next_range_index(ranges, nearest_index(ranges, recorded_range_[k]), recorded_reading_[k]);
    } else {
      range_index_[c] = nearest_index(ranges, opts_.initial_range_w);
    }
  }
}

void Acquisition::stop_all_axes() {
  for (auto& st : dev_.stages) {
    if (!st) continue;
    try {
      st->stop(true);
    } catch (const std::exception&) {
      // Best effort: the session is ending anyway and the fault is already logged.
    }
  }
}

// Moves every axis that has to move, all at once: each leg is started on its stage, then each is
// waited for, so a move takes as long as its slowest axis (as on hardware, where every axis has
// its own controller). With backlash, the axes that approach from above first go past their
// targets together, so every move ends in the positive direction and the position reached does
// not depend on where the axis came from (which differs after a resume). Then waits until every
// moved axis has settled. Returns false when a stop was requested during the move.
bool Acquisition::move_axes(const AxisAngles& rig_target) {
  std::array<Leg, kAxisCount> pre{}, legs{};
  std::size_t n_pre = 0, n_legs = 0;
  // Delta first: it is usually the longest move.
  for (Axis axis : {Axis::Delta, Axis::Omega, Axis::Tau, Axis::Phi}) {
    const std::size_t i = static_cast<std::size_t>(axis);
    const AxisConfig& cfg = rig_.axis(axis);
    const double target = rig_target[axis] + cfg.home_offset_deg;
    drivers::MotionStage* st = dev_.stages[i].get();
    if (!st) {
      stage_status_[i].encoder_deg = target;
      stage_status_[i].position_deg = target;
      continue;
    }
    const double count = 1.0 / st->counts_per_degree();
    if (stage_known_[i] && std::abs(target - stage_target_[i]) < 0.5 * count) continue;
    if (cfg.backlash_deg > 0 && (!stage_known_[i] || target < stage_status_[i].encoder_deg)) {
      const double lo = cfg.min_deg + cfg.home_offset_deg;
      pre[n_pre++] = {axis, std::max(lo, target - 2.0 * cfg.backlash_deg)};
    }
    legs[n_legs++] = {axis, target};
  }
  if (n_legs == 0) return true;
  if (n_pre) run_legs(std::span<const Leg>(pre.data(), n_pre));
  const drivers::Clock::Duration ready = run_legs(std::span<const Leg>(legs.data(), n_legs));
  for (std::size_t k = 0; k < n_legs; ++k) {
    const Axis axis = legs[k].axis;
    const std::size_t i = static_cast<std::size_t>(axis);
    const AxisConfig& cfg = rig_.axis(axis);
    const double target = legs[k].stage_deg;
    stage_target_[i] = target;
    stage_known_[i] = true;
    const double tolerance = std::max(0.01, 2.0 * cfg.backlash_deg);
    if (std::abs(stage_status_[i].encoder_deg - target) > tolerance) {
      ++counters_.faults;
      const std::string& label = axis_labels_[i];
      const std::string msg = label + ": stalled at " +
                              std::to_string(stage_status_[i].encoder_deg - cfg.home_offset_deg) +
                              " deg short of " + std::to_string(rig_target[axis]) + " deg";
      log_->write("fault", msg,
                  {{"device", label}, {"kind", "stall"}, {"sample", policy_->sample}});
      throw SessionStop{msg};
    }
  }
  if (stop_requested(2)) return false;
  const drivers::Clock::Duration now = dev_.clock->now();
  if (ready > now) dev_.clock->sleep_for(ready - now);
  return true;
}

// Starts every leg, then waits for each; returns the clock time at which the last of them has
// settled (each settles settle_s after its completion was seen).
drivers::Clock::Duration Acquisition::run_legs(std::span<const Leg> legs) {
  for (const Leg& leg : legs) {
    const std::size_t i = static_cast<std::size_t>(leg.axis);
    drivers::MotionStage* st = dev_.stages[i].get();
    policy_->run(
        axis_labels_[i], [&] { return move_description("start a move to ", leg); },
        [&] { st->start_move_absolute(leg.stage_deg); },
        [this, st, axis = leg.axis] { reopen_stage(axis, *st); });
  }
  drivers::Clock::Duration ready{0};
  for (const Leg& leg : legs) {
    const std::size_t i = static_cast<std::size_t>(leg.axis);
    drivers::MotionStage* st = dev_.stages[i].get();
    const std::string& label = axis_labels_[i];
    // The first attempt waits for the move already started; a retry makes the whole move again
    // (absolute moves are idempotent).
    bool started = true;
    const drivers::StageStatus s = policy_->run(
        label, [&] { return move_description("move to ", leg); },
        [&] {
          if (std::exchange(started, false)) return st->wait_move(opts_.move_timeout);
          return st->move_absolute(leg.stage_deg, opts_.move_timeout);
        },
        [this, st, axis = leg.axis] { reopen_stage(axis, *st); });
    if (s.cw_limit || s.ccw_limit) {
      log_->write("fault", label + ": limit switch reported after a move",
                  {{"device", label}, {"kind", "limit"}, {"sample", policy_->sample}});
      ++counters_.faults;
      throw SessionStop{label + ": limit switch hit " + move_description("moving to ", leg)};
    }
    stage_status_[i] = s;
    const double settle = rig_.axis(leg.axis).settle_s;
    ready =
        std::max(ready, dev_.clock->now() + std::chrono::duration_cast<drivers::Clock::Duration>(
                                                std::chrono::duration<double>(settle)));
  }
  return ready;
}

std::string Acquisition::move_description(const char* what, const Leg& leg) const {
  std::string out = what;
  out += std::to_string(leg.stage_deg - rig_.axis(leg.axis).home_offset_deg);
  out += " deg";
  return out;
}

void Acquisition::measure(std::size_t index, const AxisAngles& target) {
  policy_->sample = index;
  if (!move_axes(target)) return;

  SampleRecord rec;
  rec.index = index;
  for (int a = 0; a < kAxisCount; ++a)
    rec.encoder[static_cast<Axis>(a)] = stage_status_[static_cast<std::size_t>(a)].encoder_deg -
                                        rig_.axes[static_cast<std::size_t>(a)].home_offset_deg;
  std::uint64_t reading = 0;
  meter_->before_reading = [&] {
    if (dev_.before_reading) dev_.before_reading(index, reading);
    ++reading;
  };
  start_ranges(index);
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    const int mc = static_cast<int>(c);
    const auto ranges = calibrated_ranges(cal_, c);
    for (;;) {
      const double want = ranges[range_index_[c]];
      if (meter_range_[c] != want) {
        meter_->set_range(mc, want);
        meter_range_[c] = want;
      }
      try {
        const double v = meter_->read_power(mc);
        rec.range_w.push_back(want);
        rec.reading_w.push_back(v);
        range_index_[c] = next_range_index(ranges, range_index_[c], v);
        break;
      } catch (const drivers::DeviceError& e) {
        if (e.kind() != drivers::DeviceError::Kind::OverRange) throw;
        ++counters_.faults;
        ++counters_.range_changes;
        if (range_index_[c] + 1 >= ranges.size()) {
          log_->write("fault", e.what(), {{"kind", "saturation"}, {"sample", index}});
          throw SessionStop{"radiometer " + meter_->serial() + " channel " +
                            std::to_string(mc + 1) + " saturates on its largest range (" +
                            watts(want) + " W)"};
        }
        ++range_index_[c];
        log_->write(
            "fault",
            std::string(e.what()) + "; range up to " + watts(ranges[range_index_[c]]) + " W",
            {{"kind", "saturation"}, {"sample", index}});
      }
    }
  }
  meter_->before_reading = nullptr;
  rec.attempts = static_cast<std::uint32_t>(reading);
  if (stop_requested(2)) return;  // abandoned: not recorded, measured again on resume
  rec.rig_time_ns = log_->rig_ns();
  writer_->append(rec);
  remember(rec);
  ++records_this_run_;
  if (opts_.after_record) opts_.after_record(records_this_run_);
}

// A sweep (plan "sweeps"): the axes go to its start and settle, the moving axis gets the sweep's
// velocity and acceleration and starts its move, and the meter reads back to back while the
// stage's status is followed after every tenth reading. Each reading's position is the commanded
// profile at the middle of its integration window, the profile's start placed by the status
// replies; the angle swept during the window is its smear. The sweep's records are written once
// it is complete (a kill or a stop during it measures the whole sweep again); a saturated reading
// measures the sweep again from a higher range. Returns false when a stop abandoned it.
bool Acquisition::measure_sweep(const acquisition::Sweep& s, const std::vector<bool>& skip) {
  policy_->sample = s.first;
  const std::size_t ax = static_cast<std::size_t>(s.axis);
  drivers::MotionStage* st = dev_.stages[ax].get();
  if (!st) throw SessionStop{"the sweep's axis " + to_string(s.axis) + " has no stage"};
  const AxisConfig& cfg = rig_.axis(s.axis);
  const std::string& label = axis_labels_[ax];
  auto reopen = [this, st, axis = s.axis] { reopen_stage(axis, *st); };
  const double target = s.to_deg + cfg.home_offset_deg;
  const double offset = cfg.home_offset_deg;
  std::vector<std::size_t> floor(channels_.size(), 0);
  for (int pass = 0;; ++pass) {
    if (!move_axes(s.start())) return false;
    policy_->run(
        label, "set the sweep's velocity",
        [&] { st->set_velocity(s.velocity_deg_s, s.acceleration_deg_s2); }, reopen);
    // The first reading one range above what the previous point's record suggests: a sweep may
    // start on a lobe the previous one ended far from (the ranges then follow the signal).
    start_ranges(s.first);
    for (std::size_t c = 0; c < channels_.size(); ++c)
      range_index_[c] =
          std::max(std::min(range_index_[c] + 1, calibrated_ranges(cal_, c).size() - 1), floor[c]);
    std::vector<SweepReading> readings;
    readings.reserve(s.readings);
    // (seconds from the move's start when the status was asked for, rig degrees)
    std::vector<std::pair<double, double>> followed;
    // The last two readings of each channel, for the range of the next.
    std::vector<double> previous(channels_.size(), 0.0), before(channels_.size(), 0.0);
    bool saturated = false;
    policy_->run(
        label, [&] { return "start a sweep to " + std::to_string(s.to_deg) + " deg"; },
        [&] { st->start_move_absolute(target); }, reopen);
    const drivers::Clock::Duration t0 = dev_.clock->now();
    const auto window =
        std::chrono::duration_cast<drivers::Clock::Duration>(std::chrono::duration<double>(
            rig_.radiometer.integration_s * std::max(1, rig_.radiometer.averaging)));
    for (std::size_t k = 0; k < s.readings && !saturated; ++k) {
      if (stop_requested(2)) break;
      const auto point = s.point_of(k);
      // A blind reading (the arm passing the source) is taken to keep the readings back to back,
      // and not recorded.
      const std::size_t index = point ? *point : s.first + std::min(k, s.points() - 1);
      SweepReading r;
      r.record.index = index;
      r.blind = !point;
      std::uint64_t count = 0;
      meter_->before_reading = [&] {
        if (dev_.before_reading) dev_.before_reading(index, count);
        ++count;
      };
      drivers::Clock::Duration first_begin{0};
      for (std::size_t c = 0; c < channels_.size() && !saturated; ++c) {
        const int mc = static_cast<int>(c);
        const auto ranges = calibrated_ranges(cal_, c);
        const double want = ranges[range_index_[c]];
        if (meter_range_[c] != want) {
          meter_->set_range(mc, want);
          meter_range_[c] = want;
        }
        const drivers::Clock::Duration asked = dev_.clock->now();
        try {
          const double v = meter_->read_power(mc);
          // The integration ends when the answer comes; it took `window` (or less, when the
          // answer came sooner than that after the question).
          const drivers::Clock::Duration answered = dev_.clock->now();
          const drivers::Clock::Duration begin = std::max(asked, answered - window);
          if (c == 0) first_begin = begin;
          r.record.range_w.push_back(want);
          r.record.reading_w.push_back(v);
          range_index_[c] =
              sweep_range_index(ranges, range_index_[c], v, previous[c], before[c], floor[c]);
          before[c] = previous[c];
          previous[c] = v;
        } catch (const drivers::DeviceError& e) {
          if (e.kind() != drivers::DeviceError::Kind::OverRange) throw;
          ++counters_.faults;
          ++counters_.range_changes;
          if (range_index_[c] + 1 >= ranges.size() || pass >= 4) {
            log_->write("fault", e.what(), {{"kind", "saturation"}, {"sample", index}});
            throw SessionStop{"radiometer " + meter_->serial() + " channel " +
                              std::to_string(mc + 1) + " saturates during a sweep on range " +
                              watts(want) + " W" +
                              (pass >= 4 ? ", measured five times" : ", its largest")};
          }
          floor[c] = range_index_[c] + 1;
          log_->write("fault",
                      std::string(e.what()) + "; the sweep is measured again from range " +
                          watts(ranges[floor[c]]) + " W",
                      {{"kind", "saturation"}, {"sample", index}});
          saturated = true;
        }
      }
      meter_->before_reading = nullptr;
      if (saturated) break;
      r.begin = first_begin - t0;
      r.end = dev_.clock->now() - t0;
      r.record.attempts = static_cast<std::uint32_t>(count);
      // Follow the stage through its status, every kStatusEvery readings (each status costs the
      // readings after it its round trip): the controller reads its position when the request
      // arrives and the answer then waits out the FTDI chip's latency timer, so the position is
      // that of the moment of asking.
      if (k % kStatusEvery == kStatusEvery - 1) {
        drivers::Clock::Duration asked{0};  // of the attempt that was answered, after any retries
        const drivers::StageStatus ss = policy_->run(
            label, "status during a sweep",
            [&] {
              asked = dev_.clock->now();
              return st->status();
            },
            reopen);
        followed.emplace_back(std::chrono::duration<double>(asked - t0).count(),
                              ss.encoder_deg - offset);
        if (ss.cw_limit || ss.ccw_limit) {
          log_->write("fault", label + ": limit switch reported during a sweep",
                      {{"device", label}, {"kind", "limit"}, {"sample", index}});
          ++counters_.faults;
          throw SessionStop{label + ": limit switch hit during a sweep to " +
                            std::to_string(s.to_deg) + " deg"};
        }
      }
      readings.push_back(std::move(r));
    }
    // The end of the move, then the axis back to its own velocity.
    bool started = true;
    const drivers::StageStatus fin = policy_->run(
        label, [&] { return "finish a sweep to " + std::to_string(s.to_deg) + " deg"; },
        [&] {
          if (std::exchange(started, false)) return st->wait_move(opts_.move_timeout);
          return st->move_absolute(target, opts_.move_timeout);
        },
        reopen);
    stage_status_[ax] = fin;
    stage_target_[ax] = target;
    stage_known_[ax] = true;
    policy_->run(
        label, "set velocity",
        [&] { st->set_velocity(cfg.max_velocity_deg_s, cfg.acceleration_deg_s2); }, reopen);
    if (fin.cw_limit || fin.ccw_limit) {
      ++counters_.faults;
      log_->write("fault", label + ": limit switch reported after a sweep",
                  {{"device", label}, {"kind", "limit"}, {"sample", policy_->sample}});
      throw SessionStop{label + ": limit switch hit during a sweep to " + std::to_string(s.to_deg) +
                        " deg"};
    }
    if (stop_requested(2)) return false;  // abandoned: nothing recorded, measured again on resume
    if (saturated) continue;

    // Where the profile started: the command's time, moved by what the status replies show of
    // the controller's delay (its position during the cruise, where the profile is a line, says
    // when the move began). The spread of those delays is the timing uncertainty.
    const double v = s.velocity_deg_s, a = s.acceleration_deg_s2;
    const double distance = std::abs(s.to_deg - s.from_deg);
    const double sign = s.to_deg >= s.from_deg ? 1.0 : -1.0;
    const double t_acc = v / a, total = s.duration_s();
    std::vector<double> delays;
    if (distance > v * v / a)
      for (const auto& [t, pos] : followed) {
        const double travelled = sign * (pos - s.from_deg);
        if (t < t_acc || t > total - t_acc) continue;
        // On the line: travelled = v (t - delay) - v^2 / 2a.
        delays.push_back(t - (travelled + 0.5 * v * v / a) / v);
      }
    // Their median (robust to a status held up on its way), and their spread about it.
    double delay = 0, delay_sigma = 0;
    if (!delays.empty()) {
      std::vector<double> sorted = delays;
      std::sort(sorted.begin(), sorted.end());
      delay = sorted[sorted.size() / 2];
      for (double d : delays) delay_sigma += (d - delay) * (d - delay);
      delay_sigma = std::sqrt(delay_sigma / static_cast<double>(delays.size()));
    }
    // The stage must follow its profile: a status far from it is a stall.
    for (const auto& [t, pos] : followed) {
      const double expected = s.position_at(t - delay);
      if (std::abs(pos - expected) > std::max(0.05, 2.0 * cfg.backlash_deg)) {
        ++counters_.faults;
        const std::string msg = label + ": stalled during a sweep, at " + std::to_string(pos) +
                                " deg where its profile is at " + std::to_string(expected) + " deg";
        log_->write("fault", msg,
                    {{"device", label}, {"kind", "stall"}, {"sample", policy_->sample}});
        throw SessionStop{msg};
      }
    }
    // Position uncertainty: the timing's spread times the speed, at least a tenth of a count.
    const double timing_sigma = delay_sigma;
    const double count_deg = 1.0 / std::max(1.0, st->counts_per_degree());
    for (SweepReading& r : readings) {
      if (r.blind || skip[r.record.index]) continue;
      const double b = std::chrono::duration<double>(r.begin).count() - delay;
      const double e = std::chrono::duration<double>(r.end).count() - delay;
      const double p_begin = s.position_at(b), p_end = s.position_at(e);
      const double p_mid = s.position_at(0.5 * (b + e));
      const double speed = std::abs(p_end - p_begin) / std::max(e - b, 1e-9);
      r.record.encoder = s.held;
      r.record.encoder[s.axis] = p_mid;
      r.record.smear_deg = std::abs(p_end - p_begin);
      r.record.position_sigma_deg = std::hypot(speed * timing_sigma, 0.1 * count_deg);
      r.record.rig_time_ns = log_->rig_ns();
      writer_->append(r.record);
      remember(r.record);
      ++records_this_run_;
      if (opts_.after_record) opts_.after_record(records_this_run_);
    }
    return true;
  }
}

SessionResult Acquisition::run() {
  SessionResult result;
  SessionSummary& sum = result.summary;
  const auto wall_start = std::chrono::steady_clock::now();
  opts_.validate();
  if (!dev_.clock) throw Error("session: the devices have no clock");
  if (!dev_.meter) throw Error("session: no radiometer");

  SessionSetup setup = prepare_session_folder(plan_, rig_, opts_);
  plan_ = std::move(setup.plan);
  rig_ = std::move(setup.rig);
  channels_ = std::move(setup.channels);
  JournalScan scan = scan_journal(paths_.journal(), channels_.size());
  std::int64_t rig_base = 0;
  for (const auto& r : scan.records) rig_base = std::max(rig_base, r.rig_time_ns);
  log_ = std::make_unique<EventLog>(paths_.events(), *dev_.clock, rig_base);
  policy_ = std::make_unique<FaultPolicy>(opts_, *dev_.clock, *log_, counters_);
  meter_ =
      std::make_unique<GuardedMeter>(*dev_.meter, *policy_, "radiometer " + dev_.meter->serial());
  log_->write(scan.records.empty() && !opts_.resume ? "start" : "resume",
              "session on " + opts_.device_uri + ", " + std::to_string(scan.records.size()) +
                  " samples in the journal");
  for (const auto& p : scan.problems) {
    ++counters_.faults;
    log_->write("journal", p, {{"kind", "journal"}});
  }

  // Done set: the first intact record of each plan index.
  std::vector<bool> done(plan_.points.size(), false);
  std::size_t measured = 0;
  for (const auto& r : scan.records) {
    if (r.index < done.size() && !done[r.index]) {
      done[r.index] = true;
      ++measured;
      const DirectionPair d = forward_kinematics(r.encoder);
      sum.theta_i_max_deg = std::max(sum.theta_i_max_deg, rad_to_deg(d.theta_i));
      sum.theta_o_max_deg = std::max(sum.theta_o_max_deg, rad_to_deg(d.theta_o));
    }
  }

  // Axis targets for the whole plan: the solutions the planner chose for its order (the plan's
  // "axes"), or for a plan without them, solutions chained from the rest position. Either way
  // they do not depend on where a previous run stopped.
  std::vector<std::optional<AxisAngles>> targets(plan_.points.size());
  std::size_t unreachable = 0;
  std::vector<std::string> unreachable_examples;
  const auto axes = plan_.extra.find("axes");
  const bool planned_axes =
      axes != plan_.extra.end() && axes->is_array() && axes->size() == plan_.points.size();
  if (planned_axes) targets = plan_axis_angles(plan_, rig_);
  AxisAngles from{};
  for (std::size_t i = 0; i < plan_.points.size(); ++i) {
    Solution s;
    if (planned_axes)
      s.angles = targets[i];
    else
      s = solve_near(rig_, plan_.points[i], from);
    if (s.angles) {
      targets[i] = s.angles;
      from = *s.angles;
    } else {
      targets[i].reset();
      ++unreachable;
      if (planned_axes) s.reason = solve(rig_, plan_.points[i]).reason;
      if (unreachable_examples.size() < 5)
        unreachable_examples.push_back("point " + std::to_string(i) + ": " + s.reason);
    }
  }
  if (unreachable) {
    std::string msg = std::to_string(unreachable) + " plan points are unreachable on this rig";
    for (const auto& e : unreachable_examples) msg += "; " + e;
    log_->write("plan", msg, {{"unreachable", unreachable}});
  }
  sum.planned = plan_.points.size();
  sum.unreachable = unreachable;
  sweeps_ = acquisition::plan_sweeps(plan_);
  const std::size_t reachable = plan_.points.size() - unreachable;

  ProgressState progress;
  progress.total = reachable;
  progress.done = measured;
  try {
    if (measured < reachable) {
      writer_ = std::make_unique<JournalWriter>(paths_.journal(), channels_.size(), opts_.sync,
                                                scan.valid_end);
      const std::int64_t setup_start = log_->rig_ns();
      open_devices();
      calibrate_or_load();
      // Range state: set before each sample from the previous plan point's record.
      range_index_.assign(channels_.size(), 0);
      meter_range_.assign(channels_.size(), 0.0);
      for (std::size_t c = 0; c < channels_.size(); ++c) {
        if (calibrated_ranges(cal_, c).empty())
          throw Error(paths_.calibration().string() + ": no dark levels");
        meter_->set_auto_range(static_cast<int>(c), false);
      }
      sum.setup_rig_seconds = static_cast<double>(log_->rig_ns() - setup_start) * 1e-9;
      recorded_range_.assign(plan_.points.size() * channels_.size(), 0.0);
      recorded_reading_.assign(plan_.points.size() * channels_.size(), 0.0);
      recorded_.assign(plan_.points.size(), 0);
      for (const auto& r : scan.records)
        if (r.index < recorded_.size() && !recorded_[r.index]) remember(r);
      previous_reachable_.assign(plan_.points.size(), kNone);
      for (std::size_t i = 0, last = kNone; i < plan_.points.size(); ++i) {
        previous_reachable_[i] = last;
        if (targets[i]) last = i;
      }
      auto report_progress = [&] {
        if (!opts_.progress) return;
        progress.done = measured;
        progress.this_run = sum.measured_this_run;
        progress.faults = counters_.faults;
        progress.rig_seconds = static_cast<double>(log_->rig_ns()) * 1e-9;
        opts_.progress->update(progress);
      };
      // A sweep plan: sweep by sweep, each measured whole when any of its points is missing.
      for (const acquisition::Sweep& s : sweeps_) {
        std::vector<bool> skip(plan_.points.size(), false);
        bool complete = true;
        for (std::size_t i = s.first; i < s.first + s.points(); ++i) {
          skip[i] = done[i] || !targets[i];
          complete = complete && skip[i];
        }
        if (complete) continue;
        if (stop_requested(1)) break;
        if (!measure_sweep(s, skip)) break;
        for (std::size_t i = s.first; i < s.first + s.points(); ++i) {
          if (skip[i]) continue;
          done[i] = true;
          ++measured;
          ++sum.measured_this_run;
          sum.theta_i_max_deg = std::max(sum.theta_i_max_deg, rad_to_deg(plan_.points[i].theta_i));
          sum.theta_o_max_deg = std::max(sum.theta_o_max_deg, rad_to_deg(plan_.points[i].theta_o));
        }
        report_progress();
      }
      for (std::size_t i = 0; i < plan_.points.size() && sweeps_.empty(); ++i) {
        if (done[i] || !targets[i]) continue;
        if (stop_requested(1)) break;
        measure(i, *targets[i]);
        if (stop_requested(2)) break;
        done[i] = true;
        ++measured;
        ++sum.measured_this_run;
        const DirectionPair d = forward_kinematics([&] {
          AxisAngles a;
          for (int k = 0; k < kAxisCount; ++k)
            a[static_cast<Axis>(k)] = stage_status_[static_cast<std::size_t>(k)].encoder_deg -
                                      rig_.axes[static_cast<std::size_t>(k)].home_offset_deg;
          return a;
        }());
        sum.theta_i_max_deg = std::max(sum.theta_i_max_deg, rad_to_deg(d.theta_i));
        sum.theta_o_max_deg = std::max(sum.theta_o_max_deg, rad_to_deg(d.theta_o));
        report_progress();
      }
      writer_->sync();
    }
    if (measured >= reachable) {
      result.outcome = SessionOutcome::Complete;
      sum.outcome = "complete";
      log_->write("complete", std::to_string(measured) + " samples measured");
    } else {
      result.outcome = SessionOutcome::Interrupted;
      sum.outcome = "interrupted";
      result.message = "interrupted after " + std::to_string(measured) + " of " +
                       std::to_string(reachable) + " samples";
      log_->write("interrupted", result.message);
    }
  } catch (const SetupInterrupted& stop) {
    if (writer_) writer_->sync();
    result.outcome = SessionOutcome::Interrupted;
    sum.outcome = "interrupted";
    result.message = "interrupted " + stop.phase + ", before the first sample of this run; " +
                     std::to_string(measured) + " of " + std::to_string(reachable) +
                     " samples are in the journal";
    log_->write("interrupted", result.message);
  } catch (const drivers::DeviceError& e) {
    stop_all_axes();
    if (writer_) writer_->sync();
    result.outcome = SessionOutcome::Stopped;
    result.message = std::string(e.what()) + "; all axes stopped, " + std::to_string(measured) +
                     " samples are in the journal";
    sum.outcome = "stopped";
    log_->write("stopped", result.message);
  } catch (const SessionStop& stop) {
    stop_all_axes();
    if (writer_) writer_->sync();
    result.outcome = SessionOutcome::Stopped;
    result.message = stop.message + "; all axes stopped, " + std::to_string(measured) + " of " +
                     std::to_string(reachable) + " samples are in the journal";
    sum.outcome = "stopped";
    log_->write("stopped", result.message);
  }
  sum.measured = measured;
  sum.faults = counters_.faults;
  sum.retries = counters_.retries;
  sum.reopens = counters_.reopens;
  sum.range_changes = counters_.range_changes;
  sum.rig_seconds = static_cast<double>(log_->rig_ns()) * 1e-9;
  sum.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  if (opts_.progress) {
    progress.done = measured;
    progress.this_run = sum.measured_this_run;
    progress.faults = counters_.faults;
    progress.rig_seconds = sum.rig_seconds;
    opts_.progress->finish(progress, sum);
  }
  return result;
}

}  // namespace

void SessionOptions::validate() const {
  if (dir.empty()) throw InvalidOption("dir", "must name the session folder");
  // The back-off doubles on each retry: 30 doublings of a millisecond are already 12 days.
  if (max_retries < 0 || max_retries > 30)
    throw InvalidOption("max_retries", "must be in [0, 30], got " + std::to_string(max_retries));
  if (first_backoff.count() < 0)
    throw InvalidOption("first_backoff", "must not be negative, got " +
                                             std::to_string(first_backoff.count()) + " ms");
  if (max_reopens < 1)
    throw InvalidOption("max_reopens", "must be at least 1, got " + std::to_string(max_reopens));
  if (move_timeout.count() <= 0)
    throw InvalidOption("move_timeout",
                        "must be positive, got " + std::to_string(move_timeout.count()) + " ms");
  if (home_timeout.count() <= 0)
    throw InvalidOption("home_timeout",
                        "must be positive, got " + std::to_string(home_timeout.count()) + " ms");
  if (!(std::isfinite(initial_range_w) && initial_range_w > 0))
    throw InvalidOption("initial_range_w",
                        "must be a positive power in watts, got " + watts(initial_range_w));
  calibration.validate();
}

SessionResult run_session(const Plan& plan, const Rig& rig, RigDevices& devices,
                          const SessionOptions& opts) {
  Acquisition acq(plan, rig, devices, opts);
  return acq.run();
}

}  // namespace gonio::acquisition
