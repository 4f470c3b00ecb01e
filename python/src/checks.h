#pragma once
// Checks of the values Python hands over: a ValueError naming the argument and the problem.

#include <array>
#include <string>

#include <Eigen/Core>

namespace raycast_python {

// Throws std::invalid_argument (ValueError) unless x is finite and within the scene limits.
double checked_number(double x, const std::string& name);

// The same, and x must be a positive size (at least the scene files' smallest size).
double checked_size(double x, const std::string& name);

// A vector whose components are checked numbers.
Eigen::Vector3d checked_vector(const std::array<double, 3>& v, const std::string& name);

// A checked vector that must not be zero.
Eigen::Vector3d checked_direction(const std::array<double, 3>& v, const std::string& name);

}  // namespace raycast_python
