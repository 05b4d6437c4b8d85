// Compiled with AVX-512 flags (CMakeLists.txt); see dense.hpp: call only where
// avx512_available(). Only Eigen and raw pointers in here: no standard-library template is
// instantiated with these flags, so the linker cannot hand such an instantiation to code that
// runs on a CPU without AVX-512.
#include "nn/dense.hpp"

#define EIGEN_DONT_PARALLELIZE
// Eigen's fast maths takes an AVX-512 packet's sqrt from rsqrt14 and one Newton step (1-2 bits
// off): Adam's vector lanes then disagreed with its scalar remainder and with LibTorch's exact
// sqrt. Off: every sqrt is the correctly rounded one.
#define EIGEN_FAST_MATH 0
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

void adam(float* p, const float* g, float* m, float* v, std::int64_t n, const AdamStep& s) {
  Vector P(p, n), M(m, n), V(v, n);
  const ConstVector G(g, n);
  if (s.weight_decay != 0) {
    const auto grad = G + s.weight_decay * P;
    M = s.beta1 * M + s.one_minus_beta1 * grad;
    V = s.beta2 * V + s.one_minus_beta2 * grad * grad;
  } else {
    M = s.beta1 * M + s.one_minus_beta1 * G;
    V = s.beta2 * V + s.one_minus_beta2 * G * G;
  }
  P += (-s.step_size) * (M / (V.sqrt() / s.sqrt_bias_correction2 + s.eps));
}

}  // namespace

const Kernels& avx512() {
  static const Kernels k{
      "Eigen AVX-512",         &forward,    &backward_input,      &backward_weight,
      &backward_input_columns, &leaky_relu, &leaky_relu_backward, &adam};
  return k;
}

}  // namespace cdacn::nn::dense
