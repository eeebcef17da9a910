// Packing a session: the calibrated samples of its journal in plan order, one per measured plan
// point, with the warnings of what was left out.
#include <cmath>
#include <vector>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/core/error.hpp"
#include "gonio/store/io.hpp"

namespace gonio::acquisition {

namespace fs = std::filesystem;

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
  std::vector<double> values(s.channels.size()), sigmas(s.channels.size());
  for (const SampleRecord* r : by_index) {
    if (!r) continue;
    const DirectionPair d = forward_kinematics(r->encoder);
    const double cos_o = std::cos(d.theta_o);
    if (!(cos_o > 0)) {
      ++rep.skipped;
      rep.warnings.push_back("sample " + std::to_string(r->index) +
                             ": detector at or below the horizon; not packed");
      continue;
    }
    for (std::size_t c = 0; c < s.channels.size(); ++c) {
      const CalibratedValue v = calibrate(*s.calibration, c, r->reading_w[c], r->range_w[c], cos_o);
      values[c] = v.fr;
      sigmas[c] = v.sigma;
    }
    out.push_back(d, values, sigmas);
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
