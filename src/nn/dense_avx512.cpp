// Compiled with AVX-512 flags (CMakeLists.txt); see dense.hpp: call only where
// avx512_available(). Only Eigen and raw pointers in here: no standard-library template is
// instantiated with these flags, so the linker cannot hand such an instantiation to code that
// runs on a CPU without AVX-512.
#include "nn/adam_element.hpp"
#include "nn/dense.hpp"

#define EIGEN_DONT_PARALLELIZE
#include <Eigen/Core>

namespace cdacn::nn::dense {

namespace {

using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Map = Eigen::Map<Matrix>;
using ConstMap = Eigen::Map<const Matrix>;
using Vector = Eigen::Map<Eigen::Array<float, Eigen::Dynamic, 1>>;
using ConstVector = Eigen::Map<const Eigen::Array<float, Eigen::Dynamic, 1>>;

void forward(const float* x, std::int64_t rows, std::int64_t in, const float* w, const float* b,
             std::int64_t out, float* y) {
  Map Y(y, rows, out);
  Y.noalias() = ConstMap(x, rows, in) * ConstMap(w, out, in).transpose();
  Y.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(b, out);
}

void backward_input(const float* dy, std::int64_t rows, std::int64_t out, const float* w,
                    std::int64_t in, float* dx) {
  Map(dx, rows, in).noalias() = ConstMap(dy, rows, out) * ConstMap(w, out, in);
}

void backward_weight(const float* dy, const float* x, std::int64_t rows, std::int64_t out,
                     std::int64_t in, float* dw, float* db) {
  const ConstMap DY(dy, rows, out);
  Map(dw, out, in).noalias() = DY.transpose() * ConstMap(x, rows, in);
  Eigen::Map<Eigen::RowVectorXf>(db, out) = DY.colwise().sum();
}

void backward_input_columns(const float* dy, std::int64_t rows, std::int64_t out, const float* w,
                            std::int64_t in, std::int64_t first, std::int64_t count, float* dx) {
  const Eigen::Map<const Matrix, 0, Eigen::OuterStride<>> columns(w + first, out, count,
                                                                  Eigen::OuterStride<>(in));
  Map(dx, rows, count).noalias() = ConstMap(dy, rows, out) * columns;
}

void leaky_relu(const float* z, std::int64_t n, float slope, float* h) {
  const ConstVector Z(z, n);
  Vector(h, n) = (Z > 0).select(Z, Z * slope);
}

void leaky_relu_backward(const float* z, std::int64_t n, float slope, float* d) {
  Vector D(d, n);
  D = (ConstVector(z, n) > 0).select(D, D * slope);
}

// A plain loop, not an Eigen expression: Eigen 3.4's fast maths (its default) takes a float
// packet's sqrt from rsqrt14 and one Newton step (1-2 bits off LibTorch's correctly rounded
// one, and its lanes then disagreed with its scalar remainder), and without fast maths it
// computes float sqrt one element at a time (10x slower). GCC vectorises this loop with a
// correctly rounded vsqrtps (-fno-math-errno, CMakeLists.txt): adam_element.hpp's expression,
// as in dense_onednn.cpp, each operation rounded (-ffp-contract=off: no fused multiply-add),
// so both sets give the same bits (tests/agent/fused_learner_test.cpp).
template <bool kDecay>
void adam_loop(float* __restrict p, const float* __restrict g, float* __restrict m,
               float* __restrict v, std::int64_t n, const AdamStep s) {
  for (std::int64_t i = 0; i < n; ++i) adam_element<kDecay>(p[i], g[i], m[i], v[i], s);
}

void adam(float* p, const float* g, float* m, float* v, std::int64_t n, const AdamStep& s) {
  if (s.weight_decay != 0)
    adam_loop<true>(p, g, m, v, n, s);
  else
    adam_loop<false>(p, g, m, v, n, s);
}

}  // namespace

const Kernels& avx512() {
  static const Kernels k{
      "Eigen AVX-512",         &forward,    &backward_input,      &backward_weight,
      &backward_input_columns, &leaky_relu, &leaky_relu_backward, &adam};
  return k;
}

}  // namespace cdacn::nn::dense
