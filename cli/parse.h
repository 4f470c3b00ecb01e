#pragma once
// Reading option values with messages a person understands: each failure is a
// CommandLineError "--option: must be ..., got VALUE".

#include <string>
#include <vector>

#include <Eigen/Core>

namespace raycast::cli {

// A whole number in [1, max]: "--width: must be a positive whole number, got 0".
long long parse_positive_whole(const std::string& option, const std::string& text,
                               long long max = 9'000'000'000'000'000'000LL);

// A finite number greater than zero (and within the scene limits of limits.h).
double parse_positive_number(const std::string& option, const std::string& text);

// "x,y,z": three finite numbers within the scene limits.
Eigen::Vector3d parse_vector3(const std::string& option, const std::string& text);

// Each of the values must be one of the allowed names.
void check_names(const std::string& option, const std::vector<std::string>& values,
                 const std::vector<std::string>& allowed);

}  // namespace raycast::cli
