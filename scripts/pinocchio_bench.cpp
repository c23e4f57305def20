// Pinocchio's ABA, CRBA and RNEA on the PUMA 560, timed as benches/serial.rs
// times ours (same URDF, state and torques), for the side-by-side figures in
// docs/performance.md. Not built by cargo; with Pinocchio 4.1 from PyPI:
//
//   python3 -m venv /tmp/fx && /tmp/fx/bin/pip install pin==4.1.0 cmeel-eigen cmeel-urdfdom-headers
//   P=/tmp/fx/lib/python3.11/site-packages/cmeel.prefix
//   g++ -O3 -DNDEBUG -std=c++17 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS \
//       -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
//       -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -DPINOCCHIO_WITH_URDFDOM \
//       -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 \
//       -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0 -I$P/include -I$P/include/eigen3 \
//       -I$P/include/urdfdom_headers scripts/pinocchio_bench.cpp -L$P/lib -lpinocchio_default \
//       -lpinocchio_parsers -Wl,-rpath,$P/lib -o /tmp/pinocchio_bench && /tmp/pinocchio_bench
//
// (the definitions are those of Pinocchio's CMake targets; the algorithms
// come instantiated from its library; -march=native would change Eigen's
// alignment against the library's and crash)
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <vector>

template <class F> double ns_per_call(F f) {
  const int n = 200000;
  std::vector<double> reps;
  for (int r = 0; r < 15; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) f();
    auto t1 = std::chrono::steady_clock::now();
    reps.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
  }
  std::sort(reps.begin(), reps.end());
  return reps[reps.size() / 2];
}

int main() {
  pinocchio::Model model;
  pinocchio::urdf::buildModel("designs/robots/puma560-akb.urdf", model);
  model.gravity.linear(Eigen::Vector3d(0, 0, -9.81));
  pinocchio::Data data(model);
  Eigen::VectorXd theta(6), v(6), tau(6);
  theta << 0.1, -0.7, 0.4, 1.0, -0.5, 0.3;
  // URDF `continuous` joints are unbounded in Pinocchio: q holds (cos, sin).
  Eigen::VectorXd q(model.nq);
  auto set_q = [&](const Eigen::VectorXd &angles) {
    for (int j = 1; j < model.njoints; ++j) {
      const int iq = model.idx_qs[j], iv = model.idx_vs[j];
      if (model.nqs[j] == 2) {
        q[iq] = std::cos(angles[iv]);
        q[iq + 1] = std::sin(angles[iv]);
      } else {
        q[iq] = angles[iv];
      }
    }
  };
  set_q(theta);
  v << 0.8, -0.6, 1.1, 2.0, -1.5, 3.0;
  tau << 1.0, 20.0, 5.0, 0.1, 0.2, 0.05;
  double sink = 0;
  double aba = ns_per_call([&] { sink += pinocchio::aba(model, data, q, v, tau)[0]; });
  double crba = ns_per_call([&] { sink += pinocchio::crba(model, data, q)(0, 0); });
  double rnea = ns_per_call([&] { sink += pinocchio::rnea(model, data, q, v, tau)[0]; });
  // M from the joint angles, what ours is handed: the (cos, sin) of each
  // continuous joint formed first, as a caller holding angles must.
  Eigen::VectorXd angles = theta;
  double crba_angles = ns_per_call([&] {
    angles[0] += 1e-12;
    set_q(angles);
    sink += pinocchio::crba(model, data, q)(0, 0);
  });
  std::printf("pinocchio aba %.0f ns, crba %.0f ns, rnea %.0f ns, crba from angles %.0f ns "
              "(median of 15 x 200000; %g)\n",
              aba, crba, rnea, crba_angles, sink > 0 ? 1.0 : 0.0);
}
