// Levenberg-Marquardt refinement in Ceres. The cost function makes one multi-threaded pass over
// the data accumulating J'J, J'r and the cost, and hands Ceres the residuals
//   r_c = R^-T J'r (R'R = J'J), plus e = sqrt(max(0, 2 cost - |r_c|^2)),
// with the Jacobian [R; 0]: the same cost, gradient and Gauss-Newton matrix as one residual per
// sample and channel, at the price of a P x P eigen-decomposition per evaluation.
#include "refine.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdlib>
#include <iostream>

namespace gonio::fit::detail {
namespace {

class CompressedCost final : public ceres::CostFunction {
 public:
  CompressedCost(const PreparedData& d, PhongVariant variant, bool shared_ns,
                 const FitOptions& opts, int threads)
      : d_(d), variant_(variant), shared_(shared_ns), opts_(opts), threads_(threads) {
    P_ = parameter_count(d.channels, shared_ns);
    set_num_residuals(static_cast<int>(P_ + 1));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(P_));
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const ChannelParams p = params_of(parameters[0]);
    const std::size_t P = P_;
    if (jacobians == nullptr || jacobians[0] == nullptr) {
      const double cost = evaluate_cost(d_, p, opts_, threads_);
      if (!std::isfinite(cost)) return false;
      residuals[0] = std::sqrt(2.0 * cost);
      for (std::size_t i = 1; i <= P; ++i) residuals[i] = 0;
      return true;
    }
    last_x_.assign(parameters[0], parameters[0] + P);
    if (seed_ && seed_x_ == last_x_) {
      last_ = *seed_;
      seed_ = nullptr;  // once: Ceres evaluates the start first
    } else {
      // The goodness-of-fit sums come along at little cost: at the solution they spare a pass.
      last_ = evaluate_normal_equations(d_, p, opts_, threads_, /*with_goodness=*/true);
    }
    const NormalEquations& ne = last_;
    if (!std::isfinite(ne.cost)) return false;
    Eigen::Map<const Eigen::MatrixXd> H(ne.jtj.data(), static_cast<Eigen::Index>(P),
                                        static_cast<Eigen::Index>(P));
    Eigen::Map<const Eigen::VectorXd> g(ne.jtr.data(), static_cast<Eigen::Index>(P));
    if (!H.allFinite() || !g.allFinite()) return false;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
    const Eigen::VectorXd& lambda = eig.eigenvalues();
    const Eigen::MatrixXd& V = eig.eigenvectors();
    const double lmax = std::max(lambda.maxCoeff(), 0.0);
    double* J = jacobians[0];  // (P + 1) x P, row-major
    double rc2 = 0;
    for (std::size_t k = 0; k < P; ++k) {
      const auto kk = static_cast<Eigen::Index>(k);
      const double l = lambda(kk);
      const bool live = l > 1e-14 * lmax && l > 0;
      const double sl = live ? std::sqrt(l) : 0.0;
      const double rk = live ? V.col(kk).dot(g) / sl : 0.0;
      residuals[k] = rk;
      rc2 += rk * rk;
      for (std::size_t j = 0; j < P; ++j) J[k * P + j] = sl * V(static_cast<Eigen::Index>(j), kk);
    }
    residuals[P] = std::sqrt(std::max(0.0, 2.0 * ne.cost - rc2));
    for (std::size_t j = 0; j < P; ++j) J[P * P + j] = 0;
    return true;
  }

  // The last Jacobian evaluation, if it was at x and from a pass over the residuals.
  std::optional<NormalEquations> evaluated_at(const std::vector<double>& x) const {
    if (x == last_x_ && !last_.seed) return last_;
    return std::nullopt;
  }

  void set_seed(const NormalEquations* seed, const std::vector<double>& x) {
    seed_ = seed;
    seed_x_ = x;
  }

 private:
  ChannelParams params_of(const double* x) const {
    const std::size_t C = d_.channels;
    ChannelParams p;
    p.variant = variant_;
    p.shared_ns = shared_;
    p.ka.assign(x, x + C);
    p.kd.assign(x + C, x + 2 * C);
    p.ks.assign(x + 2 * C, x + 3 * C);
    p.ns.resize(C);
    for (std::size_t c = 0; c < C; ++c) p.ns[c] = x[3 * C + (shared_ ? 0 : c)];
    return p;
  }

  const PreparedData& d_;
  PhongVariant variant_;
  bool shared_;
  const FitOptions& opts_;
  int threads_;
  std::size_t P_ = 0;
  mutable std::vector<double> last_x_;
  mutable NormalEquations last_;
  mutable const NormalEquations* seed_ = nullptr;
  std::vector<double> seed_x_;
};

}  // namespace

RefineResult refine(const PreparedData& d, const PhongModel& start, const FitOptions& opts,
                    int threads, const NormalEquations* seed) {
  const std::size_t C = d.channels;
  std::vector<double> x = start.to_vector();
  const std::vector<double> x_start = x;
  const std::size_t P = x.size();
  for (std::size_t i = 0; i < 3 * C; ++i) x[i] = std::max(x[i], 0.0);
  for (std::size_t i = 3 * C; i < P; ++i) x[i] = std::clamp(x[i], opts.ns_min, opts.ns_max);

  CompressedCost cost(d, start.variant, start.shared_ns(), opts, threads);
  if (seed && seed->size == P && x == x_start) cost.set_seed(seed, x);
  ceres::Problem::Options popts;
  popts.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popts.enable_fast_removal = false;
  ceres::Problem problem(popts);
  problem.AddResidualBlock(&cost, nullptr, x.data());
  for (std::size_t i = 0; i < P; ++i) {
    const int ii = static_cast<int>(i);
    if (i < 3 * C) {
      problem.SetParameterLowerBound(x.data(), ii, 0.0);
    } else {
      problem.SetParameterLowerBound(x.data(), ii, opts.ns_min);
      problem.SetParameterUpperBound(x.data(), ii, opts.ns_max);
    }
  }
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = opts.max_iterations;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  so.gradient_tolerance = 1e-16;
  so.num_threads = 1;
  // No projected line search after each bounded step: the plain projected LM step suffices and
  // saves one gradient evaluation per iteration.
  so.max_num_line_search_step_size_iterations = 0;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (std::getenv("GONIO_FIT_TRACE")) std::cerr << summary.FullReport() << "\n";

  RefineResult r;
  r.model = start;
  r.model.from_vector(x);
  r.cost = summary.final_cost;
  r.iterations = static_cast<int>(summary.iterations.size()) - 1;
  r.converged = summary.termination_type == ceres::CONVERGENCE;
  r.message = summary.message;
  r.at_solution = cost.evaluated_at(x);
  return r;
}

}  // namespace gonio::fit::detail
