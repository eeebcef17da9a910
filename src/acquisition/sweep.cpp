// Sweep plans (sweep.hpp): the detector sweeps that cover an isogrid, their order, velocities,
// nominal reading geometries and rig time, and their record in the plan file.
#include "gonio/acquisition/sweep.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <memory>
#include <mutex>
#include <numeric>

#include "gonio/acquisition/adaptive.hpp"
#include "gonio/acquisition/coverage.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/motion_profile.hpp"

namespace gonio::acquisition {

namespace {

using nlohmann::json;

[[noreturn]] void bad_spec(std::string_view spec, const std::string& what) {
  throw InvalidOption("plan_spec", "'" + std::string(spec) + "'" + what);
}

double parse_number(const std::string& text, std::string_view spec, const char* what) {
  double v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size() || !std::isfinite(v) || !(v > 0))
    bad_spec(spec, ": " + std::string(what) + " must be a positive number, got '" + text + "'");
  return v;
}

// The polar angles of isogrid:STEP: 0, STEP, ... up to max_theta and below 90 degrees.
std::vector<double> grid_thetas(double step, double max_theta) {
  std::vector<double> out;
  for (long k = 0;; ++k) {
    const double t = static_cast<double>(k) * step;
    if (t > max_theta + 1e-9 || t >= 90.0 - 1e-9) break;
    out.push_back(t);
  }
  return out;
}

// The part of a sweep's move (a fraction, and seconds) left without planned readings.
constexpr double kSweepSlack = 0.01, kSweepSlackS = 0.05;

double round9(double v) {
  return std::round(v * 1e9) / 1e9;
}

// A number as a SPEC writes it ("5", "2.5").
std::string format_number(double v) {
  char text[48];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

double round6(double v) {
  return std::round(v * 1e6) / 1e6;
}

// A coverage as the plan records it (degrees to a millionth).
json coverage_json(const Coverage& m) {
  return {{"worst_deg", round6(m.worst_deg)}, {"p999_deg", round6(m.p999_deg)}};
}

// A ray of detector directions from the light direction: wo(r) = cos r wi + sin r t(psi), with
// wi at theta_i in the plane phi = 0 and t(psi) the unit tangent at wi turned by psi from the
// direction towards the normal. The detector arm sweeps r = |delta| along it with omega and tau
// held (phi held at 0: the rig measures the geometry rotated about the normal).
struct Ray {
  Vec3 wi, t;
  Vec3 wo(double r_deg) const {
    const double r = deg_to_rad(r_deg);
    return std::cos(r) * wi + std::sin(r) * t;
  }
};

Ray make_ray(double theta_i_deg, double psi_deg) {
  const double ti = deg_to_rad(theta_i_deg), psi = deg_to_rad(psi_deg);
  Ray ray;
  ray.wi = Vec3(std::sin(ti), 0, std::cos(ti));
  const Vec3 e1(std::cos(ti), 0, -std::sin(ti)), e2(0, 1, 0);
  ray.t = std::cos(psi) * e1 + std::sin(psi) * e2;
  return ray;
}

// The interval of r (degrees) where the detector is at most `max_theta_o` from the normal, or
// nullopt when there is none. z(r) = A cos r + B sin r = C cos(r - alpha).
std::optional<std::pair<double, double>> ray_interval(const Ray& ray, double max_theta_o_deg) {
  const double A = ray.wi.z(), B = ray.t.z();
  const double C = std::hypot(A, B);
  const double zmin = std::cos(deg_to_rad(max_theta_o_deg));
  if (!(C > zmin)) return std::nullopt;
  const double alpha = rad_to_deg(std::atan2(B, A));
  const double half = rad_to_deg(std::acos(std::min(1.0, zmin / C)));
  return std::make_pair(alpha - half, alpha + half);
}

}  // namespace

double profile_position(double from, double to, double velocity, double acceleration, double t) {
  const double distance = std::abs(to - from);
  if (distance == 0 || t <= 0) return from;
  if (t >= profile_duration(distance, velocity, acceleration)) return to;
  const double sign = to >= from ? 1.0 : -1.0;
  return from + sign * profile_distance(distance, velocity, acceleration, t);
}

std::optional<std::size_t> Sweep::point_of(std::size_t k) const {
  if (k >= readings || (k >= blind_from && k < blind_to)) return std::nullopt;
  return first + (k < blind_from ? k : k - (blind_to - blind_from));
}

AxisAngles Sweep::start() const {
  AxisAngles a = held;
  a[axis] = from_deg;
  return a;
}

double Sweep::duration_s() const {
  AxisConfig profile;
  profile.max_velocity_deg_s = velocity_deg_s;
  profile.acceleration_deg_s2 = acceleration_deg_s2;
  return axis_move_time(profile, to_deg - from_deg);
}

double Sweep::position_at(double t) const {
  return profile_position(from_deg, to_deg, velocity_deg_s, acceleration_deg_s2, t);
}

AxisAngles Sweep::angles_at(double t) const {
  AxisAngles a = held;
  a[axis] = position_at(t);
  return a;
}

void SweepOptions::validate() const {
  if (!(std::isfinite(step_deg) && step_deg > 0 && step_deg <= 90))
    throw InvalidOption("step_deg", "must be in (0, 90] degrees, got " + std::to_string(step_deg));
  if (!(std::isfinite(max_theta_deg) && max_theta_deg > 0 && max_theta_deg <= 90))
    throw InvalidOption("max_theta_deg",
                        "must be in (0, 90] degrees, got " + std::to_string(max_theta_deg));
  if (axis && *axis == Axis::Phi)
    throw InvalidOption("axis",
                        "must be omega, tau or delta (phi spins the sample about its normal, "
                        "which an isotropic material does not see), got phi");
  if (max_tightening < 0 || max_tightening > 20)
    throw InvalidOption("max_tightening",
                        "must be in [0, 20], got " + std::to_string(max_tightening));
}

SweepOptions parse_sweep_spec(std::string_view spec) {
  const auto colon = spec.find(':');
  if (colon == std::string_view::npos || spec.substr(0, colon) != "sweep")
    bad_spec(spec,
             " is not a sweep SPEC (expected sweep:STEP[,axis=NAME][,adaptive=N][,max_theta=DEG])");
  SweepOptions o;
  std::string_view rest = spec.substr(colon + 1);
  bool have_step = false;
  while (true) {
    const auto comma = rest.find(',');
    const std::string item(rest.substr(0, comma));
    if (item.empty()) bad_spec(spec, " has an empty argument");
    const auto eq = item.find('=');
    if (eq == std::string::npos) {
      if (have_step) bad_spec(spec, ": expected sweep:STEP (one positional argument)");
      o.step_deg = parse_number(item, spec, "STEP");
      have_step = true;
    } else {
      const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
      if (!have_step) bad_spec(spec, ": positional arguments must come before key=value options");
      if (key == "axis") {
        try {
          o.axis = parse_axis(value);
        } catch (const Error&) {
          bad_spec(spec, ": axis must be one of omega, tau, phi, delta, got '" + value + "'");
        }
        if (*o.axis == Axis::Phi)
          bad_spec(spec,
                   ": axis=phi cannot sweep an isogrid (it spins the sample about its "
                   "normal, which an isotropic material does not see; use omega, tau or "
                   "delta)");
      } else if (key == "adaptive") {
        std::size_t n = 0;
        const auto r = std::from_chars(value.data(), value.data() + value.size(), n);
        if (r.ec != std::errc() || r.ptr != value.data() + value.size() || n == 0 || n > 100000)
          bad_spec(spec, ": adaptive must be a whole number in [1, 100000], got '" + value + "'");
        o.adaptive = n;
      } else if (key == "max_theta") {
        o.max_theta_deg = parse_number(value, spec, "max_theta");
        if (o.max_theta_deg > 90) bad_spec(spec, ": max_theta must be <= 90");
      } else {
        bad_spec(spec, ": unknown option '" + key + "' (known: axis, adaptive, max_theta)");
      }
    }
    if (comma == std::string_view::npos) break;
    rest = rest.substr(comma + 1);
  }
  if (!have_step) bad_spec(spec, ": expected sweep:STEP (degrees)");
  if (o.step_deg > 90) bad_spec(spec, ": STEP must be <= 90 degrees");
  return o;
}

namespace {

// Builds a sweep plan sweep by sweep: each sweep starts from the end of its range nearer the
// moving axis's position, its readings' nominal geometries become the plan's points.
class SweepBuilder {
 public:
  SweepBuilder(const Rig& rig, double step_deg)
      : rig_(rig),
        step_deg_(step_deg),
        reading_(reading_time(rig)),
        separation_(rig.source.min_detector_separation_deg) {}

