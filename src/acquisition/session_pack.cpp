// Packing a session: the calibrated samples of its journal in plan order, one per measured plan
// point, with the warnings of what was left out.
#include <algorithm>
#include <cmath>
#include <vector>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/sweep.hpp"
#include "gonio/core/error.hpp"
#include "gonio/store/io.hpp"

namespace gonio::acquisition {

namespace fs = std::filesystem;

namespace {

// The variance a sweep reading adds to its f_r besides the reading noise, per plan index and
// channel: the signal's local slope along the sweep times the reading's position uncertainty, and
// its curvature times smear^2 / 24 (a reading is the mean over its window; placed at the window's
// middle, it differs from the value there by the curvature's term). Slope and curvature come from
// the neighbouring readings of the same sweep (divided differences in the moving axis's angle).
std::vector<double> sweep_variances(const SessionContents& s,
                                    const std::vector<const SampleRecord*>& by_index,
                                    const std::vector<std::vector<double>>& fr) {
  const std::size_t nc = s.channels.size();
  std::vector<double> extra(by_index.size() * nc, 0.0);
  for (const acquisition::Sweep& sw : acquisition::plan_sweeps(s.plan)) {
    std::vector<std::size_t> idx;
    for (std::size_t i = sw.first; i < sw.first + sw.readings; ++i)
      if (by_index[i] && !fr[i].empty()) idx.push_back(i);
    if (idx.size() < 3) continue;
    auto x = [&](std::size_t k) { return by_index[idx[k]]->encoder[sw.axis]; };
    for (std::size_t k = 0; k < idx.size(); ++k) {
      // Three neighbouring readings around k (the first and last use their inner neighbours).
      const std::size_t m = std::clamp<std::size_t>(k, 1, idx.size() - 2);
      const double x0 = x(m - 1), x1 = x(m), x2 = x(m + 1);
      if (!(std::abs(x1 - x0) > 1e-12 && std::abs(x2 - x1) > 1e-12 && std::abs(x2 - x0) > 1e-12))
        continue;
      const SampleRecord& r = *by_index[idx[k]];
      for (std::size_t c = 0; c < nc; ++c) {
        const double f0 = fr[idx[m - 1]][c], f1 = fr[idx[m]][c], f2 = fr[idx[m + 1]][c];
        const double d01 = (f1 - f0) / (x1 - x0), d12 = (f2 - f1) / (x2 - x1);
        const double curvature = 2 * (d12 - d01) / (x2 - x0);
        // The slope at reading k from the parabola through the three.
        const double slope = d01 + curvature * (x(k) - 0.5 * (x0 + x1));
        const double from_slope = slope * r.position_sigma_deg;
        const double from_smear = curvature * r.smear_deg * r.smear_deg / 24.0;
        extra[idx[k] * nc + c] = from_slope * from_slope + from_smear * from_smear;
      }
    }
  }
  return extra;
}

}  // namespace

SampleSet pack_session(const fs::path& dir, PackReport* report) {
  const SessionContents s = read_session(dir);
  if (!s.calibration)
    throw Error(dir.string() + ": the session has no calibration yet (nothing was measured)");
  PackReport rep;
  rep.planned = s.plan.points.size();
  for (const auto& ch : s.calibration->channels)
    rep.scale_rel_sigma.push_back(
        ch.reference_w > 0 ? std::sqrt(ch.reference_variance_w2) / ch.reference_w : 0.0);
  for (const auto& p : s.journal.problems) rep.warnings.push_back("journal: " + p);
  std::vector<const SampleRecord*> by_index(s.plan.points.size(), nullptr);
  for (const auto& r : s.journal.records) {
    if (r.index >= by_index.size()) {
      rep.warnings.push_back("journal record for sample " + std::to_string(r.index) +
                             " is outside the plan; ignored");
      continue;
    }
    if (!by_index[r.index]) by_index[r.index] = &r;
  }
  SampleSet out(s.channels, true);
  out.set_allow_negative(true);
  const std::size_t nc = s.channels.size();
  // Calibrated values and noise of every packed plan point (empty: not packed).
  std::vector<std::vector<double>> fr(by_index.size()), noise(by_index.size());
  std::vector<DirectionPair> dirs(by_index.size());
  for (std::size_t i = 0; i < by_index.size(); ++i) {
    const SampleRecord* r = by_index[i];
    if (!r) continue;
    const DirectionPair d = forward_kinematics(r->encoder);
    const double cos_o = std::cos(d.theta_o);
    if (!(cos_o > 0)) {
      ++rep.skipped;
      rep.warnings.push_back("sample " + std::to_string(r->index) +
                             ": detector at or below the horizon; not packed");
      continue;
    }
    dirs[i] = d;
    for (std::size_t c = 0; c < nc; ++c) {
      const CalibratedValue v = calibrate(*s.calibration, c, r->reading_w[c], r->range_w[c], cos_o);
      fr[i].push_back(v.fr);
      noise[i].push_back(v.sigma);
    }
  }
  const std::vector<double> swept = acquisition::is_sweep_plan(s.plan)
                                        ? sweep_variances(s, by_index, fr)
                                        : std::vector<double>(by_index.size() * nc, 0.0);
  std::vector<double> sigmas(nc);
  for (std::size_t i = 0; i < by_index.size(); ++i) {
    if (fr[i].empty()) continue;
    for (std::size_t c = 0; c < nc; ++c) {
      const double extra = swept[i * nc + c];
      sigmas[c] = extra > 0 ? std::sqrt(noise[i][c] * noise[i][c] + extra) : noise[i][c];
    }
    out.push_back(dirs[i], fr[i], sigmas);
  }
  rep.samples = out.size();
  if (report) *report = rep;
  return out;
}

PackReport pack_session(const fs::path& dir, const fs::path& out) {
  PackReport rep;
  const SampleSet samples = pack_session(dir, &rep);
  store::write_samples(out, samples);
  return rep;
}

}  // namespace gonio::acquisition
