#include "checks.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "raycast/limits.h"

namespace raycast_python {

namespace {

std::string shortest(double x) {
  std::ostringstream text;
  text.precision(17);
  text << x;
  return text.str();
}

}  // namespace

double checked_number(double x, const std::string& name) {
  if (!std::isfinite(x)) throw std::invalid_argument(name + ": must be a finite number, got " + shortest(x));
  if (std::abs(x) > raycast::max_coordinate)
    throw std::invalid_argument(name + ": must be at most 1e60 in magnitude, got " + shortest(x));
  return x;
}

double checked_size(double x, const std::string& name) {
  checked_number(x, name);
  if (!(x >= raycast::min_positive_size))
    throw std::invalid_argument(name + ": must be a positive number (at least 1e-60), got " + shortest(x));
  return x;
}

Eigen::Vector3d checked_vector(const std::array<double, 3>& v, const std::string& name) {
  for (int k = 0; k < 3; ++k) checked_number(v[k], name + "[" + std::to_string(k) + "]");
  return {v[0], v[1], v[2]};
}

Eigen::Vector3d checked_direction(const std::array<double, 3>& v, const std::string& name) {
  const Eigen::Vector3d d = checked_vector(v, name);
  if (!(d.stableNorm() > 0)) throw std::invalid_argument(name + ": must be a non-zero vector");
  return d;
}

}  // namespace raycast_python