  // A sweep of `axis` from lo to hi (degrees, either way round) with the other axes at `held`.
  Sweep make(Axis axis, const AxisAngles& held, double lo, double hi) const {
    const AxisConfig& cfg = rig_.axis(axis);
    Sweep s;
    s.axis = axis;
    // Readings every STEP degrees or finer, as fast as the axis goes.
    s.velocity_deg_s = std::min(cfg.max_velocity_deg_s, step_deg_ / reading_);
    s.acceleration_deg_s2 = cfg.acceleration_deg_s2;
    s.reading_s = reading_;
    s.held = held;
    if (std::abs(at_[axis] - lo) <= std::abs(at_[axis] - hi)) {
      s.from_deg = lo;
      s.to_deg = hi;
    } else {
      s.from_deg = hi;
      s.to_deg = lo;
    }
    s.held[axis] = s.from_deg;
    // Back-to-back readings until shortly before the move ends: the host's exchanges between
    // readings (the status it follows) take some of the time.
    const double read_for = s.duration_s() * (1 - kSweepSlack) - kSweepSlackS;
    s.readings =
        read_for > 0 ? static_cast<std::size_t>(std::floor(read_for / reading_ + 1e-9)) : 0;
    return s;
  }

  void add(Axis axis, const AxisAngles& held, double lo, double hi) {
    Sweep s = make(axis, held, lo, hi);
    if (s.readings == 0) return;
    s.first = out.plan.points.size();
    // Readings while the arm passes the source measure nothing: taken, not recorded.
    s.blind_from = s.blind_to = s.readings;
    for (std::size_t r = 0; r < s.readings; ++r) {
      const AxisAngles p = s.angles_at((static_cast<double>(r) + 0.5) * reading_);
      if (std::abs(p.delta) < separation_ - kReachTolerance) {
        if (s.blind_from == s.readings) s.blind_from = r;
        s.blind_to = r + 1;
        continue;
      }
      out.angles.push_back(p);
      out.plan.points.push_back(forward_kinematics(p));
    }
    if (s.blind_from == s.readings) s.blind_from = s.blind_to = 0;
    at_ = s.angles_at(s.duration_s());
    out.sweeps.push_back(s);
  }

