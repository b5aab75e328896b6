// Times Pinocchio's computeRNEADerivatives (dtau/dq, dtau/dv) next to the
// shared benchmark's RNEA, on the same URDF loader, inputs and timing loop:
// this file includes ../shared/pinocchio-bench/bench_pinocchio.cpp with its
// main() renamed. Built and run by benches/compare/run.sh.
//
// Usage: pinocchio_derivatives MODEL.urdf [--calls N] [--reps R]   (prints JSON)
#include <pinocchio/algorithm/rnea-derivatives.hpp>

#define main shared_bench_main
#include "bench_pinocchio.cpp"
#undef main

int main(int argc, char ** argv)
{
  std::string urdf_path;
  long calls = 100000;
  int reps = 11;
  for (int i = 1; i < argc; ++i)
  {
    if (!std::strcmp(argv[i], "--calls") && i + 1 < argc)
      calls = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--reps") && i + 1 < argc)
      reps = std::atoi(argv[++i]);
    else
      urdf_path = argv[i];
  }
  if (urdf_path.empty())
  {
    std::fprintf(stderr, "usage: pinocchio_derivatives MODEL.urdf [--calls N] [--reps R]\n");
    return 2;
  }
  const Model model = load_urdf(urdf_path);
  Data data(model);
  const int nv = model.nv;
  const int N = 1024;
  std::mt19937_64 rng(20240601);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::vector<VectorXd> Q(N, VectorXd(nv)), V(N, VectorXd(nv)), A(N, VectorXd(nv));
  for (int s = 0; s < N; ++s)
    for (int i = 0; i < nv; ++i)
    {
      Q[s][i] = U(rng);
      V[s][i] = U(rng);
      A[s][i] = U(rng);
    }
  // check: dtau/dq against central differences of rnea at one state
  pinocchio::computeRNEADerivatives(model, data, Q[0], V[0], A[0]);
  const Eigen::MatrixXd dq = data.dtau_dq;
  double err = 0, scale = 1;
  for (int j = 0; j < nv; ++j)
  {
    VectorXd qp = Q[0], qm = Q[0];
    const double h = 1e-6;
    qp[j] += h;
    qm[j] -= h;
    const VectorXd tp = pinocchio::rnea(model, data, qp, V[0], A[0]);
    const VectorXd tm = pinocchio::rnea(model, data, qm, V[0], A[0]);
    const VectorXd fd = (tp - tm) / (2 * h);
    err = std::max(err, (fd - dq.col(j)).cwiseAbs().maxCoeff());
    scale = std::max(scale, dq.col(j).cwiseAbs().maxCoeff());
  }
  const long M_ = N - 1;
  Stats rnea = time_it("rnea", [&](long i) {
    const long k = i & M_;
    pinocchio::rnea(model, data, Q[k], V[k], A[k]);
    escape(data.tau.data()); }, reps, calls);
  Stats der = time_it("computeRNEADerivatives", [&](long i) {
    const long k = i & M_;
    pinocchio::computeRNEADerivatives(model, data, Q[k], V[k], A[k]);
    escape(data.dtau_dq.data());
    escape(data.dtau_dv.data()); }, reps, calls);
  std::printf("{\"nv\": %d, \"calls\": %ld, \"reps\": %d, \"checks_ok\": %s, \"fd_rel_err\": %.2e, \"results\": [", nv, calls, reps,
              err / scale < 1e-6 ? "true" : "false", err / scale);
  std::printf("{\"name\": \"rnea\", \"median_ns\": %.2f, \"min_ns\": %.2f}, "
              "{\"name\": \"computeRNEADerivatives\", \"median_ns\": %.2f, \"min_ns\": %.2f}]}\n",
              rnea.median, rnea.min, der.median, der.min);
  return err / scale < 1e-6 ? 0 : 1;
}