  const AxisAngles& at() const { return at_; }

  SweepPlan out;
  std::size_t requested = 0;  // sweeps asked for (some may be unreachable or empty)

 private:
  const Rig& rig_;
  double step_deg_, reading_, separation_;
  AxisAngles at_ = home_position();
};

// Each tightening of a family's lattice that misses the coverage criterion shrinks its spacings
// by this (up to SweepOptions::max_tightening times).
constexpr double kTighten = 0.92;

// What every family needs to know: the rig (phi held), the options, the isogrid's polar angles.
struct FamilyContext {
  const Rig& rig;
  const SweepOptions& options;
  std::vector<double> thetas;  // isogrid:STEP's polar angles
  double cap = 0;              // the largest of them: the domain both directions stay within
  // How far beyond `cap` the sweeps of omega and tau go (0.2 STEP, within max_theta and below
  // the horizon): readings just outside the domain cover its edge where the sweeps end.
  double reach = 0;
  double separation = 0;
  // How far the family's lattice is tightened (0: as designed): every spacing times
  // kTighten^tightening (make_sweep_plan tightens a lattice that does not cover).
  int tightening = 0;
  double scale() const { return std::pow(kTighten, tightening); }
};

// Whether axis angles are reachable with both directions at most `cap` from the normal.
bool within(const Rig& rig, const AxisAngles& a, double cap) {
  if (!check_reachable(rig, a).reachable) return false;
  const DirectionPair d = forward_kinematics(a);
  return rad_to_deg(d.theta_i) <= cap + 1e-9 && rad_to_deg(d.theta_o) <= cap + 1e-9;
}

// The longest interval of `axis` positions in [from, to] (from < to) where the angles `held`
// with that axis moved are `within` the cap: found on a half-degree grid, its ends refined by
// bisection. With `from_start`, only the interval that begins at `from` (none when `from` is
// not within). Nullopt when it is shorter than a tenth of a degree.
std::optional<std::pair<double, double>> valid_interval(const Rig& rig, AxisAngles held, Axis axis,
                                                        double from, double to, double cap,
                                                        bool from_start) {
  auto ok = [&](double x) {
    held[axis] = x;
    return within(rig, held, cap);
  };
  // Between a valid and an invalid position: the boundary, to well below an encoder count.
  auto boundary = [&](double good, double bad) {
    for (int k = 0; k < 40; ++k) {
      const double mid = 0.5 * (good + bad);
      (ok(mid) ? good : bad) = mid;
    }
    return good;
  };
  constexpr double kGrid = 0.5;
  const auto n = static_cast<long>(std::floor((to - from) / kGrid + 1e-9));
  auto grid = [&](long k) { return k == n + 1 ? to : from + static_cast<double>(k) * kGrid; };
  std::optional<std::pair<double, double>> best;
  long run_start = -1;  // the first grid point of the current run of valid ones, or -1
  for (long k = 0; k <= n + 1; ++k) {
    const bool good = ok(grid(k));
    if (good && run_start < 0) run_start = k;
    if (run_start >= 0 && (!good || k == n + 1)) {
      const long last = good ? k : k - 1;
      const double lo = run_start == 0 ? from : boundary(grid(run_start), grid(run_start - 1));
      const double hi = good ? grid(last) : boundary(grid(last), grid(k));
      if (!best || hi - lo > best->second - best->first) best = std::make_pair(lo, hi);
      run_start = -1;
      if (from_start) break;
    }
    if (from_start && k == 0 && !good) break;
  }
  if (!best || !(best->second - best->first > 0.1)) return std::nullopt;
  if (from_start && best->first != from) return std::nullopt;
  return best;
}

// Sweeps of the detector arm: great circles of detector directions through the light direction.
void arm_sweeps(SweepBuilder& b, const FamilyContext& c) {
  const Rig& rig = c.rig;
  const AxisConfig& arm = rig.axis(Axis::Delta);
  const double separation = c.separation;
  const std::vector<double>& thetas = c.thetas;
  // Tightened, the rays go on beyond the domain's edge as the tilt's and turn's sweeps do.
  const double max_theta_o = c.tightening > 0 ? c.reach : c.cap;
  // Rays at most sqrt(2) STEP apart: then no geometry is farther from a reading than from the
  // nearest point of isogrid:STEP at worst (half the diagonal of a STEP x STEP cell).
  const double spacing = std::sqrt(2.0) * c.options.step_deg * c.scale();
  for (std::size_t ti = 0; ti < thetas.size(); ++ti) {
    // Great circles through the light direction, turned by psi about it: the arm on its + side
    // sweeps the ray psi, on its - side the ray psi + 180, the mirror image of the ray 180 - psi;
    // so circles with psi in [0, 90] give every ray in [0, 180] (mirror symmetry the rest). At
    // the pole every psi is the same geometry: one circle, one side.
    const bool pole = thetas[ti] == 0.0;
    const auto n = pole ? 1L : static_cast<long>(std::ceil(180.0 / spacing - 1e-9));
    const double dpsi = 180.0 / static_cast<double>(n);
    // The largest r a ray is needed to: rays converge again beyond r = 90 degrees, where coarser
    // rays are already within `spacing` of each other. A ray's level is the number of times 2
    // divides its number k; without the rays of its level and finer, neighbours are
    // dpsi 2^(level + 1) apart, which at r is that times sin r.
    auto reach = [&](long k) {
      if (k == 0 || k == n) return 180.0;
      long level = 0;
      for (long m = k; m % 2 == 0; m /= 2) ++level;
      const double need = spacing / (dpsi * std::ldexp(1.0, static_cast<int>(level + 1)));
      return need >= 1 ? 90.0 : 180.0 - rad_to_deg(std::asin(need));
    };
    std::vector<long> circles;
    for (long k = 0; 2 * k <= n; ++k) circles.push_back(k);
    if (ti % 2 == 1) std::reverse(circles.begin(), circles.end());  // serpentine through psi
    for (long k : circles) {
      const double psi = static_cast<double>(k) * dpsi;
      b.requested += (pole || 2 * k == n) ? 1 : 2;
      const Ray plus = make_ray(thetas[ti], psi);
      const Ray minus = make_ray(thetas[ti], psi + 180.0);
      // The arm's range on each side (empty when the ray starts below max_theta_o: rays
      // from a light direction at max_theta_o that go down).
      auto side_reach = [&](const Ray& ray, long number, double limit) {
        const auto in = ray_interval(ray, max_theta_o);
        return in ? std::min({in->second, reach(number), limit}) : 0.0;
      };
      const double r_plus = side_reach(plus, k, arm.max_deg);
      // The - side: the ray 180 - psi (none at the pole, nor for psi = 90: the same ray again).
      const double r_minus = pole || 2 * k == n ? 0.0 : side_reach(minus, n - k, -arm.min_deg);
      const bool has_plus = r_plus - separation > 1e-6, has_minus = r_minus - separation > 1e-6;
      if (!has_plus && !has_minus) continue;
      const double hi = has_plus ? r_plus : -separation;
      const double lo = has_minus ? -r_minus : separation;
      // The held angles: those of either side's solution (the same orientation).
      const int sign = has_plus ? 1 : -1;
      const Ray& side = has_plus ? plus : minus;
      const double mid = 0.5 * (separation + (has_plus ? r_plus : r_minus));
      const DirectionPair d = DirectionPair::from_vectors(side.wi, side.wo(mid));
      std::optional<AxisAngles> held;
      for (const AxisAngles& c : candidate_solutions(rig, d)) {
        if ((c.delta > 0) != (sign > 0)) continue;
        AxisAngles a = c, b = c;
        a.delta = lo;
        b.delta = hi;
        if (check_reachable(rig, a).reachable && check_reachable(rig, b).reachable) {
          held = c;
          break;
        }
      }
      if (!held) continue;
      b.add(Axis::Delta, *held, lo, hi);
    }
  }
}

// Sweeps of the tilt: the sample turns about a horizontal axis perpendicular to its normal, so
// light and detector move together at a fixed separation delta, from the plane of incidence
// (tau = 0) up to where one of them leaves the domain. The sweeps start on a hexagonal lattice in
// (omega, omega - delta), the polar angles of light and detector in the plane of incidence at
// tau = 0 (signed), with neighbours 1.2 STEP apart; lattice points less than half a spacing
// inside the source's separation are moved onto it. The sweeps converge as the normal rises, so
// the odd rows of the lattice end at tau = 60 degrees and every fourth row at 73.
void tau_sweeps(SweepBuilder& b, const FamilyContext& c) {
  const Rig& rig = c.rig;
  const AxisConfig& tau = rig.axis(Axis::Tau);
  const AxisConfig& arm = rig.axis(Axis::Delta);
  const double h = 1.2 * c.options.step_deg * c.scale();
  const double top = std::min(tau.max_deg, 90.0);
  // Lattice positions from -cap in steps of h up to cap, and cap itself when the last one falls
  // short of it by more than 0.4 h (the edge of the domain would be left uncovered). When the
  // sweeps cannot go beyond the edge (max_theta on it), a sweep starting on the edge ends there
  // at once: the positions then stay a quarter spacing inside it.
  const double edge = c.reach - c.cap < 0.1 * h ? c.cap - 0.25 * h : c.cap;
  auto positions = [&](double first) {
    std::vector<double> out;
    for (long k = 0;; ++k) {
      const double x = first + static_cast<double>(k) * h;
      if (x > c.cap + 1e-9) break;
      out.push_back(x);
    }
    if (out.empty() || c.cap - out.back() > 0.4 * h) out.push_back(c.cap);
    for (double& x : out) x = std::clamp(x, -edge, edge);
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  };
  std::vector<std::vector<std::pair<AxisAngles, std::pair<double, double>>>> rows;
  const std::vector<double> as = positions(-c.cap);
  for (std::size_t i = 0; i < as.size(); ++i) {
    const double a = as[i];
    rows.emplace_back();
    for (double bo : positions(-c.cap + (i % 2 == 1 ? 0.5 * h : 0.0))) {
      double delta = a - bo;
      if (delta < c.separation && delta > c.separation - 0.5 * h) delta = c.separation;
      if (delta < c.separation - 1e-9 || delta > arm.max_deg + 1e-9) continue;
      ++b.requested;
      const AxisAngles held{a, 0, 0, delta};
      auto range = valid_interval(rig, held, Axis::Tau, 0.0, top, c.reach, true);
      if (!range) continue;
      if (i % 2 == 1) range->second = std::min(range->second, 60.0);
      if (i % 4 == 2) range->second = std::min(range->second, 73.0);
      if (!(range->second - range->first > 0.1)) continue;
      rows.back().push_back({held, *range});
    }
  }
  // Row by row, serpentine along each.
  for (std::size_t r = 0; r < rows.size(); ++r) {
    auto& row = rows[r];
    if (r % 2 == 1) std::reverse(row.begin(), row.end());
    for (const auto& [held, range] : row) b.add(Axis::Tau, held, range.first, range.second);
  }
}

// Sweeps of the stage's turn about the vertical: light and detector move together at a fixed
// separation delta about the vertical seen from the sample, at a tilt tau. The sweeps lie on a
// lattice of (tau, delta): tau every STEP from 0, delta every 1.2 STEP from the source's
// separation, shifted by half of that on every other row of tau.
void omega_sweeps(SweepBuilder& b, const FamilyContext& c) {
  const Rig& rig = c.rig;
  const AxisConfig& omega = rig.axis(Axis::Omega);
  const AxisConfig& tau = rig.axis(Axis::Tau);
  const AxisConfig& arm = rig.axis(Axis::Delta);
  const double ht = c.options.step_deg * c.scale(), hd = 1.2 * c.options.step_deg * c.scale();
  for (long i = 0;; ++i) {
    const double t = static_cast<double>(i) * ht;
    if (t > std::min(tau.max_deg, 90.0) + 1e-9) break;
    const double offset = i % 2 == 1 ? 0.5 * hd : 0.0;
    std::vector<std::pair<AxisAngles, std::pair<double, double>>> row;
    for (long j = 0;; ++j) {
      const double delta = c.separation + offset + static_cast<double>(j) * hd;
      if (delta > arm.max_deg + 1e-9) break;
      ++b.requested;
      const AxisAngles held{0, t, 0, delta};
      const auto range =
          valid_interval(rig, held, Axis::Omega, omega.min_deg, omega.max_deg, c.reach, false);
      if (range) row.push_back({held, *range});
    }
    if (i % 2 == 1) std::reverse(row.begin(), row.end());
    for (const auto& [held, range] : row) b.add(Axis::Omega, held, range.first, range.second);
  }
}

// adaptive=N: a short sweep (the arm +/- 2 STEP) through each geometry of adaptive:N, where a
// Phong fit is least certain (mostly the specular lobe), nearest first.
void add_adaptive_sweeps(SweepBuilder& b, const FamilyContext& c) {
  const Rig& rig = c.rig;
  const SweepOptions& options = c.options;
  const AxisConfig& arm = rig.axis(Axis::Delta);
  const double separation = c.separation;
  AdaptiveOptions ao;
  ao.budget = options.adaptive;
  ao.max_theta_deg = std::min(80.0, options.max_theta_deg);
  const Plan targets = make_adaptive_plan(ao, rig);
  b.out.plan.extra["adaptive"] = targets.extra.value("adaptive", json::object());
  b.out.plan.extra["adaptive"]["sweeps"] = "a short arm sweep through each of its geometries";
  struct Candidate {
    AxisAngles held;
    double lo, hi;
  };
  std::vector<Candidate> todo;
  const double half = 2 * options.step_deg;
  for (const DirectionPair& d : targets.points) {
    const Solution sol = solve(rig, d);
    if (!sol.angles) continue;
    const AxisAngles a = *sol.angles;
    const double sign = a.delta > 0 ? 1.0 : -1.0;
    const double limit = sign > 0 ? arm.max_deg : -arm.min_deg;
    double lo = std::max(separation, std::abs(a.delta) - half);
    double hi = std::min(limit, std::abs(a.delta) + half);
    auto fits = [&](double r) {
      AxisAngles t = a;
      t.delta = sign * r;
      return check_reachable(rig, t).reachable &&
             rad_to_deg(forward_kinematics(t).theta_o) <= options.max_theta_deg + 1e-9;
    };
    // Trim the ends (horizon, max_theta) in tenths of a degree; the target itself fits.
    while (hi - lo > 0.1 && !fits(lo)) lo = std::min(lo + 0.1, std::abs(a.delta));
    while (hi - lo > 0.1 && !fits(hi)) hi = std::max(hi - 0.1, std::abs(a.delta));
    if (!(hi - lo > 0.1)) continue;
    todo.push_back({a, sign * lo, sign * hi});
  }
  while (!todo.empty()) {
    std::size_t best = 0;
    double best_t = 0;
    for (std::size_t k = 0; k < todo.size(); ++k) {
      const double t =
          move_time(rig, b.at(), b.make(Axis::Delta, todo[k].held, todo[k].lo, todo[k].hi).start())
              .total();
      if (k == 0 || t < best_t) {
        best = k;
        best_t = t;
      }
    }
    b.add(Axis::Delta, todo[best].held, todo[best].lo, todo[best].hi);
    todo.erase(todo.begin() + static_cast<std::ptrdiff_t>(best));
  }
}

const char* family_order(Axis axis) {
  switch (axis) {
    case Axis::Delta:
      return "sweeps of the detector arm, theta_i ascending, serpentine in the sweep's turn about "
             "the light direction, each from its end nearer the arm";
    case Axis::Tau:
      return "sweeps of tau from the plane of incidence, row by row of omega, serpentine in "
             "omega - delta, each from its end nearer the stage";
    case Axis::Omega:
      return "sweeps of omega, row by row of tau, serpentine in delta, each from its end nearer "
             "the stage";
    case Axis::Phi:
      break;
  }
  return "";
}

// What a plan's coverage is judged against: the random geometries of the domain and the
// isogrid's coverage at them. The same for every plan of a rig, STEP and max_theta, so kept for
// the process's later plans (the last few).
struct Reference {
  std::vector<DirectionPair> samples;
  Coverage grid;
};

std::shared_ptr<const Reference> reference_for(const Rig& rig, const CoverageOptions& co,
                                               const std::string& grid_spec) {
  static std::mutex mutex;
  static std::vector<std::pair<std::string, std::shared_ptr<const Reference>>> kept;
  char limits[96];
  std::snprintf(limits, sizeof limits, " %.17g %zu %llu ", co.max_theta_deg, co.samples,
                static_cast<unsigned long long>(co.seed));
  const std::string key = grid_spec + limits + to_json(rig).dump();
  {
    const std::lock_guard lock(mutex);
    for (const auto& [k, r] : kept)
      if (k == key) return r;
  }
  auto r = std::make_shared<Reference>();
  r->samples = coverage_samples(rig, co);
  r->grid = measure_coverage(make_plan(grid_spec).points, r->samples, co.threads);
  const std::lock_guard lock(mutex);
  if (kept.size() >= 4) kept.erase(kept.begin());
  kept.emplace_back(key, r);
  return r;
}

// The sweeps of one family, without the adaptive ones.
SweepBuilder family_sweeps(Axis axis, const FamilyContext& c) {
  SweepBuilder b(c.rig, c.options.step_deg);
  if (axis == Axis::Delta) arm_sweeps(b, c);
  if (axis == Axis::Tau) tau_sweeps(b, c);
  if (axis == Axis::Omega) omega_sweeps(b, c);
  return b;
}

}  // namespace

SweepPlan make_sweep_plan(const SweepOptions& options, const Rig& rig_in) {
  options.validate();
  Rig rig = rig_in;
  rig.isotropic_only = true;  // phi held at 0: rotations about the normal are equivalent
  FamilyContext c{rig, options, grid_thetas(options.step_deg, options.max_theta_deg)};
  c.cap = c.thetas.empty() ? 0.0 : c.thetas.back();
  c.reach = std::min({c.cap + 0.2 * options.step_deg, options.max_theta_deg, 89.5});
  c.separation = rig.source.min_detector_separation_deg;

  // The promise: the coverage of isogrid:STEP (coverage.hpp), measured at the same random
  // geometries for the isogrid and every lattice tried.
  CoverageOptions co;
  co.max_theta_deg = c.cap > 0 ? c.cap : options.max_theta_deg;
  co.threads = 0;
  std::string grid_spec = "isogrid:" + format_number(options.step_deg);
  if (options.max_theta_deg != 90.0)
    grid_spec += ",max_theta=" + format_number(options.max_theta_deg);
  const std::shared_ptr<const Reference> reference = reference_for(rig_in, co, grid_spec);
  const std::vector<DirectionPair>& samples = reference->samples;
  const Coverage& grid = reference->grid;
  auto covers = [&](const Coverage& m) {
    return m.worst_deg <= grid.worst_deg && m.p999_deg <= grid.p999_deg;
  };

  // Each family (the one asked for, or all three) tightened until it covers as the isogrid does
  // or the tries run out (then planned as designed); then the fastest family that covers, or
  // when none does the fastest. Tightening only makes a family slower: without axis= a family
  // (or a tightening of it) already slower than one that covers is not checked. Only the plan
  // chosen is measured; the others are checked (covers_within).
  struct Family {
    Axis axis;
    std::optional<SweepBuilder> built;
    bool covers;
    int tightening;
    double total_s;
  };
  std::vector<Family> families;
  for (Axis a : {Axis::Delta, Axis::Tau, Axis::Omega}) {
    if (options.axis && *options.axis != a) continue;
    SweepBuilder b = family_sweeps(a, c);
    if (b.out.sweeps.empty()) continue;
    const double total = estimate_sweeps(rig, b.out.sweeps).total_s();
    families.push_back(Family{a, std::move(b), false, 0, total});
  }
  std::vector<std::size_t> by_estimate(families.size());
  std::iota(by_estimate.begin(), by_estimate.end(), std::size_t{0});
  std::stable_sort(by_estimate.begin(), by_estimate.end(), [&](std::size_t x, std::size_t y) {
    return families[x].total_s < families[y].total_s;
  });
  double covering_s = INFINITY;  // the fastest family that covers so far
  json candidates = json::object(), family_records = json::object();
  for (std::size_t k : by_estimate) {
    Family& f = families[k];
    json record = json::object();
    json tries = json::array({round6(f.total_s)});
    candidates[to_string(f.axis)] = f.total_s;
    if (!options.axis && f.total_s >= covering_s) {
      record["checked"] = false;
      record["estimate_s"] = round6(f.total_s);
      family_records[to_string(f.axis)] = std::move(record);
      continue;
    }
    f.covers =
        covers_within(f.built->out.plan.points, samples, grid.worst_deg, grid.p999_deg, co.threads);
    for (int t = 1; !f.covers && t <= options.max_tightening; ++t) {
      FamilyContext ct = c;
      ct.tightening = t;
      SweepBuilder b = family_sweeps(f.axis, ct);
      if (b.out.sweeps.empty()) break;
      const double total = estimate_sweeps(rig, b.out.sweeps).total_s();
      tries.push_back(round6(total));
      if (!options.axis && total >= covering_s) {
        record["stopped"] = "slower than a family that covers";
        break;
      }
      if (covers_within(b.out.plan.points, samples, grid.worst_deg, grid.p999_deg, co.threads)) {
        f.built.emplace(std::move(b));
        f.covers = true;
        f.tightening = t;
        f.total_s = total;
        candidates[to_string(f.axis)] = total;
      }
    }
    if (f.covers) covering_s = std::min(covering_s, f.total_s);
    record["checked"] = true;
    record["covers"] = f.covers;
    record["tightening"] = f.tightening;
    record["estimate_s"] = round6(f.total_s);
    record["tries_estimates_s"] = std::move(tries);
    family_records[to_string(f.axis)] = std::move(record);
  }
  std::optional<std::size_t> pick;
  for (std::size_t k = 0; k < families.size(); ++k) {
    const Family& f = families[k];
    if (!pick || (f.covers && !families[*pick].covers) ||
        (f.covers == families[*pick].covers && f.total_s < families[*pick].total_s))
      pick = k;
  }
  std::optional<SweepBuilder> best;
  Axis axis = options.axis.value_or(Axis::Delta);
  int tightening = 0;
  if (pick) {
    Family& f = families[*pick];
    axis = f.axis;
    tightening = f.tightening;
    best.emplace(std::move(*f.built));
  } else {
    best.emplace(family_sweeps(axis, c));
  }
  const Coverage chosen = best->out.plan.points.empty()
                              ? Coverage{}
                              : measure_coverage(best->out.plan.points, samples, co.threads);
  SweepBuilder& b = *best;
  if (options.adaptive > 0) add_adaptive_sweeps(b, c);
  SweepPlan out = std::move(b.out);
  const std::size_t requested = b.requested;
  out.estimate = estimate_sweeps(rig, out.sweeps);

  char spec[96];
  std::snprintf(spec, sizeof spec, "sweep:%g", options.step_deg);
  out.plan.spec = spec;
  if (options.axis) out.plan.spec += ",axis=" + to_string(*options.axis);
  if (options.adaptive > 0) out.plan.spec += ",adaptive=" + std::to_string(options.adaptive);
  if (options.max_theta_deg != 90.0) {
    char mt[48];
    std::snprintf(mt, sizeof mt, ",max_theta=%g", options.max_theta_deg);
    out.plan.spec += mt;
    out.plan.extra["max_theta"] = options.max_theta_deg;
  }
  json sweeps = json::array();
  for (const Sweep& s : out.sweeps) sweeps.push_back(to_json(s));
  json axes = json::array();
  for (const AxisAngles& a : out.angles)
    axes.push_back(json::array({round9(a.omega), round9(a.tau), round9(a.phi), round9(a.delta)}));
  json estimate = to_json(out.estimate);
  estimate["rig"] = rig.name;
  out.plan.extra["rig"] = rig.name;
  out.plan.extra["requested"] = requested;
  out.plan.extra["unreachable"] = json::array();
  out.plan.extra["sweep_axis"] = to_string(axis);
  if (!options.axis) out.plan.extra["sweep_axis_estimates_s"] = std::move(candidates);
  out.coverage = chosen;
  out.isogrid_coverage = grid;
  out.covers = !out.plan.points.empty() && covers(chosen);
  json coverage = coverage_json(chosen);
  coverage["covers"] = out.covers;
  coverage["tightening"] = tightening;
  coverage["isogrid"] = coverage_json(grid);
  coverage["isogrid"]["spec"] = grid_spec;
  coverage["criterion"] =
      "worst and 99.9th percentile distance from a random reachable geometry to the nearest "
      "reading no larger than the isogrid's (degrees; the sweeps of the family without adaptive "
      "ones)";
  coverage["samples"] = co.samples;
  coverage["seed"] = co.seed;
  coverage["max_theta_deg"] = co.max_theta_deg;
  coverage["families"] = std::move(family_records);
  out.plan.extra["sweep_coverage"] = std::move(coverage);
  out.plan.extra["order"] = family_order(axis);
  if (options.adaptive > 0)
    out.plan.extra["order"] = out.plan.extra["order"].get<std::string>() +
                              "; then short sweeps through adaptive:N's geometries, nearest first";
  out.plan.extra["isotropic"] =
      "phi held at 0: points are the requested geometries rotated about the normal";
  out.plan.extra["estimate"] = std::move(estimate);
  out.plan.extra["sweeps"] = std::move(sweeps);
  out.plan.extra["axes_order"] = "omega, tau, phi, delta (degrees)";
  out.plan.extra["axes"] = std::move(axes);
  return out;
}

TimeEstimate estimate_sweeps(const Rig& rig, const std::vector<Sweep>& sweeps,
                             const AxisAngles& start) {
  TimeEstimate e;
  AxisAngles at = start;
  for (const Sweep& s : sweeps) {
    const MoveTime m = move_time(rig, at, s.start());
    e.motion_s += m.motion_s;
    e.settle_s += m.settle_s;
    e.sweeping_s += s.duration_s();
    e.samples += s.points();
    at = s.angles_at(s.duration_s());
  }
  return e;
}

json to_json(const Sweep& s) {
  return {{"axis", to_string(s.axis)},
          {"held", json::array({s.held.omega, s.held.tau, s.held.phi, s.held.delta})},
          {"from_deg", s.from_deg},
          {"to_deg", s.to_deg},
          {"velocity_deg_s", s.velocity_deg_s},
          {"acceleration_deg_s2", s.acceleration_deg_s2},
          {"reading_s", s.reading_s},
          {"first", s.first},
          {"readings", s.readings},
          {"blind", json::array({s.blind_from, s.blind_to})}};
}

bool is_sweep_plan(const Plan& plan) {
  return plan.extra.contains("sweeps");
}

std::vector<Sweep> plan_sweeps(const Plan& plan) {
  std::vector<Sweep> out;
  const auto it = plan.extra.find("sweeps");
  if (it == plan.extra.end()) return out;
  auto fail = [&](const std::string& why) {
    throw Error("plan " + plan.spec + ": \"sweeps\" " + why);
  };
  if (!it->is_array()) fail("must be an array");
  std::size_t next = 0;
  for (const json& j : *it) {
    try {
      Sweep s;
      s.axis = parse_axis(j.at("axis").get<std::string>());
      const json& h = j.at("held");
      if (!h.is_array() || h.size() != 4) fail("held must hold 4 angles");
      s.held = {h[0].get<double>(), h[1].get<double>(), h[2].get<double>(), h[3].get<double>()};
      s.from_deg = j.at("from_deg").get<double>();
      s.to_deg = j.at("to_deg").get<double>();
      s.velocity_deg_s = j.at("velocity_deg_s").get<double>();
      s.acceleration_deg_s2 = j.at("acceleration_deg_s2").get<double>();
      s.reading_s = j.at("reading_s").get<double>();
      s.first = j.at("first").get<std::size_t>();
      s.readings = j.at("readings").get<std::size_t>();
      const json& blind = j.at("blind");
      if (!blind.is_array() || blind.size() != 2) fail("blind must hold 2 reading numbers");
      s.blind_from = blind[0].get<std::size_t>();
      s.blind_to = blind[1].get<std::size_t>();
      if (s.blind_from > s.blind_to || s.blind_to > s.readings)
        fail("blind must be a range of the sweep's readings");
      if (!(s.velocity_deg_s > 0) || !(s.acceleration_deg_s2 > 0) || !(s.reading_s > 0))
        fail("need a positive velocity, acceleration and reading time");
      if (s.first != next || s.points() == 0 || s.first + s.points() > plan.points.size())
        fail("must cover the plan's points in order, each sweep at least one");
      next = s.first + s.points();
      out.push_back(s);
    } catch (const json::exception& e) {
      fail(std::string("entry is malformed: ") + e.what());
    }
  }
  if (next != plan.points.size()) fail("do not cover every point of the plan");
  return out;
}

}  // namespace gonio::acquisition
